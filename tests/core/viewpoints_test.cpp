#include "fcmi/viewpoints.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <numbers>
#include <random>
#include <set>

#include "error_figures.hpp"
#include "fcmi/distance_transform.hpp"
#include "fcmi/map_state.hpp"
#include "fcmi/simulated_gain.hpp"
#include "fcmi/thread_pool.hpp"
#include "test_maps.hpp"
#include "viewpoint_selection.hpp"

namespace fcmi {
namespace {

TEST(DistanceTransform, MatchesBruteForceOnRandomMasks) {
  std::mt19937_64 rng(5);
  for (int trial = 0; trial < 20; ++trial) {
    const GridGeometry g{
        static_cast<int>(1 + rng() % 30), static_cast<int>(1 + rng() % 30), 1.0, {}};
    std::vector<std::uint8_t> obstacle(g.CellCount());
    for (auto& o : obstacle) o = rng() % 7 == 0;
    const std::vector<float> d = DistanceToObstacles(g, obstacle);
    for (int y = 0; y < g.height; ++y) {
      for (int x = 0; x < g.width; ++x) {
        // Outside the grid counts as obstacle: the ring one cell beyond each edge.
        double best = std::min({x + 1.0, y + 1.0, g.width - x + 0.0, g.height - y + 0.0});
        for (int oy = 0; oy < g.height; ++oy) {
          for (int ox = 0; ox < g.width; ++ox) {
            if (obstacle[g.Index(ox, oy)] == 0) continue;
            best = std::min(best, std::hypot(ox - x, oy - y));
          }
        }
        ASSERT_NEAR(d[g.Index(x, y)], best, 1e-5) << trial << " (" << x << ", " << y << ")";
      }
    }
  }
}

OccupancyGrid Room() {
  // 40 x 30 free room, 0.1 m cells, walls on the border, an unknown block inside.
  std::vector<float> cells(40 * 30, 0.0F);
  for (int y = 0; y < 30; ++y) {
    for (int x = 0; x < 40; ++x) {
      float& c = cells[static_cast<std::size_t>(y) * 40 + x];
      if (x == 0 || y == 0 || x == 39 || y == 29) c = 1.0F;
      if (x >= 25 && x < 30 && y >= 10 && y < 15) c = OccupancyGrid::kUnknown;
      if (x == 10 && y == 10) c = 0.5F;  // uncertain: neither free nor an obstacle
    }
  }
  return {GridGeometry{40, 30, 0.1, {1.0, 2.0, 0.0}}, std::move(cells)};
}

TEST(CandidateMask, KnownFreeCellsWithClearance) {
  const OccupancyGrid grid = Room();
  CandidateOptions options;
  std::vector<std::uint8_t> mask = CandidateMask(grid, options);
  EXPECT_EQ(mask[grid.geometry().Index(0, 0)], 0);    // wall
  EXPECT_EQ(mask[grid.geometry().Index(27, 12)], 0);  // unknown
  EXPECT_EQ(mask[grid.geometry().Index(10, 10)], 0);  // uncertain
  EXPECT_EQ(mask[grid.geometry().Index(1, 1)], 1);
  options.clearance_m = 0.25;  // 2.5 cells: centre distance at least 3 cells
  mask = CandidateMask(grid, options);
  EXPECT_EQ(mask[grid.geometry().Index(2, 5)], 0);    // 2 cells from the wall
  EXPECT_EQ(mask[grid.geometry().Index(3, 5)], 1);    // 3 cells
  EXPECT_EQ(mask[grid.geometry().Index(23, 12)], 0);  // 2 cells from the unknown block
  EXPECT_EQ(mask[grid.geometry().Index(22, 12)], 1);
  EXPECT_EQ(mask[grid.geometry().Index(10, 10)], 0);
  EXPECT_EQ(mask[grid.geometry().Index(10, 11)], 1);  // uncertain cells are no obstacles
  options.region = CellRect{5, 5, 10, 10};
  mask = CandidateMask(grid, options);
  EXPECT_EQ(mask[grid.geometry().Index(4, 7)], 0);
  EXPECT_EQ(mask[grid.geometry().Index(5, 7)], 1);
  EXPECT_EQ(mask[grid.geometry().Index(15, 7)], 0);
  options.mask.assign(grid.geometry().CellCount(), 1);
  options.mask[grid.geometry().Index(6, 7)] = 0;
  mask = CandidateMask(grid, options);
  EXPECT_EQ(mask[grid.geometry().Index(6, 7)], 0);
  EXPECT_EQ(mask[grid.geometry().Index(7, 7)], 1);
  options = {};
  options.require_known_free = false;
  mask = CandidateMask(grid, options);
  EXPECT_EQ(mask[grid.geometry().Index(0, 0)], 1);
}

TEST(CandidateMask, RejectsBadOptions) {
  const OccupancyGrid grid = Room();
  auto rejects = [&](const CandidateOptions& o) {
    EXPECT_THROW((void)CandidateMask(grid, o), std::invalid_argument);
  };
  CandidateOptions o;
  o.mask.assign(5, 1);
  rejects(o);
  o = {};
  o.region = CellRect{35, 0, 10, 5};
  rejects(o);
  o.region = CellRect{0, 0, 0, 5};
  rejects(o);
  o = {};
  o.clearance_m = -1.0;
  rejects(o);
  o.clearance_m = std::numeric_limits<double>::quiet_NaN();
  rejects(o);
  o = {};
  o.free_threshold = 0.8F;
  rejects(o);
}

TEST(TopViewpoints, GreedyBestFirstWithSeparation) {
  const OccupancyGrid grid = testing::RandomRooms(120, 90, 21);
  const Surface<float> surface = ComputeSurface(grid, MiParams{});
  ViewpointQuery query;
  query.k = 12;
  query.min_separation_m = 0.4;  // 8 cells
  const std::vector<Viewpoint> top = TopViewpoints(surface, grid, query);
  ASSERT_EQ(top.size(), 12U);
  const std::vector<std::uint8_t> mask = CandidateMask(grid, query.candidates);
  for (std::size_t i = 0; i < top.size(); ++i) {
    EXPECT_EQ(mask[grid.geometry().Index(top[i].cell_x, top[i].cell_y)], 1);
    EXPECT_FALSE(top[i].heading.has_value());
    if (i > 0) {
      EXPECT_LE(top[i].mi, top[i - 1].mi);
    }
    for (std::size_t j = 0; j < i; ++j) {
      EXPECT_GE(std::hypot(top[i].world.x - top[j].world.x, top[i].world.y - top[j].world.y),
                0.4 - 1e-9);
    }
  }
  // The first is the best candidate of all.
  float best = 0.0F;
  for (std::size_t i = 0; i < mask.size(); ++i) {
    if (mask[i] != 0) best = std::max(best, surface.mi[i]);
  }
  EXPECT_EQ(top[0].mi, best);
  EXPECT_THROW((void)TopViewpoints(surface, grid, ViewpointQuery{.k = -1}), std::invalid_argument);
}

// A fully known map has nothing to tell: no viewpoint, by either selection, though the rate
// clip leaves a tiny positive MI everywhere.
// The bucketed test of taken points answers as the test against every point does: random
// points (some in one cell, some far outside the map) and separations from none to wider
// than the map.
TEST(TakenPoints, AgreeWithTestingEveryPoint) {
  std::mt19937 random(7);
  std::uniform_real_distribution<double> coordinate(-5.0, 45.0);
  const GridGeometry geometry{40, 30, 0.5, {}};
  for (const double separation_m : {0.0, 0.2, 0.5, 1.3, 4.0, 30.0}) {
    SCOPED_TRACE(separation_m);
    detail::TakenPoints taken(geometry, separation_m);
    std::vector<GridPoint> points;
    for (int n = 0; n < 60; ++n) {
      GridPoint p{coordinate(random), coordinate(random)};
      if (n % 7 == 0) p = {12.25, 7.75};  // several in one cell
      if (n == 5) p = {1e300, -1e300};
      points.push_back(p);
      taken.Add(p);
      const double min_cells = separation_m / geometry.resolution;
      for (int y = 0; y < geometry.height; ++y) {
        for (int x = 0; x < geometry.width; ++x) {
          const bool far = std::none_of(points.begin(), points.end(), [&](const GridPoint& q) {
            const double dx = q.x - (x + 0.5);
            const double dy = q.y - (y + 0.5);
            return (std::floor(q.x) == x && std::floor(q.y) == y) ||
                   dx * dx + dy * dy < min_cells * min_cells;
          });
          ASSERT_EQ(taken.FarEnough(x, y), far) << x << ", " << y << " after " << n;
        }
      }
    }
  }
}

TEST(TopViewpoints, NoneOnAFullyKnownMap) {
  std::vector<float> cells(40 * 30, 0.0F);
  for (int x = 0; x < 40; ++x) cells[static_cast<std::size_t>(15 * 40 + x)] = 1.0F;
  const OccupancyGrid grid(GridGeometry{40, 30, 0.05, {}}, cells);
  const MiParams params{.beams = 32};
  const Surface<float> surface = ComputeSurface(grid, params);
  EXPECT_GT(*std::max_element(surface.mi.begin(), surface.mi.end()), 0.0F);
  ViewpointQuery query;
  query.k = 3;
  query.candidates.require_known_free = false;
  EXPECT_TRUE(TopViewpoints(surface, grid, query).empty());
  EXPECT_TRUE(ConditionedViewpoints(MapState(grid, params), query).empty());
  // One uncertain cell is enough to be worth a look.
  cells[0] = 0.5F;
  const OccupancyGrid one_unknown(grid.geometry(), cells);
  EXPECT_FALSE(TopViewpoints(ComputeSurface(one_unknown, params), one_unknown, query).empty());
}

// A surface of another shape is refused, even one with the same number of cells.
TEST(TopViewpoints, RefuseASurfaceOfAnotherShape) {
  const OccupancyGrid grid = testing::RandomMap(50, 40, 3);
  const OccupancyGrid transposed = testing::RandomMap(40, 50, 3);
  const Surface<float> surface = ComputeSurface(transposed, MiParams{.beams = 8});
  EXPECT_THROW((void)TopViewpoints(surface, grid, ViewpointQuery{.k = 3}), std::invalid_argument);
  EXPECT_EQ(TopViewpoints(surface, transposed, ViewpointQuery{.k = 3}).size(), 3U);
  // A best-heading surface needs a heading for every value, of at least one beam.
  BestHeadingSurface headings{grid.geometry(), 8, std::vector<float>(grid.geometry().CellCount()),
                              std::vector<std::int32_t>(grid.geometry().CellCount() - 1)};
  EXPECT_THROW((void)TopViewpoints(headings, grid, ViewpointQuery{.k = 3}), std::invalid_argument);
  headings.heading_index.push_back(0);
  headings.beams = 0;
  EXPECT_THROW((void)TopViewpoints(headings, grid, ViewpointQuery{.k = 3}), std::invalid_argument);
}

// Also for a yaw many turns out, whose fraction of a turn an unreduced sum would lose.
TEST(TopViewpoints, CarryTheBestHeadingInTheWorldFrame) {
  OccupancyGrid base = testing::RandomRooms(60, 50, 2);
  for (const double yaw : {0.5, 1e17 + 0.5}) {
    GridGeometry g = base.geometry();
    g.origin.yaw = yaw;
    const OccupancyGrid grid(g, std::vector<float>(base.cells().begin(), base.cells().end()));
    const MiParams params{.beams = 40};
    const BestHeadingSurface best = ComputeBestHeading(grid, params, std::numbers::pi / 2);
    const std::vector<Viewpoint> top = TopViewpoints(best, grid, ViewpointQuery{.k = 3});
    ASSERT_EQ(top.size(), 3U);
    const std::vector<float> world = best.WorldHeadings();
    // The map's x axis in the world, from the world positions of two cells.
    const WorldPoint from = grid.CellCentreWorld(0, 0);
    const WorldPoint along_x = grid.CellCentreWorld(1, 0);
    const double x_axis = std::atan2(along_x.y - from.y, along_x.x - from.x);
    for (const Viewpoint& v : top) {
      ASSERT_TRUE(v.heading.has_value());
      const double expected = best.HeadingAt(v.cell_x, v.cell_y) + x_axis;
      EXPECT_NEAR(std::remainder(*v.heading - expected, kFullCircle), 0.0, 1e-9) << yaw;
      EXPECT_NEAR(std::remainder(world[g.Index(v.cell_x, v.cell_y)] - expected, kFullCircle), 0.0,
                  1e-6)
          << yaw;
    }
  }
}

// Information weights (conditioning) in the fast pass against the oracle with the same
// weights: the weighted recursion is the definition's, scaled per cell.
TEST(InformationWeights, FastPassFollowsTheWeightedDefinition) {
  const OccupancyGrid grid = testing::ShippedMap("classroom_incomplete_small");
  std::mt19937_64 rng(4);
  std::uniform_real_distribution<float> unit(0.0F, 1.0F);
  std::vector<float> weights(grid.geometry().CellCount());
  for (float& w : weights) w = unit(rng);
  const MiParams params;
  SurfaceOptions options;
  options.information_weights = weights;
  const Surface<float> fast = ComputeSurface(grid, params, options);
  const PoseEvaluator oracle(grid, params, weights);
  std::vector<double> estimate;
  std::vector<double> truth;
  for (int i = 0; i < 300; ++i) {
    const int x = static_cast<int>(rng() % grid.width());
    const int y = static_cast<int>(rng() % grid.height());
    estimate.push_back(fast.at(x, y));
    truth.push_back(oracle.EvaluateCell(x, y, 10 * params.beams));
  }
  const testing::ErrorFigures f = testing::Figures(estimate, truth);
  std::printf("[weighted] fast L1 %.2f%% p95 %.2f%%\n", 100 * f.relative_l1, 100 * f.p95);
  EXPECT_LE(f.relative_l1, 0.035);
  EXPECT_LE(f.p95, 0.2);
  // All ones is the unweighted pass, bit for bit; all zeros leaves no information.
  std::vector<float> ones(weights.size(), 1.0F);
  options.information_weights = ones;
  EXPECT_EQ(ComputeSurface(grid, params, options).mi, ComputeSurface(grid, params).mi);
  std::vector<float> zeros(weights.size(), 0.0F);
  options.information_weights = zeros;
  const Surface<float> none = ComputeSurface(grid, params, options);
  const float peak = *std::max_element(fast.mi.begin(), fast.mi.end());
  EXPECT_LT(*std::max_element(none.mi.begin(), none.mi.end()), 1e-6F * peak);
}

TEST(InformationWeights, IncrementalEqualsFullRecompute) {
  const OccupancyGrid grid = testing::RandomRooms(150, 120, 6);
  const MiParams params;
  MapState state(grid, params);
  std::mt19937_64 rng(8);
  std::vector<float> weights(grid.geometry().CellCount(), 1.0F);
  for (int round = 0; round < 5; ++round) {
    std::vector<CellValue> changed;
    const int cx = static_cast<int>(rng() % 120) + 15;
    const int cy = static_cast<int>(rng() % 90) + 15;
    for (int y = cy - 12; y < cy + 12; ++y) {
      for (int x = cx - 12; x < cx + 12; ++x) {
        const float w = static_cast<float>(rng() % 1000) / 1000.0F;
        changed.push_back({x, y, w});
        weights[grid.geometry().Index(x, y)] = w;
      }
    }
    state.SubmitInformationWeights(changed);
    EXPECT_FALSE(state.Refresh().full);
  }
  SurfaceOptions options;
  options.information_weights = weights;
  const Surface<double> full = ComputeSurfaceF64(grid, params, options);
  const double peak = *std::max_element(full.mi.begin(), full.mi.end());
  for (std::size_t i = 0; i < full.mi.size(); ++i) {
    if (full.mi[i] < 0.01 * peak) continue;
    ASSERT_NEAR(state.surface().mi[i], full.mi[i], 1e-6 * full.mi[i]) << i;
  }
  EXPECT_THROW(state.SubmitInformationWeights({{0, 0, 1.5F}}), std::invalid_argument);
  EXPECT_THROW(state.SubmitInformationWeights({{150, 0, 0.5F}}), std::invalid_argument);
}

std::vector<GridPoint> Centres(const std::vector<Viewpoint>& picks) {
  std::vector<GridPoint> points;
  for (const Viewpoint& v : picks) points.push_back({v.cell_x + 0.5, v.cell_y + 0.5});
  return points;
}

// A fleet's joint gain, by Monte Carlo simulation of all its scans in shared worlds: picks
// conditioned on one another beat the plain top-k, which crowd around one peak.
TEST(ConditionedViewpoints, GainMoreJointInformationThanPlainTopK) {
  const OccupancyGrid grid = testing::ShippedMap("classroom_incomplete_small");
  const MiParams params;
  ViewpointQuery query;
  query.k = 4;
  query.min_separation_m = 3.0;
  query.candidates.free_threshold = 0.5F;
  const MapState state(grid, params);
  const std::vector<Viewpoint> plain = TopViewpoints(state.surface(), grid, query);
  const std::vector<Viewpoint> conditioned = ConditionedViewpoints(state, query);
  ASSERT_EQ(plain.size(), 4U);
  ASSERT_EQ(conditioned.size(), 4U);
  EXPECT_EQ(conditioned[0].cell_x, plain[0].cell_x);
  EXPECT_EQ(conditioned[0].cell_y, plain[0].cell_y);
  for (std::size_t i = 1; i < conditioned.size(); ++i) {
    // Each pick is worth less once the others have looked.
    EXPECT_LT(conditioned[i].mi, plain[0].mi);
  }
  SimulationOptions sim;
  sim.samples = 300;
  sim.seed = 17;
  const double plain_gain = SimulatedJointInformationGain(grid, params, Centres(plain), sim);
  const double conditioned_gain =
      SimulatedJointInformationGain(grid, params, Centres(conditioned), sim);
  std::printf("[fleet] joint simulated gain of 4 viewpoints: plain %.2f nats, conditioned %.2f\n",
              plain_gain, conditioned_gain);
  EXPECT_GT(conditioned_gain, 1.05 * plain_gain);
}

TEST(ConditionedViewpoints, ClaimedPosesConditionTheFirstPick) {
  const OccupancyGrid grid = testing::ShippedMap("classroom_incomplete_small");
  ViewpointQuery query;
  query.k = 1;
  query.candidates.free_threshold = 0.5F;
  const MapState state(grid, MiParams{});
  const Viewpoint first = ConditionedViewpoints(state, query).at(0);
  FleetOptions fleet;
  fleet.claimed.push_back({first.world, std::nullopt});
  const Viewpoint next = ConditionedViewpoints(state, query, fleet).at(0);
  EXPECT_FALSE(next.cell_x == first.cell_x && next.cell_y == first.cell_y);
  EXPECT_LT(next.mi, first.mi);
  // With a limited field of view, every pick has a heading, and claims need one.
  fleet.fov = std::numbers::pi / 2;
  EXPECT_THROW((void)ConditionedViewpoints(state, query, fleet), std::invalid_argument);
  // Bad layout options are refused for 360 degree sensors too, before any claim is traced.
  fleet.fov = kFullCircle;
  fleet.rays_per_cell = 0;
  EXPECT_THROW((void)ConditionedViewpoints(state, query, fleet), std::invalid_argument);
  fleet.rays_per_cell = 2;
  // Within the field-of-view tolerance of 2 pi is the whole circle, as for the surfaces.
  fleet.fov = kFullCircle - 5e-7;
  EXPECT_EQ(ConditionedViewpoints(state, query, fleet).at(0).cell_x, next.cell_x);
  fleet.fov = std::numbers::pi / 2;
  fleet.claimed[0].heading = 0.0;
  query.k = 2;
  const std::vector<Viewpoint> limited = ConditionedViewpoints(state, query, fleet);
  ASSERT_EQ(limited.size(), 2U);
  EXPECT_TRUE(limited[0].heading.has_value());
  EXPECT_TRUE(limited[1].heading.has_value());
}

// A claim so far from the map's origin that its grid coordinates overflow (finite world
// coordinates, half the range of doubles apart) conditions nothing, and is no undefined
// conversion on the way.
TEST(ConditionedViewpoints, AClaimBeyondTheRangeOfGridCoordinatesConditionsNothing) {
  const OccupancyGrid rooms = testing::RandomRooms(40, 30, 4);
  GridGeometry far = rooms.geometry();
  far.origin.x = -1e308;
  const OccupancyGrid grid(far, {rooms.cells().begin(), rooms.cells().end()});
  const MiParams params{.beams = 32};
  ViewpointQuery query;
  query.k = 2;
  FleetOptions fleet;
  const std::vector<Viewpoint> alone = ConditionedViewpoints(grid, params, query, fleet);
  fleet.claimed.push_back({{1e308, 0.0}, std::nullopt});
  const std::vector<Viewpoint> claimed = ConditionedViewpoints(grid, params, query, fleet);
  ASSERT_EQ(claimed.size(), alone.size());
  for (std::size_t i = 0; i < alone.size(); ++i) {
    EXPECT_EQ(claimed[i].cell_x, alone[i].cell_x);
    EXPECT_EQ(claimed[i].cell_y, alone[i].cell_y);
    EXPECT_EQ(claimed[i].mi, alone[i].mi);
  }
}

// Weights a map state already carries condition every pick, with either sensor: the scans
// multiply into them instead of replacing them.
TEST(ConditionedViewpoints, StartFromTheStatesOwnWeights) {
  const OccupancyGrid grid = testing::ShippedMap("classroom_incomplete_small");
  const MiParams params{.beams = 32};
  MapState state(grid, params);
  std::vector<CellValue> weights;
  for (int y = 0; y < grid.height(); ++y) {
    for (int x = 0; x < grid.width(); ++x) weights.push_back({x, y, 0.01F});
  }
  state.SubmitInformationWeights(weights);
  state.Refresh();
  ViewpointQuery query;
  query.k = 3;
  query.min_separation_m = 1.0;
  query.candidates.free_threshold = 0.5F;
  const std::vector<Viewpoint> full = ConditionedViewpoints(state, query);
  ASSERT_EQ(full.size(), 3U);
  EXPECT_NEAR(full[0].mi, TopViewpoints(state.surface(), grid, query).at(0).mi, 1e-9 * full[0].mi);
  for (std::size_t i = 1; i < full.size(); ++i) EXPECT_LE(full[i].mi, full[i - 1].mi * (1 + 1e-9));

  FleetOptions fleet;
  fleet.fov = std::numbers::pi / 2;
  const std::vector<Viewpoint> limited = ConditionedViewpoints(state, query, fleet);
  ASSERT_EQ(limited.size(), 3U);
  SurfaceOptions options;
  options.information_weights = state.information_weights();
  const BestHeadingSurface sweep = ComputeBestHeading(grid, params, fleet.fov, 1, options);
  EXPECT_NEAR(limited[0].mi, TopViewpoints(sweep, grid, query).at(0).mi, 1e-6 * limited[0].mi);
  for (std::size_t i = 1; i < limited.size(); ++i) {
    EXPECT_LE(limited[i].mi, limited[i - 1].mi * (1 + 1e-6));
  }
}

// With no separation asked for, a cell is still taken at most once, and a limited field of
// view between picks uses the ray density asked for: the first conditioned pick is the plain
// best of that surface.
TEST(ConditionedViewpoints, NoSeparationNeverRepeatsACell) {
  const OccupancyGrid grid = testing::RandomMap(12, 10, 4);
  const MiParams params{.beams = 16};
  ViewpointQuery query;
  query.k = 200;  // more than the 120 cells
  query.min_separation_m = 0.0;
  query.candidates.require_known_free = false;
  for (const double fov : {kFullCircle, std::numbers::pi / 2}) {
    FleetOptions fleet;
    fleet.fov = fov;
    fleet.rays_per_cell = 1;
    const std::vector<Viewpoint> picks = ConditionedViewpoints(grid, params, query, fleet);
    std::set<std::pair<int, int>> cells;
    for (const Viewpoint& v : picks) EXPECT_TRUE(cells.insert({v.cell_x, v.cell_y}).second);
    EXPECT_LE(picks.size(), grid.geometry().CellCount());
    if (fov < kFullCircle) {
      SurfaceOptions options;
      options.rays_per_cell = 1;
      const BestHeadingSurface best = ComputeBestHeading(grid, params, fov, 1, options);
      query.k = 1;
      const Viewpoint top = TopViewpoints(best, grid, query).at(0);
      query.k = 200;
      ASSERT_FALSE(picks.empty());
      EXPECT_EQ(picks[0].cell_x, top.cell_x);
      EXPECT_EQ(picks[0].cell_y, top.cell_y);
    }
  }
}

TEST(ConditionedViewpoints, ProgressCanAbandonTheSelection) {
  const OccupancyGrid grid = testing::RandomMap(20, 20, 5);
  ViewpointQuery query;
  query.k = 5;
  query.candidates.require_known_free = false;
  FleetOptions fleet;
  int calls = 0;
  fleet.progress = [&](double done) {
    EXPECT_GE(done, 0.0);
    EXPECT_LE(done, 1.0);
    if (++calls == 3) throw std::runtime_error("abandoned");
  };
  EXPECT_THROW((void)ConditionedViewpoints(grid, MiParams{.beams = 16}, query, fleet),
               std::runtime_error);
  EXPECT_EQ(calls, 3);
}

// With 360 degree sensors too, each pick's pass reports from within it, so that a caller can
// stop a long one; a map state's own callback hears nothing of the selection's passes.
TEST(ConditionedViewpoints, ProgressComesFromWithinEachPick) {
  const OccupancyGrid grid = testing::RandomMap(40, 30, 5);
  int state_reports = 0;
  MapStateOptions options;
  options.progress = [&](double) { ++state_reports; };
  const MapState state(grid, MiParams{.beams = 16}, options);
  const int after_build = state_reports;
  ViewpointQuery query;
  query.k = 2;
  query.candidates.require_known_free = false;
  for (const bool from_state : {true, false}) {
    SCOPED_TRACE(from_state);
    FleetOptions fleet;
    std::vector<double> reports;
    fleet.progress = [&](double done) { reports.push_back(done); };
    (void)(from_state ? ConditionedViewpoints(state, query, fleet)
                      : ConditionedViewpoints(grid, MiParams{.beams = 16}, query, fleet));
    // The second pick's pass follows the first pick's scan.
    EXPECT_TRUE(std::any_of(reports.begin(), reports.end(),
                            [](double done) { return done > 0.5 && done < 1.0; }));
    EXPECT_TRUE(std::is_sorted(reports.begin(), reports.end()));
  }
  EXPECT_EQ(state_reports, after_build);
}

// Progress ends at 1, with every pick made or with fewer cells than picks asked for.
TEST(ConditionedViewpoints, ProgressEndsAtOne) {
  const OccupancyGrid grid = testing::RandomMap(12, 10, 5);
  for (const int k : {3, 500}) {
    for (const double fov : {kFullCircle, std::numbers::pi / 2}) {
      ViewpointQuery query;
      query.k = k;
      query.candidates.require_known_free = false;
      FleetOptions fleet;
      fleet.fov = fov;
      std::vector<double> reports;
      fleet.progress = [&](double done) { reports.push_back(done); };
      (void)ConditionedViewpoints(grid, MiParams{.beams = 16}, query, fleet);
      ASSERT_FALSE(reports.empty());
      EXPECT_EQ(reports.back(), 1.0) << "k " << k << " fov " << fov;
      EXPECT_TRUE(std::is_sorted(reports.begin(), reports.end())) << "k " << k << " fov " << fov;
    }
  }
}

}  // namespace
}  // namespace fcmi
