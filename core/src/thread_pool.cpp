#include "fcmi/thread_pool.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>
#include <chrono>
#include <climits>
#include <cstdint>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <system_error>
#include <utility>

#if defined(__linux__)
#include <sched.h>

#include <cerrno>
#endif

namespace fcmi {

namespace {
// A surface runs a few hundred short parallel loops back to back; workers wait this long for
// the next one before they sleep, so handing out work costs microseconds, not a wake-up.
constexpr auto kSpinBeforeSleep = std::chrono::microseconds(500);

// The pool whose loop body this thread is running, if any: a ParallelFor from inside a body
// must not publish a loop over the one whose items are running.
thread_local const ThreadPool* running_body_of = nullptr;

// Sets running_body_of for a scope (the caller of a loop may itself run another pool's body).
class RunningBodyOf {
 public:
  explicit RunningBodyOf(const ThreadPool* pool)
      : previous_(std::exchange(running_body_of, pool)) {}
  ~RunningBodyOf() { running_body_of = previous_; }
  RunningBodyOf(const RunningBodyOf&) = delete;
  RunningBodyOf& operator=(const RunningBodyOf&) = delete;

 private:
  const ThreadPool* previous_;
};

// Holds a pool's loop flag, which a second concurrent loop would find set.
class LoopClaim {
 public:
  explicit LoopClaim(std::atomic<bool>& looping) : looping_(looping) {
    if (looping_.exchange(true, std::memory_order_acq_rel)) {
      throw std::logic_error(
          "ThreadPool::ParallelFor called from another thread while a loop runs: a pool runs "
          "one loop at a time");
    }
  }
  ~LoopClaim() { looping_.store(false, std::memory_order_release); }
  LoopClaim(const LoopClaim&) = delete;
  LoopClaim& operator=(const LoopClaim&) = delete;

 private:
  std::atomic<bool>& looping_;
};

std::thread StartThread(std::function<void()> work) { return std::thread(std::move(work)); }

// Rethrows the exception being handled, a failed thread start named for the user.
[[noreturn]] void RethrowStartFailure(int total, std::size_t started) {
  try {
    throw;
  } catch (const std::system_error& e) {
    throw std::system_error(e.code(), "could not start " + std::to_string(total) +
                                          " threads (only " + std::to_string(started + 1) +
                                          " started); ask for fewer threads");
  }
}

// The whitespace-separated words of `text`.
std::vector<std::string_view> Words(std::string_view text) {
  std::vector<std::string_view> words;
  std::size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i])) != 0) ++i;
    const std::size_t begin = i;
    while (i < text.size() && std::isspace(static_cast<unsigned char>(text[i])) == 0) ++i;
    if (i > begin) words.push_back(text.substr(begin, i - begin));
  }
  return words;
}

std::optional<std::int64_t> ParseInteger(std::string_view word) {
  std::int64_t value = 0;
  const auto [end, error] = std::from_chars(word.data(), word.data() + word.size(), value);
  if (error != std::errc() || end != word.data() + word.size()) return std::nullopt;
  return value;
}

// ceil(quota / period) CPUs; nullopt unless both are positive integers.
std::optional<int> QuotaCpus(std::string_view quota, std::string_view period) {
  const std::optional<std::int64_t> q = ParseInteger(quota);
  const std::optional<std::int64_t> p = ParseInteger(period);
  if (!q || !p || *q <= 0 || *p <= 0) return std::nullopt;
  const std::int64_t cpus = *q / *p + (*q % *p != 0 ? 1 : 0);
  return static_cast<int>(std::min<std::int64_t>(cpus, INT_MAX));
}

// The one word of a file like cpu.cfs_quota_us, or an empty view when it holds another count.
std::string_view OnlyWord(std::string_view text) {
  const std::vector<std::string_view> words = Words(text);
  return words.size() == 1 ? words[0] : std::string_view();
}

std::optional<std::string> ReadFile(const char* path) {
  const std::ifstream in(path);
  if (!in) return std::nullopt;
  std::ostringstream text;
  text << in.rdbuf();
  return std::move(text).str();
}

// The CPUs in this thread's affinity mask; nullopt where it cannot be read.
std::optional<int> AffinityCpuCount() {
#if defined(__linux__)
  // A fixed cpu_set_t holds 1024 CPUs; the kernel refuses a mask smaller than its own.
  for (std::size_t sets = 1; sets <= 64; sets *= 2) {
    std::vector<cpu_set_t> mask(sets);
    const std::size_t bytes = sets * sizeof(cpu_set_t);
    if (sched_getaffinity(0, bytes, mask.data()) == 0) return CPU_COUNT_S(bytes, mask.data());
    if (errno != EINVAL) break;
  }
#endif
  return std::nullopt;
}

std::optional<int> Smaller(std::optional<int> a, std::optional<int> b) {
  if (!a) return b;
  if (!b) return a;
  return std::min(*a, *b);
}

