#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <stop_token>
#include <thread>
#include <utility>

namespace fcmi::server {

// Runs actions at their deadlines, in deadline order, on a thread of its own that sleeps until
// the next one is due. Actions run with the timer's lock held: they must be short and must not
// use the timer. Those still pending when the timer is destroyed never run.
class DeadlineTimer {
 public:
  using Clock = std::chrono::steady_clock;

  DeadlineTimer();
  ~DeadlineTimer();
  DeadlineTimer(const DeadlineTimer&) = delete;
  DeadlineTimer& operator=(const DeadlineTimer&) = delete;

  // An action that can be withdrawn until it has run.
  class Pending {
   public:
    Pending(DeadlineTimer& owner, std::pair<Clock::time_point, std::uint64_t> key)
        : owner_(&owner), key_(std::move(key)) {}
    // Withdraws the action: once this returns, it is not running and never will.
    ~Pending();
    Pending(const Pending&) = delete;
    Pending& operator=(const Pending&) = delete;

   private:
    DeadlineTimer* owner_;
    std::pair<Clock::time_point, std::uint64_t> key_;
  };

  // Runs `action` at `due` unless the returned handle is destroyed first.
  [[nodiscard]] Pending At(Clock::time_point due, std::function<void()> action);
  // Runs `action` at `due`.
  void Post(Clock::time_point due, std::function<void()> action);

 private:
  using Key = std::pair<Clock::time_point, std::uint64_t>;  // the deadline, then the order made
  Key Add(Clock::time_point due, std::function<void()> action);
  void Loop(const std::stop_token& stop);

  std::mutex mutex_;
  std::condition_variable_any wake_;
  std::map<Key, std::function<void()>> actions_;
  std::uint64_t next_ = 0;
  std::jthread thread_;  // last: it uses the members above
};

}  // namespace fcmi::server
