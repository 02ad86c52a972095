#include "compute_scheduler.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <chrono>

namespace fcmi::server {

ComputeScheduler::ComputeScheduler(int threads) : pool_(threads), thread_([this] { Loop(); }) {}

ComputeScheduler::~ComputeScheduler() {
  Stop();
  thread_.join();
}

void ComputeScheduler::Stop() {
  std::deque<Task> dropped_first;
  std::map<std::string, std::deque<Task>> dropped_lanes;
  {
    const std::scoped_lock lock(mutex_);
    stopping_ = true;
    dropped_first.swap(first_);
    dropped_lanes.swap(lanes_);
    turns_.clear();
    tasks_ = 0;
  }
  wake_.notify_all();
  // Destroyed outside the lock: a dropped job's promise breaks, and its waiter wakes.
  dropped_first.clear();
  dropped_lanes.clear();
}

std::size_t ComputeScheduler::queued() const {
  const std::scoped_lock lock(mutex_);
  return tasks_ - std::min(tasks_, abandoned_.load());
}

void ComputeScheduler::Post(std::function<void()> task, const std::string& lane) {
  {
    const std::scoped_lock lock(mutex_);
    if (stopping_) return;                   // dropped, as by Stop
    std::deque<Task>& tasks = lanes_[lane];  // an empty lane left by a failure is harmless
    const bool new_turn = tasks.empty();
    if (new_turn) turns_.push_back(lane);
    try {
      tasks.push_back(std::move(task));
    } catch (...) {
      if (new_turn) turns_.pop_back();  // no turn without a task
      throw;
    }
    ++tasks_;
  }
  wake_.notify_one();
}

void ComputeScheduler::PostFirst(std::function<void()> task) {
  {
    const std::scoped_lock lock(mutex_);
    if (stopping_) return;
    first_.push_front(std::move(task));
    ++tasks_;
  }
  wake_.notify_one();
}

ComputeScheduler::Task ComputeScheduler::TakeNext() {
  --tasks_;
  Task task;
  if (!first_.empty()) {
    task = std::move(first_.front());
    first_.pop_front();
    return task;
  }
  const auto tasks = lanes_.find(turns_.front());
  task = std::move(tasks->second.front());
  tasks->second.pop_front();
  if (tasks->second.empty()) {
    lanes_.erase(tasks);
    turns_.pop_front();
  } else {
    // Its next task waits for the other lanes' turns.
    turns_.splice(turns_.end(), turns_, turns_.begin());
  }
  return task;
}

void ComputeScheduler::SetObserver(std::function<void(double)> observer) {
  const std::scoped_lock lock(mutex_);
  observer_ = std::move(observer);
}

void ComputeScheduler::Loop() {
  while (true) {
    std::function<void()> task;
    std::function<void(double)> observer;
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [this] { return stopping_ || tasks_ > 0; });
      if (stopping_) return;
      task = TakeNext();
      observer = observer_;
    }
    const auto start = std::chrono::steady_clock::now();
    // Tasks report their own failures; one that escapes must not end the compute thread,
    // which every map's surfaces depend on.
    try {
      task();
    } catch (const std::exception& e) {
      spdlog::error("a compute task failed: {}", e.what());
    } catch (...) {
      spdlog::error("a compute task failed");
    }
    if (observer) {
      observer(std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    }
  }
}

}  // namespace fcmi::server
