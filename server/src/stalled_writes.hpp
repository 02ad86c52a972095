#pragma once

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <map>
#include <mutex>
#include <stop_token>
#include <thread>

namespace fcmi::server {

// Cancels a streaming call whose write has waited longer than a timeout. A client that stops
// reading (a planner that hangs with its connection up, answering keepalive pings) leaves
// the handler blocked in Write, holding its thread and the snapshot it sends for as long as
// the connection lives; no check of the call's state reaches it there.
class StalledWriteCanceller {
 public:
  explicit StalledWriteCanceller(std::chrono::milliseconds timeout);
  ~StalledWriteCanceller();
  StalledWriteCanceller(const StalledWriteCanceller&) = delete;
  StalledWriteCanceller& operator=(const StalledWriteCanceller&) = delete;

  // One write being watched, until destroyed (before the write's call ends).
  class Watched {
   public:
    Watched(StalledWriteCanceller& owner, std::uint64_t key) : owner_(&owner), key_(key) {}
    ~Watched();
    Watched(const Watched&) = delete;
    Watched& operator=(const Watched&) = delete;

   private:
    StalledWriteCanceller* owner_;
    std::uint64_t key_;
  };

  // Watches the write `context`'s call is about to make.
  [[nodiscard]] Watched Watch(grpc::ServerContext& context);

 private:
  using Clock = std::chrono::steady_clock;
  void Loop(const std::stop_token& stop);

  const std::chrono::milliseconds timeout_;
  std::mutex mutex_;
  std::condition_variable_any wake_;
  std::map<std::uint64_t, std::pair<Clock::time_point, grpc::ServerContext*>> watched_;
  std::uint64_t next_key_ = 0;
  std::jthread thread_;  // last: it uses the members above
};

}  // namespace fcmi::server
