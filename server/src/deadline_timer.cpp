#include "deadline_timer.hpp"

namespace fcmi::server {

DeadlineTimer::DeadlineTimer() : thread_([this](const std::stop_token& stop) { Loop(stop); }) {}

DeadlineTimer::~DeadlineTimer() { Stop(); }

void DeadlineTimer::Stop() {
  thread_.request_stop();
  if (thread_.joinable()) thread_.join();
  std::map<Key, std::function<void()>> dropped;  // destroyed without the lock
  const std::scoped_lock lock(mutex_);
  stopped_ = true;
  dropped.swap(actions_);
}

DeadlineTimer::Pending::~Pending() { owner_->Withdraw(key_); }

DeadlineTimer::Pending DeadlineTimer::At(Clock::time_point due, std::function<void()> action) {
  return {*this, Add(due, std::move(action))};
}

void DeadlineTimer::Post(Clock::time_point due, std::function<void()> action) {
  (void)Add(due, std::move(action));
}

DeadlineTimer::Key DeadlineTimer::Add(Clock::time_point due, std::function<void()> action) {
  Key key;
  bool sooner = false;
  {
    const std::scoped_lock lock(mutex_);
    key = {due, next_++};
    if (stopped_) return key;
    sooner = due < wake_at_;
    actions_.emplace(key, std::move(action));
  }
  if (sooner) wake_.notify_one();
  return key;
}

void DeadlineTimer::Withdraw(const Key& key) {
  std::unique_lock lock(mutex_);
  actions_.erase(key);
  ran_.wait(lock, [&] { return running_ != key; });
}

void DeadlineTimer::Loop(const std::stop_token& stop) {
  std::unique_lock lock(mutex_);
  while (!stop.stop_requested()) {
    const Clock::time_point now = Clock::now();
    if (!actions_.empty() && actions_.begin()->first.first <= now) {
      auto node = actions_.extract(actions_.begin());
      running_ = node.key();
      lock.unlock();
      node.mapped()();
      lock.lock();
      running_.reset();
      ran_.notify_all();
      continue;
    }
    if (!actions_.empty()) {
      wake_at_ = actions_.begin()->first.first;
    } else if (wake_at_ <= now) {
      wake_at_ = Clock::time_point::max();
    }
    const auto sooner = [&] {
      return !actions_.empty() && actions_.begin()->first.first < wake_at_;
    };
    if (wake_at_ == Clock::time_point::max()) {
      wake_.wait(lock, stop, sooner);
    } else {
      wake_.wait_until(lock, stop, wake_at_, sooner);
    }
  }
}

}  // namespace fcmi::server
