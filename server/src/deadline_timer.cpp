#include "deadline_timer.hpp"

namespace fcmi::server {

DeadlineTimer::DeadlineTimer() : thread_([this](const std::stop_token& stop) { Loop(stop); }) {}

DeadlineTimer::~DeadlineTimer() {
  thread_.request_stop();
  thread_.join();
}

DeadlineTimer::Pending::~Pending() {
  const std::scoped_lock lock(owner_->mutex_);
  owner_->actions_.erase(key_);
}

DeadlineTimer::Pending DeadlineTimer::At(Clock::time_point due, std::function<void()> action) {
  return {*this, Add(due, std::move(action))};
}

void DeadlineTimer::Post(Clock::time_point due, std::function<void()> action) {
  (void)Add(due, std::move(action));
}

DeadlineTimer::Key DeadlineTimer::Add(Clock::time_point due, std::function<void()> action) {
  Key key;
  bool earliest = false;
  {
    const std::scoped_lock lock(mutex_);
    key = {due, next_++};
    earliest = actions_.empty() || key < actions_.begin()->first;
    actions_.emplace(key, std::move(action));
  }
  // The loop sleeps until the earliest deadline it knows of.
  if (earliest) wake_.notify_one();
  return key;
}

void DeadlineTimer::Loop(const std::stop_token& stop) {
  std::unique_lock lock(mutex_);
  while (!stop.stop_requested()) {
    if (actions_.empty()) {
      wake_.wait(lock, stop, [&] { return !actions_.empty(); });
      continue;
    }
    const Key next = actions_.begin()->first;
    const bool changed = wake_.wait_until(lock, stop, next.first, [&] {
      return actions_.empty() || actions_.begin()->first != next;
    });
    if (changed || stop.stop_requested() || Clock::now() < next.first) continue;
    auto node = actions_.extract(actions_.begin());
    node.mapped()();
  }
}

}  // namespace fcmi::server
