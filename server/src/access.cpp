#include "access.hpp"

#include <fstream>
#include <sstream>
#include <stdexcept>

namespace fcmi::server {

bool TokenGrant::Covers(const std::string& map_id) const {
  if (prefixes.empty()) return true;
  for (const std::string& prefix : prefixes) {
    if (map_id.rfind(prefix, 0) == 0) return true;
  }
  return false;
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
    policy.tokens_[token] = grant;
  }
  if (policy.tokens_.empty()) throw std::runtime_error("tokens file " + path + " holds no tokens");
  return policy;
}

grpc::Status AccessPolicy::Check(const grpc::ServerContext& context, Access access,
                                 const std::string& map_id, const TokenGrant** grant) const {
  if (!enabled()) return grpc::Status::OK;
  const auto& metadata = context.client_metadata();
  const auto it = metadata.find("authorization");
  constexpr std::string_view kBearer = "Bearer ";
  if (it == metadata.end() || it->second.size() <= kBearer.size() ||
      std::string_view(it->second.data(), kBearer.size()) != kBearer) {
    return {grpc::StatusCode::UNAUTHENTICATED,
            "this server needs a bearer token (metadata 'authorization: Bearer <token>')"};
  }
  const std::string token(it->second.data() + kBearer.size(), it->second.size() - kBearer.size());
  const auto found = tokens_.find(token);
  if (found == tokens_.end()) return {grpc::StatusCode::UNAUTHENTICATED, "unknown token"};
  if (access == Access::kWrite && !found->second.write) {
    return {grpc::StatusCode::PERMISSION_DENIED, "this token may only read"};
  }
  if (!map_id.empty() && !found->second.Covers(map_id)) {
    return {grpc::StatusCode::PERMISSION_DENIED, "this token may not use map " + map_id};
  }
  if (grant != nullptr) *grant = &found->second;
  return grpc::Status::OK;
}

}  // namespace fcmi::server
