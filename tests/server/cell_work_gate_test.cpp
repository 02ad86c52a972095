#include "cell_work_gate.hpp"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <future>
#include <optional>
#include <stdexcept>
#include <thread>

namespace fcmi::server {
namespace {

constexpr std::chrono::milliseconds kPoll{1};

// Waits, without depending on timing, until `polls` counts at least `n` checks of a waiter.
void AwaitPolls(const std::atomic<int>& polls, int n) {
  while (polls.load() < n) std::this_thread::yield();
}

TEST(CellWorkGate, ACallerBeyondTheSlotsWaitsUntilOneIsGivenBack) {
  CellWorkGate gate(1);
  std::optional<CellWorkGate::Pass> first = gate.Enter([] {}, kPoll);
  std::atomic<int> polls = 0;
  std::atomic<bool> entered = false;
  auto second = std::async(std::launch::async, [&] {
    const CellWorkGate::Pass pass = gate.Enter([&] { ++polls; }, kPoll);
    entered = true;
  });
  AwaitPolls(polls, 3);  // it has checked three times, so it is waiting
  EXPECT_FALSE(entered.load());
  first.reset();
  second.get();
  EXPECT_TRUE(entered.load());
  // Both slots free again: two callers in at once on a gate of two.
  CellWorkGate two(2);
  const CellWorkGate::Pass a = two.Enter([] { FAIL() << "waited with a slot free"; }, kPoll);
  const CellWorkGate::Pass b = two.Enter([] { FAIL() << "waited with a slot free"; }, kPoll);
}

TEST(CellWorkGate, WhatTheCheckThrowsEndsTheWait) {
  CellWorkGate gate(1);
  const CellWorkGate::Pass held = gate.Enter([] {}, kPoll);
  int polls = 0;
  EXPECT_THROW((void)gate.Enter(
                   [&] {
                     if (++polls == 2) throw std::runtime_error("cancelled");
                   },
                   kPoll),
               std::runtime_error);
  EXPECT_EQ(polls, 2);
}

}  // namespace
}  // namespace fcmi::server
