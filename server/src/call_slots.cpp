#include "call_slots.hpp"

#include <algorithm>
#include <cctype>

namespace fcmi::server {

CallSlots::Slot::~Slot() {
  if (owner_ != nullptr) owner_->Give(client_);
}

std::optional<CallSlots::Slot> CallSlots::TryTake(const std::string& client,
                                                  grpc::Status& refusal) {
  const std::lock_guard lock(mutex_);
  if (taken_ >= max_calls_) {
    refusal = {grpc::StatusCode::RESOURCE_EXHAUSTED,
               "this server already has " + std::to_string(taken_) +
                   " calls in progress (--max-calls " + std::to_string(max_calls_) +
                   "); retry later"};
    return std::nullopt;
  }
  std::size_t& mine = per_client_[client];
  if (mine >= max_per_client_) {
    refusal = {grpc::StatusCode::RESOURCE_EXHAUSTED,
               client + " already has " + std::to_string(mine) +
                   " calls in progress on this server (--max-calls-per-client " +
                   std::to_string(max_per_client_) +
                   "): close the streams you no longer read (each open Watch, GetSurface or "
                   "StreamUpdates call holds one) or retry later"};
    return std::nullopt;
  }
  ++mine;
  ++taken_;
  return Slot(*this, client);
}

void CallSlots::Give(const std::string& client) {
  const std::lock_guard lock(mutex_);
  --taken_;
  const auto it = per_client_.find(client);
  if (--it->second == 0) per_client_.erase(it);
}

std::size_t CallSlots::in_progress() const {
  const std::lock_guard lock(mutex_);
  return taken_;
}

std::string ClientOfPeer(std::string_view peer) {
  const bool has_port = peer.starts_with("ipv4:") || peer.starts_with("ipv6:");
  const std::size_t colon = peer.rfind(':');  // there is one: the scheme's
  if (!has_port || colon + 1 == peer.size()) return std::string(peer);
  const std::string_view port = peer.substr(colon + 1);
  const bool digits = std::all_of(
      port.begin(), port.end(), [](char c) { return std::isdigit(static_cast<unsigned char>(c)); });
  return std::string(digits ? peer.substr(0, colon) : peer);
}

std::string ClientOf(const grpc::ServerContext& context, const AccessPolicy& access) {
  std::string client = ClientOfPeer(context.peer());
  if (const std::optional<std::size_t> token = access.TokenNumber(context)) {
    client += " with token " + std::to_string(*token);
  }
  return client;
}

}  // namespace fcmi::server
