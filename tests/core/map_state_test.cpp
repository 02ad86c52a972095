#include "fcmi/map_state.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <thread>

#include "fcmi/oracle.hpp"
#include "fcmi/surface.hpp"
#include "fcmi/thread_pool.hpp"
#include "fcmi/viewpoints.hpp"
#include "test_maps.hpp"

namespace fcmi {
namespace {

// Every incremental pass stays incremental: no re-anchoring hides an error.
MapStateOptions NeverReanchor() {
  MapStateOptions options;
  options.max_incremental_passes = std::numeric_limits<int>::max();
  options.max_relative_drift = std::numeric_limits<double>::infinity();
  options.max_work_fraction = std::numeric_limits<double>::infinity();
  return options;
}

// The incremental surface against a full recompute of the same grid: within `tolerance`
// relative wherever the MI is above 1% of the maximum.
void ExpectMatchesFullRecompute(const MapState& state, double tolerance = 1e-6,
                                const SurfaceOptions& layout = {}) {
  const Surface<double> full = ComputeSurfaceF64(state.grid(), state.params(), layout);
  const double max = *std::max_element(full.mi.begin(), full.mi.end());
  ASSERT_GT(max, 0.0);
  std::size_t compared = 0;
  double worst = 0.0;
  for (std::size_t i = 0; i < full.mi.size(); ++i) {
    if (full.mi[i] <= 0.01 * max) continue;
    ++compared;
    worst = std::max(worst, std::abs(state.surface().mi[i] - full.mi[i]) / full.mi[i]);
  }
  EXPECT_GT(compared, full.mi.size() / 10);
  EXPECT_LE(worst, tolerance) << "over " << compared << " cells";
}

CellPatch RandomPatch(std::mt19937_64& rng, const GridGeometry& g, int max_side) {
  std::uniform_int_distribution<int> side(1, max_side);
  CellPatch patch;
  patch.width = side(rng);
  patch.height = side(rng);
  patch.x = std::uniform_int_distribution<int>(0, g.width - patch.width)(rng);
  patch.y = std::uniform_int_distribution<int>(0, g.height - patch.height)(rng);
  std::uniform_real_distribution<float> unit(0.0F, 1.0F);
  patch.values.resize(static_cast<std::size_t>(patch.width) * patch.height);
  for (float& v : patch.values) v = unit(rng) < 0.1F ? OccupancyGrid::kUnknown : unit(rng);
  return patch;
}

std::vector<CellValue> RandomCells(std::mt19937_64& rng, const GridGeometry& g, int count) {
  std::uniform_int_distribution<int> x(0, g.width - 1);
  std::uniform_int_distribution<int> y(0, g.height - 1);
  std::uniform_real_distribution<float> unit(0.0F, 1.0F);
  std::vector<CellValue> cells;
  for (int i = 0; i < count; ++i) cells.push_back({x(rng), y(rng), unit(rng)});
  return cells;
}

TEST(MapState, StartsEqualToTheFullPass) {
  const OccupancyGrid grid = testing::RandomRooms(120, 90, 3);
  const MiParams params;
  const MapState state(grid, params);
  const Surface<double> full = ComputeSurfaceF64(grid, params);
  ASSERT_EQ(state.surface().mi.size(), full.mi.size());
  for (std::size_t i = 0; i < full.mi.size(); ++i) {
    ASSERT_NEAR(state.surface().mi[i], full.mi[i], 1e-12 * (1.0 + full.mi[i])) << i;
  }
}

// Progress reaches 1 over the first pass, once per beam; what it throws stops the pass there.
TEST(MapState, ProgressReportsEveryBeamAndCanAbandonAPass) {
  const OccupancyGrid grid = testing::RandomRooms(60, 40, 3);
  MiParams params;
  params.beams = 48;
  std::vector<double> reports;
  MapStateOptions options;
  options.progress = [&](double done) { reports.push_back(done); };
  MapState state(grid, params, options);
  ASSERT_FALSE(reports.empty());
  EXPECT_DOUBLE_EQ(reports.back(), 1.0);
  EXPECT_TRUE(std::is_sorted(reports.begin(), reports.end()));
  EXPECT_LE(reports.size(), static_cast<std::size_t>(params.beams));

  struct Stop {};
  int calls = 0;
  options.progress = [&](double /*done*/) {
    if (++calls == 3) throw Stop{};
  };
  EXPECT_THROW(MapState(grid, params, options), Stop);
  EXPECT_EQ(calls, 3);
}

// An incremental pass reports after each of its beams, in order, ending at 1.
TEST(MapState, AnIncrementalPassReportsUpToOne) {
  MiParams params;
  params.beams = 24;
  std::vector<double> reports;
  bool first_pass_done = false;
  MapStateOptions options = NeverReanchor();
  options.progress = [&](double done) {
    if (first_pass_done) reports.push_back(done);
  };
  MapState state(testing::RandomRooms(60, 40, 3), params, options);
  first_pass_done = true;
  std::mt19937_64 rng(5);
  MapUpdate update;
  update.patches.push_back(RandomPatch(rng, state.grid().geometry(), 4));
  state.Submit(update);
  ASSERT_FALSE(state.Refresh().full);
  ASSERT_FALSE(reports.empty());
  EXPECT_GT(reports.front(), 0.0);
  EXPECT_DOUBLE_EQ(reports.back(), 1.0);
  EXPECT_TRUE(std::is_sorted(reports.begin(), reports.end()));
}

// A pass abandoned by its progress callback, in either half of an incremental pass or in a
// full one, loses nothing: the next Refresh applies the update and gives what a full pass
// gives, and incremental passes after it stay right.
TEST(MapState, APassAbandonedHalfWayIsRedoneByTheNext) {
  MiParams params;
  params.beams = 24;
  struct Stop {};
  enum class StopAt { kFirstHalf, kSecondHalf, kFullPass };
  for (const StopAt at : {StopAt::kFirstHalf, StopAt::kSecondHalf, StopAt::kFullPass}) {
    SCOPED_TRACE(static_cast<int>(at));
    bool armed = false;
    MapStateOptions options = NeverReanchor();
    options.progress = [&](double done) {
      const bool second_half = done > 0.5;
      if (armed && (at != StopAt::kFirstHalf || !second_half) &&
          (at != StopAt::kSecondHalf || second_half)) {
        armed = false;
        throw Stop{};
      }
    };
    if (at == StopAt::kFullPass) options.max_work_fraction = 0.0;
    MapState state(testing::RandomRooms(60, 40, 3), params, options);
    std::mt19937_64 rng(11);
    MapUpdate update;
    update.patches.push_back(RandomPatch(rng, state.grid().geometry(), 6));
    state.Submit(update);
    armed = true;
    EXPECT_THROW(state.Refresh(), Stop);
    ASSERT_FALSE(armed);
    EXPECT_TRUE(state.HasPending());

    const RefreshStats redone = state.Refresh();
    EXPECT_TRUE(redone.full);
    OccupancyGrid expected = testing::RandomRooms(60, 40, 3);
    ApplyUpdate(update, expected);
    EXPECT_TRUE(
        std::equal(expected.cells().begin(), expected.cells().end(), state.grid().cells().begin()));
    ExpectMatchesFullRecompute(state, 1e-12);

    MapUpdate next;
    next.patches.push_back(RandomPatch(rng, state.grid().geometry(), 6));
    state.Submit(next);
    EXPECT_EQ(state.Refresh().full, at == StopAt::kFullPass);
    ExpectMatchesFullRecompute(state);
  }
}

TEST(MapState, OptionsThatWouldTurnItsChecksOffAreRefused) {
  const OccupancyGrid grid = testing::RandomRooms(20, 20, 3);
  const double nan = std::nan("");
  for (const auto& spoil : std::vector<std::function<void(MapStateOptions&)>>{
           [&](MapStateOptions& o) { o.max_work_fraction = nan; },
           [&](MapStateOptions& o) { o.max_relative_drift = nan; },
           [](MapStateOptions& o) { o.max_work_fraction = -0.1; },
           [](MapStateOptions& o) { o.max_incremental_passes = -1; },
           [](MapStateOptions& o) { o.rays_per_cell = 0; }}) {
    MapStateOptions options;
    spoil(options);
    EXPECT_THROW(MapState(grid, MiParams{.beams = 8}, options), std::invalid_argument);
  }
}

TEST(MapState, ThousandRandomPatchesAndCellsOnARandomMap) {
  const OccupancyGrid grid = testing::RandomMap(500, 500, 11);
  MapState state(grid, MiParams{}, NeverReanchor());
  std::mt19937_64 rng(42);
  double work = 0.0;
  for (int i = 0; i < 1000; ++i) {
    MapUpdate update;
    const int kind = i % 3;
    if (kind != 1) update.patches.push_back(RandomPatch(rng, grid.geometry(), 24));
    if (kind != 0) update.cells = RandomCells(rng, grid.geometry(), 1 + i % 6);
    state.Submit(update);
    const RefreshStats stats = state.Refresh();
    ASSERT_FALSE(stats.full) << "update " << i;
    work += stats.work_fraction;
  }
  EXPECT_EQ(state.passes_since_anchor(), 1000);
  EXPECT_LT(work / 1000, 0.2);
  ExpectMatchesFullRecompute(state);
}

// A robot drives through a known map it starts without: every scan reveals what its beams
// reach, as a disc-shaped patch of true values.
TEST(MapState, ReplayedLidarScansOnAShippedMap) {
  const OccupancyGrid truth = testing::ShippedMap("depot");
  MapState state(OccupancyGrid::Unknown(truth.geometry()), MiParams{}, NeverReanchor());
  const int radius = 45;
  std::vector<std::pair<int, int>> poses;
  for (int x = 30; x < truth.width() - 30; x += 25) {
    for (int y = 40; y < truth.height() - 40; y += 60) {
      if (truth.at(x, y) >= 0.0F && truth.at(x, y) < 0.2F) poses.emplace_back(x, y);
    }
  }
  ASSERT_GE(poses.size(), 20U);
  for (const auto& [px, py] : poses) {
    MapUpdate update;
    for (int k = 0; k < 360; ++k) {
      const double angle = k * kFullCircle / 360;
      for (double r = 0.0; r < radius; r += 0.5) {
        const int x = static_cast<int>(std::floor(px + 0.5 + r * std::cos(angle)));
        const int y = static_cast<int>(std::floor(py + 0.5 + r * std::sin(angle)));
        if (!truth.geometry().Contains(x, y)) break;
        update.cells.push_back({x, y, truth.at(x, y)});
        if (truth.at(x, y) > 0.5F) break;
      }
    }
    state.Submit(update);
    ASSERT_FALSE(state.Refresh().full);
  }
  ExpectMatchesFullRecompute(state);
}

TEST(MapState, ApplyingAnUpdateTwiceIsHarmless) {
  MapState state(testing::RandomRooms(80, 60, 5), MiParams{}, NeverReanchor());
  std::mt19937_64 rng(7);
  MapUpdate update;
  update.patches.push_back(RandomPatch(rng, state.grid().geometry(), 10));
  state.Submit(update);
  const std::size_t changed = state.Refresh().changed_cells;
  EXPECT_GT(changed, 0U);
  EXPECT_LE(changed, update.patches[0].values.size());
  const std::vector<double> once = state.surface().mi;
  state.Submit(update);
  const RefreshStats again = state.Refresh();
  EXPECT_EQ(again.changed_cells, 0U);
  EXPECT_EQ(again.merged_updates, 1U);
  EXPECT_EQ(state.surface().mi, once);
}

TEST(MapState, QueuedUpdatesMergeIntoOnePassLatestValueWins) {
  MapState state(testing::RandomMap(100, 80, 2), MiParams{}, NeverReanchor());
  state.Submit({{}, {{5, 5, 0.9F}, {6, 5, 0.1F}}});
  state.Submit({{CellPatch{4, 4, 3, 3, std::vector<float>(9, 0.3F)}}, {}});
  state.Submit({{}, {{5, 5, 1.0F}}});
  EXPECT_TRUE(state.HasPending());
  const RefreshStats stats = state.Refresh();
  EXPECT_EQ(stats.merged_updates, 3U);
  EXPECT_FALSE(state.HasPending());
  EXPECT_EQ(state.grid().at(5, 5), 1.0F);
  EXPECT_EQ(state.grid().at(6, 5), 0.3F);  // patches apply before cells within one update only
  ExpectMatchesFullRecompute(state);
}

TEST(MapState, UpdatesSubmittedDuringAPassGoIntoTheNext) {
  MapState state(testing::RandomMap(200, 160, 4), MiParams{}, NeverReanchor());
  std::atomic<bool> done{false};
  std::thread writer([&] {
    std::mt19937_64 rng(9);
    for (int i = 0; i < 200; ++i) {
      state.Submit({{RandomPatch(rng, state.grid().geometry(), 8)}, {}});
      std::this_thread::sleep_for(std::chrono::microseconds(200));
    }
    done = true;
  });
  std::size_t merged = 0;
  int passes = 0;
  while (!done || state.HasPending()) {
    const RefreshStats stats = state.Refresh();
    merged += stats.merged_updates;
    passes += stats.merged_updates > 0 ? 1 : 0;
  }
  writer.join();
  EXPECT_EQ(merged, 200U);
  EXPECT_LT(passes, 200);
  ExpectMatchesFullRecompute(state);
}

TEST(MapState, ReanchorsAfterTheConfiguredNumberOfPasses) {
  MapStateOptions options = NeverReanchor();
  options.max_incremental_passes = 3;
  MapState state(testing::RandomMap(60, 60, 8), MiParams{}, options);
  for (int i = 0; i < 4; ++i) {
    state.Submit({{}, {{i, i, 0.5F}}});
    EXPECT_EQ(state.Refresh().full, i == 3) << i;
  }
  EXPECT_EQ(state.passes_since_anchor(), 0);
}

TEST(MapState, ReanchorsOnTheDriftEstimate) {
  MapStateOptions options = NeverReanchor();
  MapState probe(testing::RandomMap(60, 60, 8), MiParams{}, options);
  probe.Submit({{}, {{1, 1, 0.5F}}});
  const double per_pass = probe.Refresh().drift_estimate;
  ASSERT_GT(per_pass, 0.0);
  options.max_relative_drift = 2.5 * per_pass;
  MapState state(testing::RandomMap(60, 60, 8), MiParams{}, options);
  std::vector<bool> full;
  for (int i = 0; i < 4; ++i) {
    state.Submit({{}, {{i, 2, 0.25F}}});
    full.push_back(state.Refresh().full);
  }
  EXPECT_EQ(full, (std::vector<bool>{false, false, false, true}));
}

TEST(MapState, ScatteredChangesFallBackToAFullPass) {
  MapStateOptions options = NeverReanchor();
  options.max_work_fraction = 0.5;
  MapState state(testing::RandomRooms(200, 200, 1), MiParams{}, options);
  std::mt19937_64 rng(3);
  state.Submit({{}, RandomCells(rng, state.grid().geometry(), 2000)});
  const RefreshStats stats = state.Refresh();
  EXPECT_TRUE(stats.full);
  ExpectMatchesFullRecompute(state, 1e-12);
}

TEST(MapState, RejectsBadUpdatesWithoutApplyingAnyOfThem) {
  MapState state(testing::RandomMap(50, 40, 1), MiParams{});
  auto message = [&](const MapUpdate& update) {
    try {
      state.Submit(update);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  const float nan = std::numeric_limits<float>::quiet_NaN();
  EXPECT_NE(
      message({{CellPatch{45, 0, 10, 1, std::vector<float>(10, 0.5F)}}, {}}).find("does not fit"),
      std::string::npos);
  EXPECT_NE(message({{CellPatch{0, 0, 2, 2, std::vector<float>(3, 0.5F)}}, {}}).find("expected 4"),
            std::string::npos);
  EXPECT_NE(message({{CellPatch{0, 0, -2, 2, {}}}, {}}).find("positive"), std::string::npos);
  EXPECT_NE(message({{CellPatch{std::numeric_limits<int>::max(), 0, 2, 1, {0.1F, 0.1F}}}, {}})
                .find("does not fit"),
            std::string::npos);
  EXPECT_NE(message({{}, {{1, 1, 0.5F}, {2, 2, nan}}}).find("cell 1 (2, 2)"), std::string::npos);
  EXPECT_NE(message({{}, {{50, 0, 0.5F}}}).find("outside"), std::string::npos);
  EXPECT_NE(message({{}, {{0, 0, 1.5F}}}).find("neither"), std::string::npos);
  EXPECT_FALSE(state.HasPending());
  EXPECT_EQ(state.Refresh().changed_cells, 0U);
}

// Every layout an incremental pass can meet: one ray per cell and up to eight, odd beam
// counts, the other sample rule, maps one cell wide or tall; patches anywhere, edges included.
TEST(MapState, IncrementalPassesMatchTheFullPassForEveryLayout) {
  struct Case {
    int width, height, beams, rays;
    SampleRule rule;
  };
  const Case cases[] = {
      {30, 1, 16, 2, SampleRule::kCentreLine}, {1, 30, 16, 2, SampleRule::kCentreLine},
      {17, 23, 7, 1, SampleRule::kCentreLine}, {17, 23, 13, 3, SampleRule::kNearestToCentre},
      {23, 17, 9, 8, SampleRule::kCentreLine}, {20, 20, 16, 2, SampleRule::kNearestToCentre},
  };
  unsigned seed = 1;
  for (const Case& c : cases) {
    SCOPED_TRACE(std::to_string(c.width) + " x " + std::to_string(c.height) + ", " +
                 std::to_string(c.beams) + " beams, " + std::to_string(c.rays) + " rays");
    MapStateOptions options = NeverReanchor();
    options.rays_per_cell = c.rays;
    options.sample_rule = c.rule;
    SurfaceOptions layout;
    layout.rays_per_cell = c.rays;
    layout.sample_rule = c.rule;
    MapState state(testing::RandomMap(c.width, c.height, ++seed), MiParams{.beams = c.beams},
                   options);
    std::mt19937 random(seed);
    std::uniform_real_distribution<float> occupancy(0.0F, 1.0F);
    for (int pass = 0; pass < 5; ++pass) {
      const int w = 1 + static_cast<int>(random() % static_cast<unsigned>(std::min(4, c.width)));
      const int h = 1 + static_cast<int>(random() % static_cast<unsigned>(std::min(4, c.height)));
      // The first patches sit in opposite corners.
      const int x = pass == 0 ? 0
                    : pass == 1
                        ? c.width - w
                        : static_cast<int>(random() % static_cast<unsigned>(c.width - w + 1));
      const int y = pass == 0 ? 0
                    : pass == 1
                        ? c.height - h
                        : static_cast<int>(random() % static_cast<unsigned>(c.height - h + 1));
      std::vector<float> values(static_cast<std::size_t>(w * h));
      for (float& v : values) v = occupancy(random);
      state.Submit({{CellPatch{x, y, w, h, values}}, {}});
      ASSERT_FALSE(state.Refresh().full);
      ExpectMatchesFullRecompute(state, 1e-6, layout);
    }
  }
}

// Layouts above the memory budget are built again for each pass: the same layouts, so the
// same sums, bit for bit, in the state and in its copies.
TEST(MapState, LayoutsBuiltForEachPassGiveWhatKeptLayoutsGive) {
  const OccupancyGrid grid = testing::RandomRooms(60, 45, 21);
  const MiParams params{.beams = 24};
  MapStateOptions rebuilt_options = NeverReanchor();
  rebuilt_options.max_kept_layout_bytes = 0;
  MapState kept(grid, params, NeverReanchor());
  MapState rebuilt(grid, params, rebuilt_options);
  EXPECT_GT(kept.kept_layout_bytes(), 0U);
  EXPECT_EQ(rebuilt.kept_layout_bytes(), 0U);
  std::mt19937 random(8);
  std::uniform_real_distribution<float> occupancy(0.0F, 1.0F);
  auto same_update = [&](MapState& a, MapState& b) {
    const int x = static_cast<int>(random() % 50);
    const int y = static_cast<int>(random() % 35);
    std::vector<float> values(30);
    for (float& v : values) v = occupancy(random);
    const MapUpdate update{{CellPatch{x, y, 6, 5, values}}, {{1, 2, occupancy(random)}}};
    a.Submit(update);
    b.Submit(update);
    const RefreshStats sa = a.Refresh();
    const RefreshStats sb = b.Refresh();
    EXPECT_FALSE(sa.full);  // incremental passes, where the layouts are used
    EXPECT_EQ(sa.full, sb.full);
    EXPECT_EQ(sa.work_fraction, sb.work_fraction);
    EXPECT_EQ(a.surface().mi, b.surface().mi);
  };
  for (int pass = 0; pass < 4; ++pass) same_update(kept, rebuilt);
  EXPECT_FALSE(rebuilt.Refresh().full);  // nothing queued
  MapState kept_copy = kept.Clone({});
  MapState rebuilt_copy = rebuilt.Clone({});
  for (int pass = 0; pass < 2; ++pass) same_update(kept_copy, rebuilt_copy);
  EXPECT_EQ(kept.surface().mi, rebuilt.surface().mi);  // the copies changed alone
  ExpectMatchesFullRecompute(rebuilt_copy, 1e-6);
}

// A map made fully known by incremental passes is as explored as one computed whole: what
// the passes leave of the old sums stays below the least MI a viewpoint needs.
TEST(MapState, AMapRevealedIncrementallyHasNoViewpointsLeft) {
  const OccupancyGrid start = testing::RandomMap(40, 30, 9);
  MapState state(start, MiParams{}, NeverReanchor());
  std::mt19937 random(4);
  for (int y = 0; y < 30; y += 10) {
    for (int x = 0; x < 40; x += 10) {
      std::vector<float> known(100);
      for (float& v : known) v = random() % 5 == 0 ? 1.0F : 0.0F;
      state.Submit({{CellPatch{x, y, 10, 10, known}}, {}});
      state.Refresh();
    }
  }
  EXPECT_LE(*std::max_element(state.surface().mi.begin(), state.surface().mi.end()),
            kLeastViewpointMi);
  ViewpointQuery query;
  query.k = 3;
  query.candidates.require_known_free = false;
  EXPECT_TRUE(TopViewpoints(state.surface(), state.grid(), query).empty());
  EXPECT_TRUE(ConditionedViewpoints(state, query).empty());
}

TEST(MapState, CloneIsIndependent) {
  MapState state(testing::RandomMap(70, 50, 6), MiParams{}, NeverReanchor());
  MapState copy = state.Clone({});
  copy.Submit({{CellPatch{10, 10, 5, 5, std::vector<float>(25, 1.0F)}}, {}});
  copy.Refresh();
  EXPECT_NE(copy.surface().mi, state.surface().mi);
  ExpectMatchesFullRecompute(copy);
  const Surface<double> full = ComputeSurfaceF64(state.grid(), state.params());
  for (std::size_t i = 0; i < full.mi.size(); ++i) {
    ASSERT_NEAR(state.surface().mi[i], full.mi[i], 1e-12 * (1.0 + full.mi[i]));
  }
}

// A copy runs on a pool of its own and reports to its own callback: the source, with a pool
// given to it, refreshes at the same time, and hears nothing of the copy's passes.
TEST(MapState, ACloneRunsOnItsOwnPoolAndProgress) {
  ThreadPool pool(2);
  std::atomic<int> source_reports{0};
  MapStateOptions options = NeverReanchor();
  options.pool = &pool;
  options.progress = [&](double) { ++source_reports; };
  MapState state(testing::RandomMap(60, 40, 3), MiParams{.beams = 16}, options);
  std::atomic<int> copy_reports{0};
  MapState copy = state.Clone({.threads = 2, .progress = [&](double) { ++copy_reports; }});
  const int before = source_reports.load();
  copy.Submit({{CellPatch{5, 5, 4, 4, std::vector<float>(16, 1.0F)}}, {}});
  copy.Refresh();
  EXPECT_GT(copy_reports.load(), 0);
  EXPECT_EQ(source_reports.load(), before);
  state.Submit({{CellPatch{30, 20, 6, 3, std::vector<float>(18, 0.0F)}}, {}});
  copy.Submit({{CellPatch{40, 10, 3, 6, std::vector<float>(18, 0.9F)}}, {}});
  std::jthread other([&] { copy.Refresh(); });
  state.Refresh();
  other.join();
  ExpectMatchesFullRecompute(state);
  ExpectMatchesFullRecompute(copy);
}

}  // namespace
}  // namespace fcmi
