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
  workers_.reserve(static_cast<std::size_t>(total - 1));
  for (int i = 1; i < total; ++i) {
    workers_.emplace_back([this] { WorkerLoop(); });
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

void ThreadPool::RunItems() {
  for (;;) {
    std::size_t item = 0;
    {
      std::lock_guard lock(mutex_);
      if (next_ >= count_) return;
      item = next_++;
    }
    try {
      (*body_)(item);
    } catch (...) {
      std::lock_guard lock(mutex_);
      if (!error_) error_ = std::current_exception();
      next_ = count_;  // stop handing out work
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

void ThreadPool::WorkerLoop() {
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
    RunItems();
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
    count_ = count;
    next_ = 0;
    error_ = nullptr;
    ++generation_;
    published_.store(generation_, std::memory_order_release);
  }
  wake_.notify_all();
  RunItems();
  // The workers finish within microseconds of the caller, most of the time: wait for them
  // spinning before sleeping on the condition variable.
  const auto until = std::chrono::steady_clock::now() + kSpinBeforeSleep;
  while (busy_.load(std::memory_order_acquire) != 0 && std::chrono::steady_clock::now() < until) {
    std::this_thread::yield();
  }
  std::exception_ptr error;
  {
    std::unique_lock lock(mutex_);
    done_.wait(lock, [&] { return active_ == 0 && next_ >= count_; });
    body_ = nullptr;
    error = error_;
  }
  if (error) std::rethrow_exception(error);
}

}  // namespace fcmi
