#pragma once

#include <atomic>
#include <condition_variable>
#include <deque>
#include <functional>
#include <future>
#include <list>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "fcmi/thread_pool.hpp"

namespace fcmi::server {

// Thrown inside a task that noticed its request was cancelled.
struct TaskCancelled : std::exception {
  [[nodiscard]] const char* what() const noexcept override { return "cancelled"; }
};

using CancelFlag = std::shared_ptr<std::atomic<bool>>;

// One compute thread that runs tasks each with the whole thread pool. Tasks are posted to
// lanes, which take turns, one task each, and each lane runs its tasks in the order they came:
// map refreshes (at most one queued per map) share one lane, and each client's request jobs
// have a lane of their own, so computation is fair across maps, one client's many requests
// delay only its own, and one surface uses every core.
class ComputeScheduler {
 public:
  explicit ComputeScheduler(int threads);
  ~ComputeScheduler();
  ComputeScheduler(const ComputeScheduler&) = delete;
  ComputeScheduler& operator=(const ComputeScheduler&) = delete;

  // The pool, for use inside tasks only.
  [[nodiscard]] ThreadPool& pool() { return pool_; }
  [[nodiscard]] std::size_t queued() const;
  // The threads a task computes with.
  [[nodiscard]] int threads() const { return pool_.size(); }

  // Queues a task in `lane` (the map refreshes' lane when empty).
  void Post(std::function<void()> task, const std::string& lane = {});
  // Ahead of every queued task: for quick work that must not wait for whole passes.
  void PostFirst(std::function<void()> task);
  // Shutting down: tasks not yet started are dropped (their jobs end with TaskCancelled), and
  // running ones should stop at their next check of stopping().
  void Stop();
  [[nodiscard]] bool stopping() const { return stopping_.load(); }
  // Called on the compute thread with each task's duration in seconds.
  void SetObserver(std::function<void(double)> observer);

  // Runs job(flag) on the compute thread and waits for it. While waiting, `cancelled` is
  // polled; once it returns true the flag is set, and the job is skipped if it has not
  // started. A running job should check the flag and throw TaskCancelled. Rethrows what the
  // job threw. `lane` as for Post.
  template <typename R>
  R Run(std::function<R(const std::atomic<bool>&)> job, const std::function<bool()>& cancelled,
        const std::string& lane = {});

 private:
  using Task = std::function<void()>;
  // The next task to run; mutex_ held, some task queued.
  Task TakeNext();
  void Loop();

  ThreadPool pool_;
  mutable std::mutex mutex_;
  std::condition_variable wake_;
  std::deque<Task> first_;                         // PostFirst's, ahead of the lanes
  std::map<std::string, std::deque<Task>> lanes_;  // only lanes with tasks
  // Those lanes, in the order of their turns: a list, so that a turn moves to the back without
  // taking memory (the compute thread must not fail between two tasks).
  std::list<std::string> turns_;
  std::size_t tasks_ = 0;  // in first_ and the lanes
  std::function<void(double)> observer_;
  // Set under mutex_ (so that waits on wake_ see it) and read without it by stopping().
  std::atomic<bool> stopping_{false};
  // Jobs still queued whose callers have gone: skipped when reached, and not counted as queued.
  std::atomic<std::size_t> abandoned_{0};
  std::thread thread_;
};

template <typename R>
R ComputeScheduler::Run(std::function<R(const std::atomic<bool>&)> job,
                        const std::function<bool()>& cancelled, const std::string& lane) {
  enum : int { kQueued, kRunning, kAbandoned };
  auto flag = std::make_shared<std::atomic<bool>>(false);
  auto state = std::make_shared<std::atomic<int>>(kQueued);
  auto promise = std::make_shared<std::promise<R>>();
  std::future<R> result = promise->get_future();
  Post(
      [this, job = std::move(job), flag, state, promise] {
        int queued = kQueued;
        // An abandoned job's caller is gone, and with it what the job refers to.
        if (!state->compare_exchange_strong(queued, kRunning)) {
          --abandoned_;  // counted before it was marked, so never below zero
          return;
        }
        try {
          if (flag->load()) throw TaskCancelled();
          promise->set_value(job(*flag));
        } catch (...) {
          promise->set_exception(std::current_exception());
        }
      },
      lane);
  while (result.wait_for(std::chrono::milliseconds(20)) != std::future_status::ready) {
    if ((cancelled && cancelled()) || stopping()) {
      flag->store(true);
      // Not started yet: leave it queued (it will be skipped) instead of waiting for the
      // compute thread to reach it, which can take a whole pass of a large map.
      int queued = kQueued;
      ++abandoned_;
      if (state->compare_exchange_strong(queued, kAbandoned)) throw TaskCancelled();
      --abandoned_;
    }
  }
  try {
    return result.get();
  } catch (const std::future_error&) {
    throw TaskCancelled();  // dropped by Stop before it ran
  }
}

}  // namespace fcmi::server
