#pragma once

// Who may call what: bearer tokens from a tokens file, each read-only or read-write and
// optionally limited to map IDs with given prefixes.

#include <grpcpp/grpcpp.h>

#include <cstddef>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace fcmi::server {

// kCreate is a write whose map ID may be left to the server: only a token for every map may
// leave it, as a generated ID would lie outside a scoped token's prefixes.
enum class Access { kRead, kWrite, kCreate };

struct TokenGrant {
  bool write = false;
  std::vector<std::string> prefixes;  // empty: every map

  [[nodiscard]] bool Covers(const std::string& map_id) const;
};

// The tokens file: one token per line, "<token> read|write [map-ID prefix ...]"; blank lines
// and lines starting with '#' are skipped.
class AccessPolicy {
 public:
  // No tokens: every call is allowed.
  AccessPolicy() = default;
  // Throws std::runtime_error naming the file and line of a malformed entry.
  static AccessPolicy Load(const std::string& path);

  [[nodiscard]] bool enabled() const { return !tokens_.empty(); }
  // OK, UNAUTHENTICATED (no or unknown token) or PERMISSION_DENIED (a read-only token that
  // writes, or a map outside the token's prefixes). `grant` receives the caller's grant.
  grpc::Status Check(const grpc::ServerContext& context, Access access, const std::string& map_id,
                     const TokenGrant** grant = nullptr) const;
  // Which of the file's tokens (counted from 1, in the order they first appear) the call
  // presents; none without tokens, or for a call with no known token.
  [[nodiscard]] std::optional<std::size_t> TokenNumber(const grpc::ServerContext& context) const;

 private:
  void Grant(const std::string& token, TokenGrant grant);
  // The index of the presented token, or UNAUTHENTICATED in `refusal`.
  std::optional<std::size_t> Presented(const grpc::ServerContext& context,
                                       grpc::Status& refusal) const;
  std::vector<std::pair<std::string, TokenGrant>> tokens_;
};

}  // namespace fcmi::server
