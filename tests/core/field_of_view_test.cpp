#include "fcmi/field_of_view.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>
#include <set>
#include <utility>

#include "error_figures.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/thread_pool.hpp"
#include "sweep.hpp"
#include "test_maps.hpp"

namespace fcmi {
namespace {

constexpr double kPi = std::numbers::pi;

TEST(FieldOfViewWindow, HoldsTheBeamsThePerPoseQuerySees) {
  for (const int beams : {8, 36, 200, 201}) {
    const double dtheta = kFullCircle / beams;
    for (const double fov : {kPi / 2, kPi, 1.0, 3 * dtheta, 2.5 * dtheta, kFullCircle}) {
      const BeamWindow window = FieldOfViewWindow(beams, fov);
      for (int h = 0; h < beams; ++h) {
        std::set<int> expected;
        for (int j = 0; j < beams; ++j) {
          if (InFieldOfView(j * dtheta, h * dtheta, fov)) expected.insert(j);
        }
        std::set<int> got;
        for (int t = 0; t < window.count; ++t) {
          got.insert(((h + window.first + t) % beams + beams) % beams);
        }
        ASSERT_EQ(got, expected) << "beams " << beams << " fov " << fov << " heading " << h;
      }
    }
  }
  EXPECT_EQ(FieldOfViewWindow(200, kPi / 2).count, 50);
  EXPECT_EQ(FieldOfViewWindow(200, kPi / 2).first, -25);
}

TEST(FieldOfViewWindow, RejectsEmptyOrOverfullFields) {
  EXPECT_THROW((void)FieldOfViewWindow(200, 0.0), std::invalid_argument);
  EXPECT_THROW((void)FieldOfViewWindow(200, -1.0), std::invalid_argument);
  EXPECT_THROW((void)FieldOfViewWindow(200, 7.0), std::invalid_argument);
  EXPECT_THROW((void)FieldOfViewWindow(200, std::numeric_limits<double>::quiet_NaN()),
               std::invalid_argument);
  // A narrow field still holds the beam it points along.
  EXPECT_EQ(FieldOfViewWindow(8, 0.1).count, 1);
  for (const double tiny : {1e-8, 1e-10, 1e-300, 2e-6, 2e-9}) {
    EXPECT_EQ(FieldOfViewWindow(200, tiny).count, 1) << tiny;
    EXPECT_EQ(FieldOfViewWindow(200, tiny).first, 0) << tiny;
    EXPECT_TRUE(InFieldOfView(0.3, 0.3, tiny)) << tiny;
    EXPECT_FALSE(InFieldOfView(0.3 + kFullCircle / 200, 0.3, tiny)) << tiny;
  }
}

TEST(NearestHeadingIndex, AnyFiniteHeadingWithinOneTurn) {
  EXPECT_EQ(NearestHeadingIndex(200, 0.0), 0);
  EXPECT_EQ(NearestHeadingIndex(200, -kFullCircle / 200), 199);
  EXPECT_EQ(NearestHeadingIndex(200, 5 * kFullCircle + kPi), 100);
  // pi / dtheta is 100.5 with 201 beams: +pi and -pi are one direction and pick one beam.
  EXPECT_EQ(NearestHeadingIndex(201, kPi), NearestHeadingIndex(201, -kPi));
  for (const double far : {1e308, -1e308, 6e305, 1e20}) {
    const int index = NearestHeadingIndex(200, far);
    EXPECT_GE(index, 0) << far;
    EXPECT_LT(index, 200) << far;
    // The direction (cos, sin) of the heading, as everywhere else.
    EXPECT_EQ(index, NearestHeadingIndex(200, std::atan2(std::sin(far), std::cos(far)))) << far;
  }
  const double inf = std::numeric_limits<double>::infinity();
  for (const double bad : {std::nan(""), inf, -inf}) {
    EXPECT_THROW((void)NearestHeadingIndex(200, bad), std::invalid_argument) << bad;
  }
  EXPECT_THROW((void)NearestHeadingIndex(0, 1.0), std::invalid_argument);
}

TEST(HeadingSurface, AnyIndexNamesAHeading) {
  const OccupancyGrid grid = testing::RandomMap(20, 15, 6);
  const MiParams params{.beams = 16};
  const std::vector<float> expected =
      ComputeHeadingSurface(grid, params, kPi / 2, std::numeric_limits<int>::max() % 16).mi;
  EXPECT_EQ(ComputeHeadingSurface(grid, params, kPi / 2, std::numeric_limits<int>::max()).mi,
            expected);
  EXPECT_EQ(ComputeHeadingSurface(grid, params, kPi / 2, 15 - 16 * 1000).mi,
            ComputeHeadingSurface(grid, params, kPi / 2, 15).mi);
}

// A best heading as reported (a float, world frame) selects the beams its MI came from: the
// per-pose query at it gives the same MI as at the exact beam angle.
TEST(BestHeading, ReportedHeadingsReproduceTheirMi) {
  const OccupancyGrid random = testing::RandomMap(60, 40, 8);
  const OccupancyGrid grid({60, 40, 0.05, {1.5, -2.0, 0.3}},
                           {random.cells().begin(), random.cells().end()});
  const MiParams params;  // 200 beams: at 90 degrees the window's bounds lie on beams
  const BestHeadingSurface best = ComputeBestHeading(grid, params, kPi / 2, 1);
  const std::vector<float> headings = best.WorldHeadings();
  const PoseEvaluator oracle(grid, params);
  int differing = 0;
  for (int y = 0; y < 40; y += 3) {
    for (int x = 0; x < 60; x += 3) {
      const WorldPoint centre = GridToWorld(grid.geometry(), {x + 0.5, y + 0.5});
      const double exact =
          oracle.EvaluateWorld(centre, best.HeadingAt(x, y) + grid.geometry().origin.yaw, kPi / 2);
      const double reported =
          oracle.EvaluateWorld(centre, headings[grid.geometry().Index(x, y)], kPi / 2);
      if (std::abs(reported - exact) > 1e-9 * exact) ++differing;
    }
  }
  EXPECT_EQ(differing, 0);
}

TEST(HeadingSurface, FourQuadrantsAddUpToTheFullCircle) {
  const OccupancyGrid grid = testing::RandomRooms(90, 70, 12);
  const MiParams params{.beams = 40};
  const Surface<float> full = ComputeSurface(grid, params);
  std::vector<double> sum(full.mi.size(), 0.0);
  for (int quadrant = 0; quadrant < 4; ++quadrant) {
    const Surface<float> part = ComputeHeadingSurface(grid, params, kPi / 2, quadrant * 10);
    for (std::size_t i = 0; i < sum.size(); ++i) sum[i] += part.mi[i];
  }
  const float peak = *std::max_element(full.mi.begin(), full.mi.end());
  for (std::size_t i = 0; i < sum.size(); ++i) {
    ASSERT_NEAR(sum[i], full.mi[i], 1e-5 * peak) << i;
  }
}

TEST(BestHeading, EqualsTheBestOfEveryHeadingSurface) {
  const OccupancyGrid grid = testing::RandomRooms(70, 50, 4);
  // Odd beam counts have no theta + pi pairs; a step wider than the window shares no beams.
  for (const auto& [beams, step] : {std::pair{36, 1}, {36, 4}, {36, 12}, {35, 1}, {35, 3}}) {
    const MiParams params{.beams = beams};
    const BestHeadingSurface best = ComputeBestHeading(grid, params, kPi / 2, step);
    std::vector<float> top(grid.geometry().CellCount(), -1.0F);
    std::vector<std::vector<float>> by_heading(static_cast<std::size_t>(params.beams));
    for (int h = 0; h < params.beams; h += step) {
      by_heading[h] = ComputeHeadingSurface(grid, params, kPi / 2, h).mi;
      for (std::size_t i = 0; i < top.size(); ++i) top[i] = std::max(top[i], by_heading[h][i]);
    }
    const float peak = *std::max_element(top.begin(), top.end());
    ASSERT_GT(peak, 0.0F);
    for (std::size_t i = 0; i < top.size(); ++i) {
      ASSERT_NEAR(best.mi[i], top[i], 2e-5 * peak) << "step " << step << " cell " << i;
      const int h = best.heading_index[i];
      ASSERT_EQ(h % step, 0);
      // The heading it names gives that MI.
      ASSERT_NEAR(by_heading[h][i], top[i], 2e-5 * peak) << "step " << step << " cell " << i;
    }
  }
}

// The groups of a list of beams are those of every beam with the others left out, in order.
TEST(BeamGroups, OfListedBeamsKeepTheOrderOfAllGroups) {
  for (const int beams : {1, 2, 7, 36, 200, 201}) {
    std::mt19937 random(static_cast<unsigned>(beams));
    for (const bool x_major : {true, false}) {
      std::vector<int> listed;
      std::vector<bool> chosen(static_cast<std::size_t>(beams), false);
      for (int j = 0; j < beams; ++j) {
        if (random() % 3 == 0) {
          listed.push_back(j);
          chosen[static_cast<std::size_t>(j)] = true;
        }
      }
      std::shuffle(listed.begin(), listed.end(), random);
      if (!listed.empty()) listed.push_back(listed.front());  // a repeat counts once
      // By the definition: beams j and j + beams / 2 together when beams is even, each beam
      // alone when it is odd, of the class's axis, in order of j.
      const bool paired = beams % 2 == 0;
      std::vector<std::vector<int>> expected;
      for (int j = 0; j < (paired ? beams / 2 : beams); ++j) {
        if (BeamIsXMajor(j, beams) != x_major) continue;
        std::vector<int> group;
        for (const int member : paired ? std::vector<int>{j, j + beams / 2} : std::vector<int>{j}) {
          if (chosen[static_cast<std::size_t>(member)]) group.push_back(member);
        }
        if (!group.empty()) expected.push_back(group);
      }
      EXPECT_EQ(detail::BeamGroups(beams, x_major, listed), expected) << beams << " " << x_major;
    }
  }
}

TEST(BestHeading, RejectsBadSteps) {
  const OccupancyGrid grid = testing::RandomMap(10, 10, 1);
  EXPECT_THROW((void)ComputeBestHeading(grid, MiParams{.beams = 8}, kPi, 0), std::invalid_argument);
  EXPECT_THROW((void)ComputeBestHeading(grid, MiParams{.beams = 8}, kPi, 9), std::invalid_argument);
}

// The 90 degree surface against the continuous-angle truth (the oracle with 10x the beams,
// same heading and field of view), next to the exact 200-beam window sum.
class FieldOfViewAccuracy : public ::testing::TestWithParam<const char*> {};

TEST_P(FieldOfViewAccuracy, MeetsTargetsAt200BeamsAnd90Degrees) {
  const OccupancyGrid grid = testing::ShippedMap(GetParam());
  const MiParams params{.beams = 200};
  const PoseEvaluator oracle(grid, params);
  std::mt19937_64 rng(99);
  std::uniform_int_distribution<int> pick_x(0, grid.width() - 1);
  std::uniform_int_distribution<int> pick_y(0, grid.height() - 1);
  std::vector<double> estimate;
  std::vector<double> exact;
  std::vector<double> truth;
  ThreadPool pool;
  for (const int heading : {0, 37, 100, 163}) {
    const Surface<float> fast = ComputeHeadingSurface(grid, params, kPi / 2, heading);
    const double angle = heading * kFullCircle / params.beams;
    std::vector<std::pair<int, int>> cells(150);
    for (auto& c : cells) c = {pick_x(rng), pick_y(rng)};
    const std::size_t base = truth.size();
    truth.resize(base + cells.size());
    exact.resize(base + cells.size());
    estimate.resize(base + cells.size());
    pool.ParallelFor(cells.size(), [&](std::size_t i) {
      const GridPoint centre{cells[i].first + 0.5, cells[i].second + 0.5};
      truth[base + i] = oracle.Evaluate(centre, angle, kPi / 2, 10 * params.beams);
      exact[base + i] = oracle.Evaluate(centre, angle, kPi / 2, params.beams);
      estimate[base + i] = fast.at(cells[i].first, cells[i].second);
    });
  }
  const testing::ErrorFigures f = testing::Figures(estimate, truth);
  const testing::ErrorFigures e = testing::Figures(exact, truth);
  std::printf(
      "[fov-accuracy] %-28s 90 deg  fast L1 %5.2f%% median %5.2f%% p95 %5.2f%%   exact-sum L1 "
      "%5.2f%% median %5.2f%% p95 %5.2f%%\n",
      GetParam(), 100 * f.relative_l1, 100 * f.median, 100 * f.p95, 100 * e.relative_l1,
      100 * e.median, 100 * e.p95);
  EXPECT_LE(f.relative_l1, 0.04);
  EXPECT_LE(f.p95, 0.20);
}

INSTANTIATE_TEST_SUITE_P(Maps, FieldOfViewAccuracy,
                         ::testing::Values("classroom_incomplete", "cubicles",
                                           "classroom_incomplete_small", "bucket", "tb3_sandbox"));

}  // namespace
}  // namespace fcmi
