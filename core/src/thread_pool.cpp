#include "fcmi/thread_pool.hpp"

#include <algorithm>
#include <chrono>

namespace fcmi {

namespace {
// A surface runs a few hundred short parallel loops back to back; workers wait this long for
// the next one before they sleep, so handing out work costs microseconds, not a wake-up.
constexpr auto kSpinBeforeSleep = std::chrono::microseconds(500);
}  // namespace

int DefaultThreadCount() {
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

ThreadPool::ThreadPool(int threads) {
  const int total = threads > 0 ? threads : DefaultThreadCount();
  shares_.resize(static_cast<std::size_t>(total));
  workers_.reserve(static_cast<std::size_t>(total - 1));
  for (int i = 1; i < total; ++i) {
    workers_.emplace_back([this, i] { WorkerLoop(static_cast<std::size_t>(i)); });
  }
}

ThreadPool::~ThreadPool() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
    published_.store(generation_ + 1, std::memory_order_release);
  }
  wake_.notify_all();
  for (auto& worker : workers_) worker.join();
}

bool ThreadPool::TakeItem(std::size_t self, std::size_t& item) {
  Share& own = shares_[self];
  if (own.size() > 0) {
    item = own.begin++;
  } else {
    // The far end of the largest share left: its owner works from the near end.
    Share* largest = &own;
    for (Share& share : shares_) {
      if (share.size() > largest->size()) largest = &share;
    }
    if (largest->size() == 0) return false;
    item = --largest->end;
  }
  --untaken_;
  return true;
}

void ThreadPool::RunItems(std::size_t self) {
  for (;;) {
    std::size_t item = 0;
    {
      std::lock_guard lock(mutex_);
      if (!TakeItem(self, item)) return;
    }
    try {
      (*body_)(item);
    } catch (...) {
      std::lock_guard lock(mutex_);
      if (!error_) error_ = std::current_exception();
      // Stop handing out work.
      for (Share& share : shares_) share.end = share.begin;
      untaken_ = 0;
    }
  }
}

void ThreadPool::SpinForWork(std::size_t seen) const {
  const auto until = std::chrono::steady_clock::now() + kSpinBeforeSleep;
  while (std::chrono::steady_clock::now() < until) {
    for (int i = 0; i < 64; ++i) {
      if (published_.load(std::memory_order_acquire) != seen) return;
    }
    std::this_thread::yield();
  }
}

void ThreadPool::WorkerLoop(std::size_t self) {
  std::size_t seen = 0;
  for (;;) {
    SpinForWork(seen);
    {
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return stopping_ || generation_ != seen; });
      if (stopping_) return;
      seen = generation_;
      ++active_;
      busy_.store(active_, std::memory_order_release);
    }
    RunItems(self);
    {
      std::lock_guard lock(mutex_);
      --active_;
      busy_.store(active_, std::memory_order_release);
    }
    done_.notify_all();
  }
}

void ThreadPool::ParallelFor(std::size_t count, const std::function<void(std::size_t)>& body) {
  if (count == 0) return;
  {
    std::lock_guard lock(mutex_);
    body_ = &body;
    const std::size_t threads = shares_.size();
    for (std::size_t t = 0; t < threads; ++t) {
      shares_[t] = {count * t / threads, count * (t + 1) / threads};
    }
    untaken_ = count;
    error_ = nullptr;
    ++generation_;
    published_.store(generation_, std::memory_order_release);
  }
  wake_.notify_all();
  RunItems(0);
  // The workers finish within microseconds of the caller, most of the time: wait for them
  // spinning before sleeping on the condition variable.
  const auto until = std::chrono::steady_clock::now() + kSpinBeforeSleep;
  while (busy_.load(std::memory_order_acquire) != 0 && std::chrono::steady_clock::now() < until) {
    std::this_thread::yield();
  }
  std::exception_ptr error;
  {
    std::unique_lock lock(mutex_);
    done_.wait(lock, [&] { return active_ == 0 && untaken_ == 0; });
    body_ = nullptr;
    error = error_;
  }
  if (error) std::rethrow_exception(error);
}

}  // namespace fcmi
