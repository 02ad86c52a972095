#include "fcmi/thread_pool.hpp"

#include <gtest/gtest.h>
#include <sched.h>

#include <atomic>
#include <chrono>
#include <climits>
#include <functional>
#include <latch>
#include <mutex>
#include <optional>
#include <stdexcept>
#include <string>
#include <system_error>
#include <thread>
#include <utility>
#include <vector>

namespace fcmi {
namespace {

TEST(ThreadPool, RunsEveryItemExactlyOnce) {
  for (const int threads : {1, 2, 5}) {
    ThreadPool pool(threads);
    EXPECT_EQ(pool.size(), threads);
    for (const std::size_t count : {0U, 1U, 7U, 1000U}) {
      std::vector<std::atomic<int>> hits(count);
      pool.ParallelFor(count, [&](std::size_t i) { hits[i].fetch_add(1); });
      for (std::size_t i = 0; i < count; ++i) ASSERT_EQ(hits[i].load(), 1) << i;
    }
  }
}

TEST(ThreadPool, ManyShortLoopsBackToBack) {
  ThreadPool pool(3);
  std::atomic<long> total{0};
  for (int loop = 0; loop < 2000; ++loop) {
    pool.ParallelFor(4, [&](std::size_t i) { total += static_cast<long>(i); });
  }
  EXPECT_EQ(total.load(), 2000L * 6);
}

TEST(ThreadPool, RethrowsTheFirstErrorAndStaysUsable) {
  ThreadPool pool(2);
  EXPECT_THROW(pool.ParallelFor(100,
                                [](std::size_t i) {
                                  if (i == 37) throw std::runtime_error("item 37");
                                }),
               std::runtime_error);
  std::atomic<int> ran{0};
  pool.ParallelFor(10, [&](std::size_t) { ++ran; });
  EXPECT_EQ(ran.load(), 10);
}

// The caller's share is the first items; a worker that is done with its own share takes
// what is left of a slow one from the far end.
TEST(ThreadPool, SharesStartInOrderAndASlowShareIsHelped) {
  ThreadPool pool(2);
  const std::thread::id caller = std::this_thread::get_id();
  std::mutex mutex;
  std::vector<std::thread::id> ran_on(8);
  pool.ParallelFor(8, [&](std::size_t i) {
    {
      const std::scoped_lock lock(mutex);
      ran_on[i] = std::this_thread::get_id();
    }
    // The caller's share (items 0-3) is slow, the worker's fast.
    if (i < 4) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  });
  EXPECT_EQ(ran_on[0], caller);
  for (std::size_t i = 4; i < 8; ++i) EXPECT_NE(ran_on[i], caller) << i;
  // The worker finished its share in microseconds and took item 3 while the caller slept.
  EXPECT_NE(ran_on[3], caller);
}

TEST(ThreadPool, DefaultSizeIsTheDefaultThreadCount) {
  const ThreadPool pool;
  EXPECT_EQ(pool.size(), DefaultThreadCount());
  EXPECT_GE(DefaultThreadCount(), 1);
}

// The default follows the affinity mask, not the host's cores: a thread pinned to one CPU gets
// 1. (On a one-CPU machine this cannot tell the two apart.)
TEST(ThreadPool, DefaultFollowsTheAffinityMask) {
  int pinned_default = 0;
  std::thread pinned([&] {
    cpu_set_t mask;
    CPU_ZERO(&mask);
    ASSERT_EQ(sched_getaffinity(0, sizeof(mask), &mask), 0);
    int first = 0;
    while (!CPU_ISSET(first, &mask)) ++first;
    CPU_ZERO(&mask);
    CPU_SET(first, &mask);
    ASSERT_EQ(sched_setaffinity(0, sizeof(mask), &mask), 0);
    pinned_default = DefaultThreadCount();
  });
  pinned.join();
  EXPECT_EQ(pinned_default, 1);
}

// The cgroup of a controller, as /proc/self/cgroup lists it under v2 and v1.
TEST(DefaultThreadCount, FindsItsCgroupInProcSelfCgroup) {
  EXPECT_EQ(CgroupPath("0::/system.slice/fcmi.service\n", ""), "/system.slice/fcmi.service");
  const std::string v1 = "12:memory:/a\n3:cpu,cpuacct:/kubepods/pod1/c2\n0::/\n";
  EXPECT_EQ(CgroupPath(v1, "cpu"), "/kubepods/pod1/c2");
  EXPECT_EQ(CgroupPath(v1, "cpuacct"), "/kubepods/pod1/c2");
  EXPECT_EQ(CgroupPath(v1, ""), "/");
  EXPECT_EQ(CgroupPath(v1, "cpuset"), std::nullopt);
  EXPECT_EQ(CgroupPath("garbage\n:\n", "cpu"), std::nullopt);
  EXPECT_EQ(CgroupPath("", ""), std::nullopt);
}

TEST(ThreadPool, ReadsCgroupV2CpuMax) {
  EXPECT_EQ(CpuQuotaFromCgroupV2("max 100000\n"), std::nullopt);
  EXPECT_EQ(CpuQuotaFromCgroupV2("200000 100000\n"), 2);
  EXPECT_EQ(CpuQuotaFromCgroupV2("150000 100000"), 2);  // rounded up
  EXPECT_EQ(CpuQuotaFromCgroupV2("100000 100000\n"), 1);
  EXPECT_EQ(CpuQuotaFromCgroupV2("5000 100000\n"), 1);
  EXPECT_EQ(CpuQuotaFromCgroupV2("9223372036854775807 1"), INT_MAX);
  for (const char* bad :
       {"", "\n", "max", "200000", "abc 100000", "200000 abc", "2e5 100000", "200000 0", "0 100000",
        "-1 100000", "200000 100000 5", "200000x 100000", "99999999999999999999 100000"}) {
    EXPECT_EQ(CpuQuotaFromCgroupV2(bad), std::nullopt) << '"' << bad << '"';
  }
}

TEST(ThreadPool, ReadsCgroupV1CfsQuota) {
  EXPECT_EQ(CpuQuotaFromCgroupV1("-1\n", "100000\n"), std::nullopt);
  EXPECT_EQ(CpuQuotaFromCgroupV1("250000\n", "100000\n"), 3);
  EXPECT_EQ(CpuQuotaFromCgroupV1("50000", "100000"), 1);
  EXPECT_EQ(CpuQuotaFromCgroupV1("400000\n", "100000\n"), 4);
  const std::pair<const char*, const char*> bad[] = {
      {"", "100000"},         {"abc", "100000"}, {"100000", ""},   {"100000", "0"},
      {"100000 5", "100000"}, {"0", "100000"},   {"100000", "-5"}, {"max", "100000"}};
  for (const auto& [quota, period] : bad) {
    EXPECT_EQ(CpuQuotaFromCgroupV1(quota, period), std::nullopt) << quota << " / " << period;
  }
}

// A pids limit is the usual reason a start fails, but a test cannot rely on one: RLIMIT_NPROC
// does not bind root (nor a process with CAP_SYS_RESOURCE), and a pids cgroup needs privileges.
// So the pool's thread starter fails the third start, as std::thread does at the limit.
TEST(ThreadPool, AFailedThreadStartStopsTheStartedWorkersAndSaysWhat) {
  std::atomic<int> finished{0};
  int starts = 0;
  const ThreadPool::ThreadStarter start = [&](std::function<void()> work) {
    if (++starts == 3) {
      throw std::system_error(std::make_error_code(std::errc::resource_unavailable_try_again),
                              "thread");
    }
    return std::thread([&finished, work = std::move(work)] {
      work();
      ++finished;
    });
  };
  try {
    const ThreadPool pool(6, start);
    ADD_FAILURE() << "the pool started";
  } catch (const std::system_error& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("could not start 6 threads"), std::string::npos) << what;
    EXPECT_NE(what.find("fewer threads"), std::string::npos) << what;
    EXPECT_EQ(e.code(), std::errc::resource_unavailable_try_again);
  }
  // The two workers that started have run to their end and been joined.
  EXPECT_EQ(finished.load(), 2);
}

// A loop issued from a body runs on the thread of that body, and every pair of outer and inner
// items runs once (the nested call must not replace the outer loop's remaining items).
TEST(ThreadPool, ALoopInsideABodyRunsOnItsThread) {
  ThreadPool pool(3);
  constexpr std::size_t kOuter = 64;
  constexpr std::size_t kInner = 5;
  std::vector<std::atomic<int>> hits(kOuter * kInner);
  pool.ParallelFor(kOuter, [&](std::size_t i) {
    const std::thread::id outer_thread = std::this_thread::get_id();
    pool.ParallelFor(kInner, [&](std::size_t k) {
      EXPECT_EQ(std::this_thread::get_id(), outer_thread);
      hits[i * kInner + k].fetch_add(1);
    });
  });
  for (std::size_t i = 0; i < hits.size(); ++i) ASSERT_EQ(hits[i].load(), 1) << i;
}

// A second thread's loop would overwrite the running loop's shares and body. The first loop's
// body holds the loop open until the second thread's call has returned or thrown; the second
// loop's own body lets it go too, so that a pool that accepted the call cannot hang the test.
TEST(ThreadPool, RefusesALoopFromAnotherThreadWhileOneRuns) {
  ThreadPool pool(2);
  std::latch running(1);
  std::latch release(1);
  std::atomic<bool> released{false};
  const auto let_go = [&] {
    if (!released.exchange(true)) release.count_down();
  };
  bool refused = false;
  std::thread other([&] {
    running.wait();
    try {
      pool.ParallelFor(1, [&](std::size_t) { let_go(); });
    } catch (const std::logic_error& e) {
      refused = true;
      EXPECT_NE(std::string(e.what()).find("one loop at a time"), std::string::npos);
    }
    let_go();
  });
  pool.ParallelFor(1, [&](std::size_t) {
    running.count_down();
    release.wait();
  });
  other.join();
  EXPECT_TRUE(refused);
  // The refusal left the pool as it was.
  std::atomic<int> ran{0};
  pool.ParallelFor(10, [&](std::size_t) { ++ran; });
  EXPECT_EQ(ran.load(), 10);
}

}  // namespace
}  // namespace fcmi
