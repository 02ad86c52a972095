#include "fcmi/thread_pool.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <stdexcept>
#include <thread>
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

TEST(ThreadPool, DefaultUsesEveryCore) {
  const ThreadPool pool;
  EXPECT_EQ(pool.size(), DefaultThreadCount());
  EXPECT_GE(DefaultThreadCount(), 1);
}

}  // namespace
}  // namespace fcmi
