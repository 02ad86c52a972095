#include "deadline_timer.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <thread>
#include <vector>

namespace fcmi::server {
namespace {

using Clock = DeadlineTimer::Clock;
using std::chrono::milliseconds;

// Waits up to two seconds for `done`.
template <typename Done>
bool Await(Done done) {
  for (int i = 0; i < 400 && !done(); ++i) std::this_thread::sleep_for(milliseconds(5));
  return done();
}

TEST(DeadlineTimer, RunsActionsInDeadlineOrderNotBeforeTheirDeadlines) {
  DeadlineTimer timer;
  std::mutex mutex;
  std::vector<int> order;
  std::vector<bool> on_time;
  const Clock::time_point start = Clock::now();
  for (const int ms : {60, 20, 40}) {
    const Clock::time_point due = start + milliseconds(ms);
    timer.Post(due, [&, ms, due] {
      const std::scoped_lock lock(mutex);
      order.push_back(ms);
      on_time.push_back(Clock::now() >= due);
    });
  }
  ASSERT_TRUE(Await([&] {
    const std::scoped_lock lock(mutex);
    return order.size() == 3;
  }));
  EXPECT_EQ(order, (std::vector<int>{20, 40, 60}));
  EXPECT_EQ(on_time, (std::vector<bool>{true, true, true}));
}

TEST(DeadlineTimer, AnEarlierDeadlineWakesATimerWaitingForALaterOne) {
  DeadlineTimer timer;
  std::atomic<bool> late{false};
  std::atomic<bool> early{false};
  timer.Post(Clock::now() + std::chrono::hours(1), [&] { late = true; });
  std::this_thread::sleep_for(milliseconds(20));  // the loop now sleeps for an hour
  timer.Post(Clock::now() + milliseconds(10), [&] { early = true; });
  EXPECT_TRUE(Await([&] { return early.load(); }));
  EXPECT_FALSE(late);
}

TEST(DeadlineTimer, AWithdrawnActionNeverRuns) {
  DeadlineTimer timer;
  std::atomic<bool> ran{false};
  std::atomic<bool> kept{false};
  {
    const DeadlineTimer::Pending withdrawn =
        timer.At(Clock::now() + milliseconds(30), [&] { ran = true; });
  }
  const DeadlineTimer::Pending pending =
      timer.At(Clock::now() + milliseconds(60), [&] { kept = true; });
  EXPECT_TRUE(Await([&] { return kept.load(); }));
  EXPECT_FALSE(ran);
}

// What lets a write's watch end safely: once the handle is gone, its call may go too.
TEST(DeadlineTimer, WithdrawingWaitsForTheActionRunningNow) {
  DeadlineTimer timer;
  std::atomic<bool> started{false};
  std::atomic<bool> finished{false};
  {
    const DeadlineTimer::Pending pending = timer.At(Clock::now(), [&] {
      started = true;
      std::this_thread::sleep_for(milliseconds(200));
      finished = true;
    });
    ASSERT_TRUE(Await([&] { return started.load(); }));
  }  // withdrawn here
  EXPECT_TRUE(finished);
}

TEST(DeadlineTimer, ActionsStillPendingAtTheEndNeverRun) {
  std::atomic<bool> ran{false};
  {
    DeadlineTimer timer;
    timer.Post(Clock::now() + milliseconds(100), [&] { ran = true; });
  }
  std::this_thread::sleep_for(milliseconds(200));
  EXPECT_FALSE(ran);
}

}  // namespace
}  // namespace fcmi::server
