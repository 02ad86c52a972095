#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace fcmi {

// A fixed set of worker threads that runs one parallel loop at a time. Work items are
// handed out dynamically, so callers that need deterministic results must make each
// item's effect independent of which thread runs it.
class ThreadPool {
 public:
  // threads <= 0 means one per hardware core.
  explicit ThreadPool(int threads = 0);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  [[nodiscard]] int size() const { return static_cast<int>(workers_.size()) + 1; }

  // Runs body(i) for i in [0, count) on all threads (the caller's included) and waits.
  // The first exception thrown by body is rethrown here after the loop drains.
  void ParallelFor(std::size_t count, const std::function<void(std::size_t)>& body);

 private:
  void WorkerLoop();
  void RunItems();
  // Busy-waits briefly for a loop newer than `seen` to be published.
  void SpinForWork(std::size_t seen) const;

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable done_;
  const std::function<void(std::size_t)>* body_ = nullptr;
  std::size_t count_ = 0;
  std::size_t next_ = 0;
  std::size_t generation_ = 0;
  std::atomic<std::size_t> published_{0};  // generation_, readable without the lock
  std::atomic<int> busy_{0};               // active_, readable without the lock
  int active_ = 0;
  bool stopping_ = false;
  std::exception_ptr error_;
};

[[nodiscard]] int DefaultThreadCount();

}  // namespace fcmi
