#include "fcmi/oracle.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <numbers>
#include <random>
#include <stdexcept>

#include "fcmi/ray_trace.hpp"
#include "test_maps.hpp"

namespace fcmi {
namespace {

TEST(TraceRay, LengthsAddUpToTheDistanceToTheEdge) {
  const GridGeometry g{20, 10, 1.0, {}};
  for (int j = 0; j < 40; ++j) {
    const double theta = 2.0 * std::numbers::pi * j / 40 + 0.01;
    const GridPoint start{7.5, 4.5};
    double total = 0.0;
    int cells = 0;
    TraceRay(g, start, theta, [&](std::size_t, double length) {
      EXPECT_GE(length, 0.0);
      EXPECT_LE(length, std::sqrt(2.0) + 1e-12);
      total += length;
      ++cells;
    });
    // Distance from start to the boundary of [0, 20] x [0, 10] along theta.
    const double dx = std::cos(theta);
    const double dy = std::sin(theta);
    const double tx = dx > 0 ? (20 - start.x) / dx : (dx < 0 ? -start.x / dx : 1e300);
    const double ty = dy > 0 ? (10 - start.y) / dy : (dy < 0 ? -start.y / dy : 1e300);
    EXPECT_NEAR(total, std::min(tx, ty), 1e-9);
    EXPECT_GT(cells, 0);
  }
}

// Points outside the grid, however far, and NaN anywhere give an empty ray: converting them to
// cell indices first would be undefined (the sanitized build runs this test).
TEST(TraceRay, FarAndNonFinitePointsCrossNothing) {
  const GridGeometry g{20, 10, 1.0, {}};
  const double nan = std::nan("");
  const double inf = std::numeric_limits<double>::infinity();
  const GridPoint points[] = {{1e300, 4.5}, {-1e300, 4.5}, {4.5, 1e18},  {4.5, -3e9},
                              {nan, 4.5},   {4.5, nan},    {inf, 4.5},   {4.5, -inf},
                              {20.0, 4.5},  {4.5, 10.0},   {-1e-12, 0.5}};
  for (const GridPoint& p : points) {
    int visits = 0;
    TraceRay(g, p, 0.3, [&](std::size_t, double) { ++visits; });
    EXPECT_EQ(visits, 0) << p.x << ", " << p.y;
  }
  for (const double theta : {nan, inf, -inf}) {
    int visits = 0;
    TraceRay(g, {7.5, 4.5}, theta, [&](std::size_t, double) { ++visits; });
    EXPECT_EQ(visits, 0) << theta;
  }
  const OccupancyGrid grid = testing::RandomMap(20, 10, 3);
  const PoseEvaluator oracle(grid, MiParams{.beams = 16});
  EXPECT_EQ(oracle.Evaluate({1e300, -1e300}), 0.0);
  EXPECT_EQ(oracle.EvaluateWorld({nan, 2.0}, 0.0, 1.0), 0.0);
}

// A ray through a cell's corner touches its diagonal neighbours only by rounding; which of
// them it grazes must not decide whether an occupied one blocks it.
TEST(TraceRay, ACornerIsNotACrossing) {
  const GridGeometry g{4, 4, 1.0, {}};
  for (const double theta : {kFullCircle / 8, 3 * kFullCircle / 8, 5 * kFullCircle / 8}) {
    TraceRay(g, {1.5, 1.5}, theta,
             [&](std::size_t, double length) { EXPECT_GE(length, kMinCrossingLength) << theta; });
  }
  // Two maps mirrored across y = x, 8 beams (one at 45 degrees, through (0,0)'s corner).
  const MiParams params{.beams = 8};
  double mi[2];
  for (int mirror = 0; mirror < 2; ++mirror) {
    std::vector<float> cells(16, 0.0F);
    cells[mirror == 0 ? g.Index(1, 0) : g.Index(0, 1)] = 1.0F;
    cells[g.Index(3, 3)] = 0.5F;
    mi[mirror] = PoseEvaluator(OccupancyGrid(g, cells), params).EvaluateCell(0, 0);
  }
  EXPECT_GT(mi[0], 1.0);
  EXPECT_NEAR(mi[0], mi[1], 1e-9 * mi[0]);
}

// Rates computed as the rays cross their cells give what the table of every cell's rate gives,
// bit for bit: on a real map (runs of equal values, unknown cells), on a random one (every
// cell its own value), and with per-metre semantics.
TEST(PoseEvaluator, ABorrowingEvaluatorGivesWhatTheRateTableGives) {
  struct Case {
    OccupancyGrid grid;
    MiParams params;
  };
  const std::vector<Case> cases = {
      {testing::ShippedMap("classroom_incomplete_small"), MiParams{.beams = 90}},
      {testing::RandomMap(40, 30, 4), MiParams{.beams = 64, .p_unknown = 0.3}},
      {testing::RandomRooms(50, 40, 2),
       MiParams{.beams = 48, .p_unknown = 0.6, .semantics = Semantics::kPerMetre}},
  };
  std::mt19937_64 rng(6);
  for (const Case& c : cases) {
    const PoseEvaluator table(c.grid, c.params);
    const PoseEvaluator borrowing = PoseEvaluator::OverBorrowedGrid(c.grid, c.params);
    const GridGeometry& g = c.grid.geometry();
    std::uniform_real_distribution<double> x(0.0, g.width);
    std::uniform_real_distribution<double> y(0.0, g.height);
    std::uniform_real_distribution<double> turn(0.0, kFullCircle);
    double sum = 0.0;
    for (int i = 0; i < 40; ++i) {
      const GridPoint pose{x(rng), y(rng)};
      const double heading = turn(rng);
      const double expected = table.Evaluate(pose, heading, 2.0);
      EXPECT_EQ(borrowing.Evaluate(pose, heading, 2.0), expected) << pose.x << ", " << pose.y;
      sum += expected;
    }
    EXPECT_GT(sum, 0.0);
  }
}

TEST(PoseEvaluator, BeamsAreHeldToTheLimitOfTheParameters) {
  const PoseEvaluator oracle(testing::RandomRooms(10, 10, 1), MiParams{.beams = 16});
  EXPECT_THROW((void)oracle.Evaluate({5, 5}, 0.0, kFullCircle, kMaxBeams + 1),
               std::invalid_argument);
  EXPECT_GT(oracle.Evaluate({5, 5}, 0.0, kFullCircle, 64), 0.0);
}

// The same pose, given in world coordinates (whose round trip moves it by about 1e-16), gives
// the same MI, 45 degree beams included.
TEST(PoseEvaluator, ACellCentreInWorldCoordinatesGivesTheCellsMi) {
  // Free space scattered with single occupied cells, which 45 degree beams pass corner to corner.
  std::vector<float> cells(40 * 40, 0.2F);
  for (std::size_t i = 0; i < cells.size(); i += 7) cells[i] = 1.0F;
  const OccupancyGrid grid({40, 40, 0.05, {-3.2, 7.9, 0.3}}, cells);
  const PoseEvaluator oracle(grid, MiParams{.beams = 200});
  for (int y = 0; y < 40; y += 3) {
    for (int x = 0; x < 40; x += 3) {
      const double cell = oracle.EvaluateCell(x, y);
      EXPECT_NEAR(oracle.EvaluateWorld(grid.CellCentreWorld(x, y)), cell, 1e-9 * cell)
          << x << ", " << y;
    }
  }
}

// A heading or yaw many turns out means the direction (cos, sin) of it, as the map's own
// rotation of its cells does: a world heading along the map's x axis (read off the world
// positions of two cells) is the grid heading 0, and a heading of 1e17 rad looks where
// (cos 1e17, sin 1e17) points. Unreduced differences, or a reduction by the double nearest
// 2 pi, look elsewhere.
TEST(PoseEvaluator, HeadingsAndYawsFarBeyondOneTurnKeepTheirDirection) {
  const OccupancyGrid random = testing::RandomMap(30, 20, 8);
  const std::vector<float> cells(random.cells().begin(), random.cells().end());
  const MiParams params{.beams = 72};
  const GridPoint start{12.5, 9.5};
  for (const double yaw : {0.0, 2.5, 1e17, -3e300}) {
    const OccupancyGrid grid({30, 20, 0.1, {1.0, 2.0, yaw}}, cells);
    const PoseEvaluator oracle(grid, params);
    const WorldPoint from = grid.CellCentreWorld(12, 9);
    const WorldPoint along_x = grid.CellCentreWorld(13, 9);
    const double x_axis = std::atan2(along_x.y - from.y, along_x.x - from.x);
    for (const double grid_heading : {0.0, 0.4, 2.0}) {
      const double expected = oracle.Evaluate(start, grid_heading, 1.0);
      EXPECT_GT(expected, 0.0);
      EXPECT_NEAR(oracle.EvaluateWorld(from, x_axis + grid_heading, 1.0), expected, 1e-9 * expected)
          << "yaw " << yaw << ", grid heading " << grid_heading;
    }
    for (const double heading : {1e17, -1e300, 1e300}) {
      const double direction = std::atan2(std::sin(heading), std::cos(heading));
      const double expected = oracle.EvaluateWorld(from, direction, 1.0);
      EXPECT_NEAR(oracle.EvaluateWorld(from, heading, 1.0), expected, 1e-9 * expected)
          << "yaw " << yaw << ", heading " << heading;
    }
  }
}

TEST(PoseEvaluator, RefusesHeadingsAndFieldsOfViewOutOfRange) {
  const PoseEvaluator oracle(testing::RandomMap(10, 10, 2), MiParams{.beams = 16});
  const double nan = std::nan("");
  const double inf = std::numeric_limits<double>::infinity();
  for (const double heading : {nan, inf, -inf}) {
    EXPECT_THROW((void)oracle.Evaluate({5.5, 5.5}, heading, 1.0), std::invalid_argument);
  }
  for (const double fov : {nan, -1.0, 0.0, 7.0, inf}) {
    EXPECT_THROW((void)oracle.Evaluate({5.5, 5.5}, 0.0, fov), std::invalid_argument) << fov;
  }
  EXPECT_GT(oracle.Evaluate({5.5, 5.5}, 0.0, kFullCircle), 0.0);
}

TEST(PoseEvaluator, KnownMapHoldsNoInformation) {
  std::vector<float> cells(30 * 20, 0.0F);
  for (int x = 0; x < 30; ++x) cells[5 * 30 + x] = 1.0F;
  const OccupancyGrid grid({30, 20, 1.0, {}}, cells);
  const PoseEvaluator oracle(grid, MiParams{});
  EXPECT_LT(oracle.EvaluateCell(10, 10), 1e-20);
  EXPECT_LT(oracle.EvaluateCell(3, 2), 1e-20);
}

TEST(PoseEvaluator, MirrorSymmetricMapGivesMirrorSymmetricMi) {
  const OccupancyGrid base = testing::RandomMap(31, 17, 4);
  std::vector<float> mirrored(base.cells().begin(), base.cells().end());
  for (int y = 0; y < 17; ++y) {
    for (int x = 0; x < 31; ++x) mirrored[y * 31 + x] = base.at(30 - x, y);
  }
  const OccupancyGrid flip({31, 17, 1.0, {}}, mirrored);
  const MiParams params{.beams = 64};
  const PoseEvaluator a(base, params);
  const PoseEvaluator b(flip, params);
  // Beams at 2 pi j / 64 are symmetric about the y axis, so x -> 30 - x maps the scan onto
  // itself.
  for (const auto& [x, y] : {std::pair{3, 4}, {15, 8}, {29, 16}}) {
    EXPECT_NEAR(a.EvaluateCell(x, y), b.EvaluateCell(30 - x, y), 1e-9 * a.EvaluateCell(x, y));
  }
}

TEST(PoseEvaluator, FieldsOfViewPartitionTheCircle) {
  const OccupancyGrid grid = testing::RandomMap(40, 40, 9);
  const PoseEvaluator oracle(grid, MiParams{.beams = 120});
  const GridPoint p{20.3, 17.8};
  const double full = oracle.Evaluate(p);
  double parts = 0.0;
  for (int i = 0; i < 4; ++i) {
    parts +=
        oracle.Evaluate(p, std::numbers::pi / 4 + i * std::numbers::pi / 2, std::numbers::pi / 2);
  }
  EXPECT_NEAR(parts, full, 1e-9 * full);
  EXPECT_LT(oracle.Evaluate(p, 0.0, std::numbers::pi / 2), full);
}

TEST(PoseEvaluator, WorldPosesUseTheOrigin) {
  OccupancyGrid local = testing::RandomMap(25, 25, 2);
  std::vector<float> cells(local.cells().begin(), local.cells().end());
  const OccupancyGrid moved({25, 25, 0.1, {5.0, -3.0, std::numbers::pi / 2}}, cells);
  const PoseEvaluator a(local, MiParams{.beams = 50});
  const PoseEvaluator b(moved, MiParams{.beams = 50});
  // Grid point (10.5, 4.5) of the rotated map is at world (5 - 0.45, -3 + 1.05).
  const double quarter = std::numbers::pi / 2;
  const double direct = a.Evaluate({10.5, 4.5}, 0.3, quarter);
  EXPECT_NEAR(b.EvaluateWorld({5.0 - 0.45, -3.0 + 1.05}, 0.3 + quarter, quarter), direct,
              1e-9 * direct);
  EXPECT_EQ(b.EvaluateWorld({100.0, 100.0}), 0.0);
}

TEST(PoseEvaluator, WallsHideUncertainSpace) {
  // Uncertain space to the right; a closed box of walls around (5, 20) hides it.
  std::vector<float> cells(41 * 41, 0.0F);
  for (int y = 0; y < 41; ++y) {
    for (int x = 25; x < 41; ++x) cells[y * 41 + x] = 0.5F;
  }
  const OccupancyGrid open({41, 41, 1.0, {}}, cells);
  for (int i = 2; i <= 8; ++i) {
    for (const int j : {2, 8}) {
      cells[(18 + j - 2) * 41 + (3 + i - 2)] = 1.0F;  // top and bottom walls
      cells[(18 + i - 2) * 41 + (3 + j - 2)] = 1.0F;  // left and right walls
    }
  }
  const OccupancyGrid boxed({41, 41, 1.0, {}}, cells);
  EXPECT_GT(PoseEvaluator(open, MiParams{}).EvaluateCell(5, 20), 1.0);
  EXPECT_LT(PoseEvaluator(boxed, MiParams{}).EvaluateCell(5, 20), 1e-20);
}

}  // namespace
}  // namespace fcmi
