#pragma once

#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

namespace fcmi {

// A fixed set of worker threads that runs one parallel loop at a time. Each thread starts on
// its own contiguous share of the items, in order, and then takes what is left of the others'
// shares from their far ends. So item i of one loop and item i of the next usually run on
// the same thread (the data they touch stays in that core's cache), while a slow thread still
// gets help. Which thread runs an item is not fixed: callers that need deterministic results
// must make each item's effect independent of it.
class ThreadPool {
 public:
  // Starts a thread that runs `work`: how the pool starts its workers.
  using ThreadStarter = std::function<std::thread(std::function<void()> work)>;

  // threads <= 0 means DefaultThreadCount(). Throws std::system_error, naming the count, when
  // the system will not start that many threads (a process or container thread limit).
  explicit ThreadPool(int threads = 0);
  // The same with the workers started by `start`, which may throw std::system_error as
  // std::thread's constructor does: lets a test fail a start part-way.
  ThreadPool(int threads, const ThreadStarter& start);
  ~ThreadPool();
  ThreadPool(const ThreadPool&) = delete;
  ThreadPool& operator=(const ThreadPool&) = delete;

  [[nodiscard]] int size() const { return static_cast<int>(workers_.size()) + 1; }

  // Runs body(i) for i in [0, count) on all threads (the caller's included) and waits.
  // The caller's share is the first. The first exception thrown by body is rethrown here
  // after the loop drains. One loop at a time: a call from another thread while a loop runs
  // throws std::logic_error. A call from inside a body of this pool runs its items on the
  // calling thread, in order (every thread of the pool is already busy with the outer loop).
  void ParallelFor(std::size_t count, const std::function<void(std::size_t)>& body);

 private:
  // Items [begin, end) of one thread's share not yet taken.
  struct Share {
    std::size_t begin = 0;
    std::size_t end = 0;
    [[nodiscard]] std::size_t size() const { return end - begin; }
  };

  void StartWorkers(int total, const ThreadStarter& start);
  void StopWorkers();
  void RunLoop(std::size_t count, const std::function<void(std::size_t)>& body);
  void WorkerLoop(std::size_t self);
  void RunItems(std::size_t self);
  // The next item for thread `self`, under the lock; false when none is left.
  bool TakeItem(std::size_t self, std::size_t& item);
  // Busy-waits briefly for a loop newer than `seen` to be published.
  void SpinForWork(std::size_t seen) const;

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::condition_variable done_;
  const std::function<void(std::size_t)>* body_ = nullptr;
  std::vector<Share> shares_;  // one per thread; the caller's is shares_[0]
  std::size_t untaken_ = 0;
  std::size_t generation_ = 0;
  std::atomic<std::size_t> published_{0};  // generation_, readable without the lock
  std::atomic<int> busy_{0};               // active_, readable without the lock
  int active_ = 0;
  bool stopping_ = false;
  std::exception_ptr error_;
  std::atomic<bool> looping_{false};  // a ParallelFor is running
};

// One thread per CPU this process may use: the CPUs of its affinity mask, capped by the
// smallest cgroup CPU quota (v2 cpu.max, or v1 cpu.cfs_quota_us / cpu.cfs_period_us) set on its
// cgroup (found in /proc/self/cgroup) or on one above it; at least 1. A container limited to
// 2 CPUs on a 64-core host gets 2.
[[nodiscard]] int DefaultThreadCount();

// The CPUs a cgroup CPU quota allows, rounded up: from cgroup v2's cpu.max ("max 100000" for no
// quota, or "<quota> <period>"), and from cgroup v1's cpu.cfs_quota_us (-1 for no quota) and
// cpu.cfs_period_us. nullopt for no quota and for contents that are not a valid quota.
[[nodiscard]] std::optional<int> CpuQuotaFromCgroupV2(std::string_view cpu_max);
[[nodiscard]] std::optional<int> CpuQuotaFromCgroupV1(std::string_view quota_us,
                                                      std::string_view period_us);
// The cgroup path of a controller in the contents of /proc/self/cgroup: `controller` empty for
// cgroup v2's single hierarchy ("0::/path"), else a v1 controller such as "cpu", which may be
// listed with others ("3:cpu,cpuacct:/path"). nullopt where it is not listed.
[[nodiscard]] std::optional<std::string> CgroupPath(std::string_view proc_self_cgroup,
                                                    std::string_view controller);

}  // namespace fcmi
