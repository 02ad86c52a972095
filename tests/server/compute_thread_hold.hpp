#pragma once

#include <atomic>
#include <chrono>
#include <thread>

#include "compute_scheduler.hpp"

namespace fcmi::server::testing {

// Holds the scheduler's compute thread with a job of its own until released, so that the
// work queued meanwhile waits behind it.
class ComputeThreadHold {
 public:
  explicit ComputeThreadHold(ComputeScheduler& scheduler)
      : thread_([this, &scheduler] {
          (void)scheduler.Run<int>(
              [this](const std::atomic<bool>&) {
                holding_ = true;
                while (!release_.load()) std::this_thread::sleep_for(std::chrono::milliseconds(1));
                return 0;
              },
              {});
        }) {
    while (!holding_.load()) std::this_thread::yield();
  }
  ComputeThreadHold(const ComputeThreadHold&) = delete;
  ComputeThreadHold& operator=(const ComputeThreadHold&) = delete;
  ~ComputeThreadHold() { Release(); }

  void Release() {
    release_ = true;
    if (thread_.joinable()) thread_.join();
  }

 private:
  std::atomic<bool> release_{false};
  std::atomic<bool> holding_{false};
  std::thread thread_;
};

}  // namespace fcmi::server::testing
