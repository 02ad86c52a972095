#pragma once

#include <grpcpp/grpcpp.h>

#include <chrono>

#include "deadline_timer.hpp"

namespace fcmi::server {

// Cancels a streaming call whose write has waited longer than a timeout. A client that stops
// reading (a planner that hangs with its connection up, answering keepalive pings) leaves
// the handler blocked in Write, holding its thread and the snapshot it sends for as long as
// the connection lives; no check of the call's state reaches it there.
class StalledWriteCanceller {
 public:
  explicit StalledWriteCanceller(std::chrono::milliseconds timeout) : timeout_(timeout) {}

  // One write being watched, until destroyed (before the write's call ends).
  using Watched = DeadlineTimer::Pending;

  // Watches the write `context`'s call is about to make.
  [[nodiscard]] Watched Watch(grpc::ServerContext& context);

 private:
  const std::chrono::milliseconds timeout_;
  DeadlineTimer timer_;
};

}  // namespace fcmi::server