// The smallest quota of `directory` (under `mount`) and of each cgroup above it: a quota set
// on a parent (a systemd slice's CPUQuota, a pod's limit) binds its children too.
template <typename QuotaAt>
std::optional<int> SmallestQuotaUpTo(const std::string& mount, std::string directory,
                                     const QuotaAt& quota_at) {
  std::optional<int> smallest;
  for (;;) {
    smallest = Smaller(smallest, quota_at(mount + directory));
    if (directory.empty() || directory == "/") return smallest;
    directory.resize(directory.rfind('/'));
  }
}

// The CPU quota of this process's cgroup. A container with its own cgroup namespace (the
// default under cgroup v2) sees its own cgroup at the root of /sys/fs/cgroup; without one, the
// cgroup is found from /proc/self/cgroup.
std::optional<int> CgroupCpuQuota() {
  const std::string own = ReadFile("/proc/self/cgroup").value_or("");
  if (ReadFile("/sys/fs/cgroup/cgroup.controllers")) {
    return SmallestQuotaUpTo("/sys/fs/cgroup", CgroupPath(own, "").value_or(""),
                             [](const std::string& dir) -> std::optional<int> {
                               const auto cpu_max = ReadFile((dir + "/cpu.max").c_str());
                               return cpu_max ? CpuQuotaFromCgroupV2(*cpu_max) : std::nullopt;
                             });
  }
  return SmallestQuotaUpTo("/sys/fs/cgroup/cpu", CgroupPath(own, "cpu").value_or(""),
                           [](const std::string& dir) -> std::optional<int> {
                             const auto quota = ReadFile((dir + "/cpu.cfs_quota_us").c_str());
                             const auto period = ReadFile((dir + "/cpu.cfs_period_us").c_str());
                             return quota && period ? CpuQuotaFromCgroupV1(*quota, *period)
                                                    : std::nullopt;
                           });
}
}  // namespace

std::optional<int> CpuQuotaFromCgroupV2(std::string_view cpu_max) {
  const std::vector<std::string_view> words = Words(cpu_max);
  if (words.size() != 2 || words[0] == "max") return std::nullopt;
  return QuotaCpus(words[0], words[1]);
}

std::optional<int> CpuQuotaFromCgroupV1(std::string_view quota_us, std::string_view period_us) {
  return QuotaCpus(OnlyWord(quota_us), OnlyWord(period_us));
}

std::optional<std::string> CgroupPath(std::string_view proc_self_cgroup,
                                      std::string_view controller) {
  std::size_t begin = 0;
  while (begin < proc_self_cgroup.size()) {
    const std::size_t end = std::min(proc_self_cgroup.find('\n', begin), proc_self_cgroup.size());
    const std::string_view line = proc_self_cgroup.substr(begin, end - begin);
    begin = end + 1;
    // "<id>:<controllers, comma-separated; empty for v2>:<path>"
    const std::size_t first = line.find(':');
    const std::size_t second = first == std::string_view::npos ? first : line.find(':', first + 1);
    if (second == std::string_view::npos) continue;
    const std::string_view controllers = line.substr(first + 1, second - first - 1);
    bool listed = controllers == controller;
    for (std::size_t at = 0; !listed && !controller.empty() && at <= controllers.size();) {
      const std::size_t comma = std::min(controllers.find(',', at), controllers.size());
      listed = controllers.substr(at, comma - at) == controller;
      at = comma + 1;
    }
    if (listed) return std::string(line.substr(second + 1));
  }
  return std::nullopt;
}

int DefaultThreadCount() {
  // hardware_concurrency() counts every core of the host, whatever the process may use.
  int cpus = AffinityCpuCount().value_or(static_cast<int>(std::thread::hardware_concurrency()));
  if (const std::optional<int> quota = CgroupCpuQuota()) cpus = std::min(cpus, *quota);
  return std::max(1, cpus);
}

ThreadPool::ThreadPool(int threads) : ThreadPool(threads, StartThread) {}

ThreadPool::ThreadPool(int threads, const ThreadStarter& start) {
  const int total = threads > 0 ? threads : DefaultThreadCount();
  shares_.resize(static_cast<std::size_t>(total));
  try {
    StartWorkers(total, start);
  } catch (...) {
    // No destructor runs for a constructor that throws: the workers started (which point at
    // this pool) must be stopped here, or destroying them joinable would terminate.
    StopWorkers();
    RethrowStartFailure(total, workers_.size());
  }
}

void ThreadPool::StartWorkers(int total, const ThreadStarter& start) {
  workers_.reserve(static_cast<std::size_t>(total - 1));
  for (int i = 1; i < total; ++i) {
    workers_.push_back(start([this, i] { WorkerLoop(static_cast<std::size_t>(i)); }));
  }
}

ThreadPool::~ThreadPool() { StopWorkers(); }

void ThreadPool::StopWorkers() {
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
  // A worker runs only this pool's bodies.
  running_body_of = this;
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
  if (running_body_of == this) {
    // Every thread of the pool is running the outer loop, this one included.
    for (std::size_t i = 0; i < count; ++i) body(i);
    return;
  }
  const LoopClaim claim(looping_);
  if (count == 0) return;
  const RunningBodyOf running(this);
  RunLoop(count, body);
}

void ThreadPool::RunLoop(std::size_t count, const std::function<void(std::size_t)>& body) {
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
