#pragma once

#include <grpcpp/grpcpp.h>

#include <cstddef>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>

#include "access.hpp"

namespace fcmi::server {

// Bounds the fcmi.v1 calls in progress, in all and per client (ClientOf). Every call holds a
// server thread while it runs, and a stream holds one for as long as it stays open: without
// a bound, one client opening streams it never closes takes threads and memory from all others.
class CallSlots {
 public:
  CallSlots(std::size_t max_calls, std::size_t max_calls_per_client)
      : max_calls_(max_calls), max_per_client_(max_calls_per_client) {}
  CallSlots(const CallSlots&) = delete;
  CallSlots& operator=(const CallSlots&) = delete;

  // One call's place, given back when destroyed.
  class Slot {
   public:
    Slot(CallSlots& owner, std::string client) : owner_(&owner), client_(std::move(client)) {}
    ~Slot();
    Slot(Slot&& other) noexcept : owner_(other.owner_), client_(std::move(other.client_)) {
      other.owner_ = nullptr;
    }
    Slot& operator=(Slot&&) = delete;
    Slot(const Slot&) = delete;
    Slot& operator=(const Slot&) = delete;

   private:
    CallSlots* owner_;
    std::string client_;
  };

  // A slot for a call from `client` (see ClientOf), or none with the reason in `refusal`
  // (RESOURCE_EXHAUSTED, naming the limit).
  [[nodiscard]] std::optional<Slot> TryTake(const std::string& client, grpc::Status& refusal);

  [[nodiscard]] std::size_t in_progress() const;

 private:
  void Give(const std::string& client);

  const std::size_t max_calls_;
  const std::size_t max_per_client_;
  mutable std::mutex mutex_;
  std::size_t taken_ = 0;
  std::map<std::string, std::size_t, std::less<>> per_client_;
};

// The client a gRPC peer names, without its port: "ipv4:10.0.0.7:53122" is "ipv4:10.0.0.7".
// Each connection has a port of its own, so the address is what one machine's calls share.
[[nodiscard]] std::string ClientOfPeer(std::string_view peer);

// The client a call comes from, for its bound on calls in progress and its turns on the compute
// thread: its address, and on a server with tokens also the token it presents ("ipv4:10.0.0.7
// with token 2", never the secret), so that robots behind one NAT or proxy, each with a token
// of its own, count apart.
[[nodiscard]] std::string ClientOf(const grpc::ServerContext& context, const AccessPolicy& access);

}  // namespace fcmi::server
