#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <stop_token>
#include <thread>
#include <utility>

namespace fcmi::server {

// Runs actions at their deadlines, in deadline order, on a thread of its own that sleeps until
// the next one is due. Actions run without the timer's lock, so a slow one holds up only the
// actions after it. Those still pending when the timer is destroyed never run.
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
  // Waits for a running action, then drops the pending ones and every later one: for a
  // shutdown, before what the actions use is gone.
  void Stop();

 private:
  using Key = std::pair<Clock::time_point, std::uint64_t>;  // the deadline, then the order made
  Key Add(Clock::time_point due, std::function<void()> action);
  void Withdraw(const Key& key);
  void Loop(const std::stop_token& stop);

  std::mutex mutex_;
  std::condition_variable_any wake_;
  std::condition_variable ran_;  // an action has finished running
  std::map<Key, std::function<void()>> actions_;
  std::optional<Key> running_;
  // Where the loop sleeps to: only an action due before it needs to wake the loop. With none
  // pending the loop still sleeps to the deadline it last slept to, so a stream's writes, each
  // due a timeout after the last, wake it about once a timeout rather than once a write.
  Clock::time_point wake_at_ = Clock::time_point::max();
  std::uint64_t next_ = 0;
  bool stopped_ = false;
  std::jthread thread_;  // last: it uses the members above
};

}  // namespace fcmi::server
