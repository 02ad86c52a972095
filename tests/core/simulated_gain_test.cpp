// The paper's Fig. 5 check: Monte Carlo information gain against the FCMI surface.
#include "fcmi/simulated_gain.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iterator>
#include <numeric>
#include <random>
#include <utility>
#include <vector>

#include "fcmi/surface.hpp"
#include "fcmi/thread_pool.hpp"
#include "test_maps.hpp"

namespace fcmi {
namespace {

std::vector<double> Ranks(const std::vector<double>& v) {
  std::vector<std::size_t> order(v.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return v[a] < v[b]; });
  std::vector<double> ranks(v.size());
  for (std::size_t i = 0; i < order.size();) {
    std::size_t j = i;
    while (j + 1 < order.size() && v[order[j + 1]] == v[order[i]]) ++j;
    for (std::size_t k = i; k <= j; ++k) ranks[order[k]] = 0.5 * (i + j);
    i = j + 1;
  }
  return ranks;
}

double Spearman(const std::vector<double>& a, const std::vector<double>& b) {
  const std::vector<double> ra = Ranks(a);
  const std::vector<double> rb = Ranks(b);
  const double mean = 0.5 * (a.size() - 1);
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    sab += (ra[i] - mean) * (rb[i] - mean);
    saa += (ra[i] - mean) * (ra[i] - mean);
    sbb += (rb[i] - mean) * (rb[i] - mean);
  }
  return sab / std::sqrt(saa * sbb);
}

TEST(SimulatedGain, RefusesBadOptionsAndParameters) {
  const OccupancyGrid grid = testing::RandomMap(10, 10, 1);
  for (const int samples : {0, -3}) {
    SimulationOptions options;
    options.samples = samples;
    EXPECT_THROW((void)SimulatedInformationGain(grid, MiParams{.beams = 8}, {5.5, 5.5}, options),
                 std::invalid_argument)
        << samples;
  }
  const MiParams bad_params[] = {{.beams = 8, .p_unknown = std::nan("")},
                                 {.beams = 8, .p_unknown = 2.0}};
  for (const MiParams& params : bad_params) {
    EXPECT_THROW((void)SimulatedInformationGain(grid, params, {5.5, 5.5}, {}),
                 std::invalid_argument);
  }
  for (const int beams : {0, -5}) {
    SimulationOptions options;
    options.beams = beams;
    EXPECT_THROW((void)SimulatedInformationGain(grid, MiParams{}, {5.5, 5.5}, options),
                 std::invalid_argument)
        << beams;
  }
}

// Per metre, a cell of side r is stopped with 1 - (1 - p)^r. At r = 0.5 these per-metre values
// convert exactly (the square roots of 1, 0.5625, 0.25 and 0.0625), so a per-metre run must
// draw the same worlds as a per-cell run on the converted map.
TEST(SimulatedGain, PerMetreMatchesPerCellOnTheConvertedMap) {
  constexpr double kResolution = 0.5;
  const std::pair<float, float> per_metre_to_cell[] = {
      {0.0F, 0.0F}, {0.4375F, 0.25F}, {0.75F, 0.5F}, {0.9375F, 0.75F}, {1.0F, 1.0F}};
  constexpr int kSide = 24;
  std::mt19937_64 rng(5);
  std::vector<float> per_metre;
  std::vector<float> per_cell;
  for (int i = 0; i < kSide * kSide; ++i) {
    const std::size_t pick = rng() % (std::size(per_metre_to_cell) + 1);
    const bool unknown = pick == std::size(per_metre_to_cell);
    per_metre.push_back(unknown ? OccupancyGrid::kUnknown : per_metre_to_cell[pick].first);
    per_cell.push_back(unknown ? OccupancyGrid::kUnknown : per_metre_to_cell[pick].second);
  }
  const GridGeometry geometry{kSide, kSide, kResolution, {}};
  const OccupancyGrid metre_grid(geometry, std::move(per_metre));
  const OccupancyGrid cell_grid(geometry, std::move(per_cell));
  const MiParams metre_params{.p_unknown = 0.75, .semantics = Semantics::kPerMetre};
  const MiParams cell_params{.p_unknown = 0.5, .semantics = Semantics::kPerCell};
  const SimulationOptions options{.samples = 40, .beams = 90, .seed = 3};
  for (const GridPoint start : {GridPoint{12.5, 12.5}, GridPoint{3.25, 20.75}}) {
    const double metre = SimulatedInformationGain(metre_grid, metre_params, start, options);
    const double cell = SimulatedInformationGain(cell_grid, cell_params, start, options);
    EXPECT_GT(cell, 0.0);
    EXPECT_NEAR(metre, cell, 1e-9 * cell) << start.x << ", " << start.y;
  }
}

TEST(SimulatedGain, RanksViewpointsLikeFcmi) {
  const OccupancyGrid grid = testing::ShippedMap("classroom_incomplete_small");
  const MiParams params;
  const Surface<float> surface = ComputeSurface(grid, params);
  // Cells a robot could stand in: not occupied.
  std::vector<std::pair<int, int>> cells;
  std::mt19937_64 rng(99);
  while (cells.size() < 80) {
    const int x = static_cast<int>(rng() % grid.width());
    const int y = static_cast<int>(rng() % grid.height());
    const float p = grid.at(x, y);
    if (!OccupancyGrid::IsUnknown(p) && p < 0.5F) cells.emplace_back(x, y);
  }
  std::vector<double> fcmi(cells.size());
  std::vector<double> simulated(cells.size());
  std::vector<double> simulated_again(cells.size());
  ThreadPool pool;
  pool.ParallelFor(cells.size(), [&](std::size_t i) {
    const GridPoint centre{cells[i].first + 0.5, cells[i].second + 0.5};
    fcmi[i] = surface.at(cells[i].first, cells[i].second);
    simulated[i] = SimulatedInformationGain(grid, params, centre, {.samples = 150, .seed = 7 + i});
    simulated_again[i] =
        SimulatedInformationGain(grid, params, centre, {.samples = 150, .seed = 1000 + i});
  });
  const double rho = Spearman(fcmi, simulated);
  // Two independent Monte Carlo runs bound how well anything can agree with one of them.
  const double noise_ceiling = Spearman(simulated, simulated_again);
  std::printf("[fig5] spearman(FCMI, simulated) = %.3f, between two simulations = %.3f\n", rho,
              noise_ceiling);
  EXPECT_GE(rho, 0.8);
  EXPECT_GE(rho, noise_ceiling - 0.15);
}

}  // namespace
}  // namespace fcmi
