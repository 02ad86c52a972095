#include "stalled_writes.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>

namespace fcmi::server {

StalledWriteCanceller::StalledWriteCanceller(std::chrono::milliseconds timeout)
    : timeout_(timeout), thread_([this](const std::stop_token& stop) { Loop(stop); }) {}

StalledWriteCanceller::~StalledWriteCanceller() {
  thread_.request_stop();
  thread_.join();
}

StalledWriteCanceller::Watched StalledWriteCanceller::Watch(grpc::ServerContext& context) {
  const std::scoped_lock lock(mutex_);
  const std::uint64_t key = next_key_++;
  watched_.emplace(key, std::make_pair(Clock::now() + timeout_, &context));
  return {*this, key};
}

StalledWriteCanceller::Watched::~Watched() {
  // The call's context stays alive until this returns, so the loop never cancels a call
  // that has moved on.
  const std::scoped_lock lock(owner_->mutex_);
  owner_->watched_.erase(key_);
}

void StalledWriteCanceller::Loop(const std::stop_token& stop) {
  // A write is cancelled within a tenth of the timeout (at most a second) after it expires.
  const auto period = std::clamp<std::chrono::milliseconds>(
      timeout_ / 10, std::chrono::milliseconds(10), std::chrono::seconds(1));
  std::unique_lock lock(mutex_);
  while (!wake_.wait_for(lock, stop, period, [] { return false; })) {
    if (stop.stop_requested()) return;
    const Clock::time_point now = Clock::now();
    for (auto& [key, watched] : watched_) {
      auto& [due, context] = watched;
      if (context == nullptr || now < due) continue;
      spdlog::warn("a streaming call to {} has not read for {} ms: cancelled", context->peer(),
                   timeout_.count());
      context->TryCancel();
      context = nullptr;  // once
    }
  }
}

}  // namespace fcmi::server
