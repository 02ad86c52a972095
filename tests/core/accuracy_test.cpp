// The fast surface against the continuous-angle MI (the oracle with 10x the beams), on shipped
// maps, next to the exact N-beam sum, which is the natural yardstick.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <random>

#include "error_figures.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/surface.hpp"
#include "fcmi/thread_pool.hpp"
#include "test_maps.hpp"

namespace fcmi {
namespace {

using testing::ErrorFigures;
using testing::Figures;

struct Comparison {
  ErrorFigures fast;
  ErrorFigures exact;
};

Comparison Compare(const OccupancyGrid& grid, int beams, int cells, const char* label) {
  const MiParams params{.beams = beams};
  const Surface<float> fast = ComputeSurface(grid, params);
  const PoseEvaluator oracle(grid, params);
  std::mt19937_64 rng(2024);
  std::uniform_int_distribution<int> pick_x(0, grid.width() - 1);
  std::uniform_int_distribution<int> pick_y(0, grid.height() - 1);
  std::vector<std::pair<int, int>> sampled(static_cast<std::size_t>(cells));
  for (auto& c : sampled) c = {pick_x(rng), pick_y(rng)};
  std::vector<double> truth(sampled.size());
  std::vector<double> exact(sampled.size());
  std::vector<double> estimate(sampled.size());
  ThreadPool pool;
  pool.ParallelFor(sampled.size(), [&](std::size_t i) {
    const auto [x, y] = sampled[i];
    truth[i] = oracle.EvaluateCell(x, y, 10 * beams);
    exact[i] = oracle.EvaluateCell(x, y, beams);
    estimate[i] = fast.at(x, y);
  });
  const Comparison c{Figures(estimate, truth), Figures(exact, truth)};
  std::printf(
      "[accuracy] %-28s beams %4d  fast L1 %5.2f%% median %5.2f%% p95 %5.2f%%   "
      "exact-sum L1 %5.2f%% median %5.2f%% p95 %5.2f%%\n",
      label, beams, 100 * c.fast.relative_l1, 100 * c.fast.median, 100 * c.fast.p95,
      100 * c.exact.relative_l1, 100 * c.exact.median, 100 * c.exact.p95);
  return c;
}

class ShippedMapAccuracy : public ::testing::TestWithParam<const char*> {};

TEST_P(ShippedMapAccuracy, MeetsTargetsAt200Beams) {
  const Comparison c = Compare(testing::ShippedMap(GetParam()), 200, 800, GetParam());
  EXPECT_LE(c.fast.relative_l1, 0.035);
  EXPECT_LE(c.fast.p95, 0.20);
  // No worse than the exact sum, up to the sampling noise of a few hundred cells (on maps
  // where the exact sum is already within a fraction of a percent, both are that small).
  EXPECT_LE(c.fast.relative_l1, c.exact.relative_l1 + 0.002);
  EXPECT_LE(c.fast.p95, c.exact.p95 + 0.003);
}

TEST_P(ShippedMapAccuracy, MeetsTargetAt800Beams) {
  const Comparison c = Compare(testing::ShippedMap(GetParam()), 800, 300, GetParam());
  EXPECT_LE(c.fast.relative_l1, 0.015);
}

// depot is left out: once its thresholds are applied it is fully known and its MI is zero.
INSTANTIATE_TEST_SUITE_P(Maps, ShippedMapAccuracy,
                         ::testing::Values("classroom_incomplete", "cubicles",
                                           "classroom_incomplete_small", "bucket", "tb3_sandbox"));

TEST(RandomMapAccuracy, Reported) {
  // Every cell uncertain: beams end within a few cells, so the exact sum has almost no
  // angular aliasing and what remains is the layout's start-point offset (second order after
  // the tent weights). Measured about 1.1% L1 and 3.6% p95.
  const Comparison c = Compare(testing::RandomMap(200, 200, 77), 200, 400, "random 200x200");
  EXPECT_LE(c.fast.relative_l1, 0.02);
  EXPECT_LE(c.fast.p95, 0.06);
  const Comparison rooms = Compare(testing::RandomRooms(240, 200, 78), 200, 600, "rooms 240x200");
  EXPECT_LE(rooms.fast.relative_l1, 0.02);
  EXPECT_LE(rooms.fast.p95, 0.05);
}

}  // namespace
}  // namespace fcmi
