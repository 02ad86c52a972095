#include "access.hpp"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string_view>
#include <utility>

namespace fcmi::server {

namespace {
// Takes the same time wherever the first difference lies, so that response times do not guide
// someone guessing a token byte by byte.
bool SameSecret(std::string_view candidate, std::string_view secret) {
  unsigned difference = candidate.size() == secret.size() ? 0U : 1U;
  for (std::size_t i = 0; i < secret.size(); ++i) {
    const char c = i < candidate.size() ? candidate[i] : '\0';
    difference |= static_cast<unsigned char>(c ^ secret[i]);
  }
  return difference == 0;
}
}  // namespace

bool TokenGrant::Covers(const std::string& map_id) const {
  if (prefixes.empty()) return true;
  return std::ranges::any_of(prefixes,
                             [&](const std::string& prefix) { return map_id.starts_with(prefix); });
}

AccessPolicy AccessPolicy::Load(const std::string& path) {
  std::ifstream file(path);
  if (!file) throw std::runtime_error("cannot read tokens file " + path);
  AccessPolicy policy;
  int number = 0;
  for (std::string line; std::getline(file, line);) {
    ++number;
    std::istringstream words(line);
    std::string token;
    std::string role;
    if (!(words >> token) || token[0] == '#') continue;
    TokenGrant grant;
    if (!(words >> role) || (role != "read" && role != "write")) {
      throw std::runtime_error("tokens file " + path + " line " + std::to_string(number) +
                               ": expected '<token> read|write [prefix ...]'");
    }
    grant.write = role == "write";
    for (std::string prefix; words >> prefix;) grant.prefixes.push_back(prefix);
    policy.Grant(token, std::move(grant));
  }
  if (policy.tokens_.empty()) throw std::runtime_error("tokens file " + path + " holds no tokens");
  return policy;
}

void AccessPolicy::Grant(const std::string& token, TokenGrant grant) {
  for (auto& [known, known_grant] : tokens_) {
    if (known == token) {
      known_grant = std::move(grant);  // a later line for the same token replaces it
      return;
    }
  }
  tokens_.emplace_back(token, std::move(grant));
}

std::optional<std::size_t> AccessPolicy::Presented(const grpc::ServerContext& context,
                                                   grpc::Status& refusal) const {
  const auto& metadata = context.client_metadata();
  const auto it = metadata.find("authorization");
  constexpr std::string_view kBearer = "bearer ";
  // The scheme's name is case-insensitive (RFC 7235); the token is not.
  const auto scheme_is_bearer = [&](std::string_view value) {
    return value.size() > kBearer.size() &&
           std::equal(kBearer.begin(), kBearer.end(), value.begin(), [](char a, char b) {
             return a == std::tolower(static_cast<unsigned char>(b));
           });
  };
  if (it == metadata.end() || !scheme_is_bearer({it->second.data(), it->second.size()})) {
    refusal = {grpc::StatusCode::UNAUTHENTICATED,
               "this server needs a bearer token (metadata 'authorization: Bearer <token>')"};
    return std::nullopt;
  }
  const std::string token(it->second.data() + kBearer.size(), it->second.size() - kBearer.size());
  // Every token is compared, each in constant time.
  std::optional<std::size_t> found;
  for (std::size_t i = 0; i < tokens_.size(); ++i) {
    if (SameSecret(token, tokens_[i].first)) found = i;
  }
  if (!found) refusal = {grpc::StatusCode::UNAUTHENTICATED, "unknown token"};
  return found;
}

std::optional<std::size_t> AccessPolicy::TokenNumber(const grpc::ServerContext& context) const {
  if (!enabled()) return std::nullopt;
  grpc::Status ignored;
  const std::optional<std::size_t> index = Presented(context, ignored);
  return index ? std::optional<std::size_t>(*index + 1) : std::nullopt;
}

grpc::Status AccessPolicy::Check(const grpc::ServerContext& context, Access access,
                                 const std::string& map_id, const TokenGrant** grant) const {
  if (!enabled()) return grpc::Status::OK;
  grpc::Status refusal;
  const std::optional<std::size_t> index = Presented(context, refusal);
  if (!index) return refusal;
  const TokenGrant* found = &tokens_[*index].second;
  if (access != Access::kRead && !found->write) {
    return {grpc::StatusCode::PERMISSION_DENIED, "this token may only read"};
  }
  if (access == Access::kCreate && map_id.empty() && !found->prefixes.empty()) {
    return {grpc::StatusCode::PERMISSION_DENIED,
            "this token may create maps only under its ID prefixes (" + found->prefixes.front() +
                "...): set map_id"};
  }
  if (!map_id.empty() && !found->Covers(map_id)) {
    return {grpc::StatusCode::PERMISSION_DENIED, "this token may not use map " + map_id};
  }
  if (grant != nullptr) *grant = found;
  return grpc::Status::OK;
}

}  // namespace fcmi::server
