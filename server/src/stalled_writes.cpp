#include "stalled_writes.hpp"

#include <spdlog/spdlog.h>

namespace fcmi::server {

StalledWriteCanceller::Watched StalledWriteCanceller::Watch(grpc::ServerContext& context) {
  // The call's context outlives the handle, whose end withdraws the cancel: a call that has
  // moved on is never cancelled.
  return timer_.At(DeadlineTimer::Clock::now() + timeout_, [&context, timeout = timeout_] {
    spdlog::warn("a streaming call to {} has not read for {} ms: cancelled", context.peer(),
                 timeout.count());
    context.TryCancel();
  });
}

}  // namespace fcmi::server
