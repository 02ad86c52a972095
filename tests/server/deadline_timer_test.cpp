#include "deadline_timer.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <memory>
#include <mutex>
#include <thread>
#include <vector>

namespace fcmi::server {
namespace {

using Clock = DeadlineTimer::Clock;
using std::chrono::milliseconds;

// Waits up to ten seconds for `done`.
template <typename Done>
bool Await(Done done) {
  for (int i = 0; i < 2000 && !done(); ++i) std::this_thread::sleep_for(milliseconds(5));
  return done();
}

// Holds the timer's thread in an action until released (at the latest when destroyed), so that
// what the test sets up meanwhile cannot run early however slowly the test runs.
class Latch {
 public:
  explicit Latch(DeadlineTimer& timer) {
    timer.Post(Clock::now(), [state = state_] {
      state->entered = true;
      while (!state->released) std::this_thread::sleep_for(milliseconds(1));
    });
    EXPECT_TRUE(Await([this] { return state_->entered.load(); }));
  }
  ~Latch() { Release(); }
  Latch(const Latch&) = delete;
  Latch& operator=(const Latch&) = delete;
  void Release() { state_->released = true; }

 private:
  struct State {
    std::atomic<bool> entered{false};
    std::atomic<bool> released{false};
  };
  std::shared_ptr<State> state_ = std::make_shared<State>();
};

TEST(DeadlineTimer, RunsActionsInDeadlineOrderNotBeforeTheirDeadlines) {
  DeadlineTimer timer;
  Latch latch(timer);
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
  latch.Release();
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

// With nothing pending the loop sleeps to its last deadline: an action due before that still
// wakes it.
TEST(DeadlineTimer, AnActionAfterAWithdrawnOneRunsOnTime) {
  DeadlineTimer timer;
  {
    const DeadlineTimer::Pending withdrawn = timer.At(Clock::now() + std::chrono::hours(1), [] {});
  }
  std::atomic<bool> ran{false};
  timer.Post(Clock::now() + milliseconds(10), [&] { ran = true; });
  EXPECT_TRUE(Await([&] { return ran.load(); }));
}

TEST(DeadlineTimer, AWithdrawnActionNeverRuns) {
  DeadlineTimer timer;
  Latch latch(timer);
  std::atomic<bool> ran{false};
  std::atomic<bool> kept{false};
  {
    const DeadlineTimer::Pending withdrawn = timer.At(Clock::now(), [&] { ran = true; });
  }
  const DeadlineTimer::Pending pending = timer.At(Clock::now(), [&] { kept = true; });
  latch.Release();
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

// Actions run without the timer's lock: a slow one does not hold up making or withdrawing
// others.
TEST(DeadlineTimer, ARunningActionDoesNotBlockTheTimersUsers) {
  DeadlineTimer timer;
  Latch latch(timer);
  // Were actions run under the timer's lock, the handle below would wait for this.
  std::atomic<bool> measured{false};
  const std::jthread release([&] {
    for (int i = 0; i < 300 && !measured; ++i) std::this_thread::sleep_for(milliseconds(10));
    latch.Release();
  });
  const auto start = Clock::now();
  {
    const DeadlineTimer::Pending other = timer.At(Clock::now() + milliseconds(1), [] {});
  }
  EXPECT_LT(Clock::now() - start, std::chrono::seconds(2));
  measured = true;
}

TEST(DeadlineTimer, ActionsStillPendingAtTheEndNeverRun) {
  std::atomic<bool> ran{false};
  {
    DeadlineTimer timer;
    timer.Post(Clock::now() + std::chrono::hours(1), [&] { ran = true; });
  }
  EXPECT_FALSE(ran);
}

// For a shutdown: Stop waits for the action running, and drops the pending ones and every one
// posted later (their captures are freed, so none is kept to run).
TEST(DeadlineTimer, StopWaitsForTheRunningActionAndDropsTheRest) {
  DeadlineTimer timer;
  std::atomic<bool> started{false};
  std::atomic<bool> finished{false};
  timer.Post(Clock::now(), [&] {
    started = true;
    std::this_thread::sleep_for(milliseconds(200));
    finished = true;
  });
  auto pending = std::make_shared<int>(0);
  const std::weak_ptr<int> pending_alive = pending;
  timer.Post(Clock::now() + std::chrono::hours(1), [kept = std::move(pending)] { (void)kept; });
  ASSERT_TRUE(Await([&] { return started.load(); }));
  EXPECT_FALSE(pending_alive.expired());
  timer.Stop();
  EXPECT_TRUE(finished);
  EXPECT_TRUE(pending_alive.expired());
  auto later = std::make_shared<int>(0);
  const std::weak_ptr<int> later_alive = later;
  timer.Post(Clock::now(), [kept = std::move(later)] { (void)kept; });
  EXPECT_TRUE(later_alive.expired());
}

}  // namespace
}  // namespace fcmi::server
