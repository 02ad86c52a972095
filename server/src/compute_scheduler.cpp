#include "compute_scheduler.hpp"

#include <spdlog/spdlog.h>

#include <chrono>

namespace fcmi::server {

ComputeScheduler::ComputeScheduler(int threads) : pool_(threads), thread_([this] { Loop(); }) {}

ComputeScheduler::~ComputeScheduler() {
  Stop();
  thread_.join();
}

void ComputeScheduler::Stop() {
  std::deque<std::function<void()>> dropped;
  {
    const std::scoped_lock lock(mutex_);
    stopping_ = true;
    dropped.swap(tasks_);
  }
  wake_.notify_all();
  // Destroyed outside the lock: a dropped job's promise breaks, and its waiter wakes.
  dropped.clear();
}

std::size_t ComputeScheduler::queued() const {
  const std::scoped_lock lock(mutex_);
  return tasks_.size() - std::min(tasks_.size(), abandoned_.load());
}

void ComputeScheduler::Post(std::function<void()> task) { Enqueue(std::move(task), false); }

void ComputeScheduler::PostFirst(std::function<void()> task) { Enqueue(std::move(task), true); }

void ComputeScheduler::Enqueue(std::function<void()> task, bool first) {
  {
    const std::scoped_lock lock(mutex_);
    if (stopping_) return;  // dropped, as by Stop
    if (first) {
      tasks_.push_front(std::move(task));
    } else {
      tasks_.push_back(std::move(task));
    }
  }
  wake_.notify_one();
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
      wake_.wait(lock, [this] { return stopping_ || !tasks_.empty(); });
      if (stopping_) return;
      task = std::move(tasks_.front());
      tasks_.pop_front();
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
