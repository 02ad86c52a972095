// The sweep kernel's piece code, run without a layout (SweepStraightRays), against the scalar
// recursion cell by cell, on every instruction set the CPU has.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>
#include <string>
#include <vector>

#include "fcmi/beam_recursion.hpp"
#include "fcmi/cell_rates.hpp"
#include "fcmi/grid.hpp"
#include "fcmi/surface.hpp"
#include "fcmi/thread_pool.hpp"
#include "simd_targets.hpp"
#include "surface_kernel.hpp"
#include "sweep.hpp"
#include "test_maps.hpp"

namespace fcmi {
namespace {

// Random occupancies with the edge values among them: certain cells, unknown ones, and runs
// of free cells long enough for whole vectors to take the short paths.
OccupancyGrid StraightSweepGrid(int width, int height) {
  std::mt19937 rng(29);
  std::uniform_real_distribution<float> unit(0.0F, 1.0F);
  std::vector<float> cells(static_cast<std::size_t>(width) * height);
  for (std::size_t i = 0; i < cells.size(); ++i) {
    const std::size_t x = i % static_cast<std::size_t>(width);
    if (x >= 20 && x < 26) {
      cells[i] = 0.0F;
    } else if (i % 11 == 0) {
      cells[i] = 1.0F;
    } else if (i % 13 == 0) {
      cells[i] = OccupancyGrid::kUnknown;
    } else {
      cells[i] = unit(rng);
    }
  }
  return {GridGeometry{width, height, 0.05, {}}, std::move(cells)};
}

template <typename T>
void CheckStraightSweep(const OccupancyGrid& grid, const MiParams& params, double width) {
  ThreadPool pool(1);
  detail::AxisClassBuffers<T> buffers(grid, params, /*x_major=*/true, pool);
  const T weight = T(0.25);
  detail::StraightSweepTask<T> task;
  task.rates = buffers.Rates();
  task.out = buffers.Out();
  task.weight = weight;
  task.width = static_cast<T>(width);
  task.blocked_b1 = BeamState<T>::Blocked(params.ln_lambda).b1;
  task.rays = grid.height();
  task.lines = grid.width();
  detail::SweepStraightRays(task);
  // Float sums drift by a few ulps per cell along the line. Behind an occupied cell the state
  // is the blocked one, about 1 / Lambda (1e-30): the kernel takes it exactly, the recursion
  // approaches it, and the difference there is far below anything a sum could show.
  const double tolerance = sizeof(T) == 4 ? 2e-5 : 1e-11;
  const double negligible = 1e-9;
  const double resolution = grid.geometry().resolution;
  for (int y = 0; y < grid.height(); ++y) {
    auto state = BeamState<double>::Blocked(params.ln_lambda);
    for (int x = 0; x < grid.width(); ++x) {
      const double lambda = CellLambda(grid.at(x, y), params, resolution);
      Advance(state, MakeCellRate<double>(lambda, params.ln_lambda), width);
      const double expected = weight * state.d1;
      const double actual = buffers.OutAt(x, y);
      ASSERT_LE(std::abs(actual - expected), tolerance * std::max(std::abs(expected), negligible))
          << "cell (" << x << ", " << y << "), expected " << expected << ", got " << actual;
    }
  }
}

TEST(StraightSweep, KernelPiecesMatchTheScalarRecursion) {
  // 37 rays: two whole vectors and a partial one at every SIMD width.
  const OccupancyGrid grid = StraightSweepGrid(45, 37);
  testing::ForEachSimdTarget([&](const char* /*target*/) {
    for (const double width : {1.0, 0.37, 1.41}) {
      CheckStraightSweep<float>(grid, MiParams{}, width);
      CheckStraightSweep<double>(grid, MiParams{}, width);
    }
    CheckStraightSweep<float>(grid, MiParams{.ln_lambda = 10.0, .p_unknown = 0.8}, 0.7);
    // Lines of uncertain cells only, which skip the tests for clear and opaque cells.
    CheckStraightSweep<float>(testing::RandomMap(45, 37, 3), MiParams{}, 1.0);
    CheckStraightSweep<double>(testing::RandomMap(45, 37, 3), MiParams{}, 0.37);
  });
}

// The largest relative error of a kernel function against a double reference, and where.
struct WorstRelativeError {
  double error = 0;
  float at = 0;
  void Add(float x, double value, double exact) {
    const double e = std::abs(value - exact) / exact;
    if (e > error) {
      error = e;
      at = x;
    }
  }
};

// The float e^x of every instruction set against the double one: the coefficients' accuracy
// rests on it, and the recursion test above would not see an error of 1e-6 in it.
TEST(StraightSweep, KernelExpIsAccurateOnEveryInstructionSet) {
  std::vector<float> x;
  for (int i = 0; i <= 200000; ++i) x.push_back(-87.0F * static_cast<float>(i) / 200000.0F);
  const std::vector<float> below = {-87.01F, -90.0F, -103.9F, -104.1F, -1e4F, -1.3e30F, -2.7e30F};
  x.insert(x.end(), below.begin(), below.end());
  std::vector<float> result(x.size());
  testing::ForEachSimdTarget([&](const char* /*target*/) {
    detail::KernelExpNonPositive(x, result);
    WorstRelativeError worst;
    for (std::size_t i = 0; i + below.size() < x.size(); ++i) {
      worst.Add(x[i], result[i], std::exp(static_cast<double>(x[i])));
    }
    EXPECT_LT(worst.error, 5e-7) << "at x = " << worst.at;
    for (std::size_t i = x.size() - below.size(); i < x.size(); ++i) {
      EXPECT_EQ(result[i], 0.0F) << "x = " << x[i];
    }
  });
}

// The float gamma(2, s) of every instruction set against the double one, from s = 0 through
// the switch from the unscaled form to the closed one (near ln 2 / 2) to the opaque range.
// gamma(2) is about s^2 / 2 for small s, so an absolute error of a float ulp of 1 would be a
// relative error of 1 near s = 3e-4: the bound holds only without cancellation.
TEST(StraightSweep, KernelGamma2IsAccurateOnEveryInstructionSet) {
  std::vector<float> s = {0.0F, 1e-30F, 1e-20F, 1e-7F};
  for (int i = 1; i <= 100000; ++i) s.push_back(2.0F * static_cast<float>(i) / 100000.0F);
  for (int i = 0; i <= 2000; ++i) s.push_back(2.0F + 0.05F * static_cast<float>(i));
  const std::vector<float> opaque = {200.0F, 1e10F, 1.3e30F};
  s.insert(s.end(), opaque.begin(), opaque.end());
  std::vector<float> result(s.size());
  testing::ForEachSimdTarget([&](const char* /*target*/) {
    detail::KernelGamma2(s, result);
    WorstRelativeError worst;
    for (std::size_t i = 0; i < s.size(); ++i) {
      const double x = s[i];
      const double exact = -std::expm1(-x) - std::exp(-x) * x;
      ASSERT_TRUE(std::isfinite(result[i])) << "s = " << x;
      // Below about 1e-19, s^2 is flushed to 0 in float.
      if (exact < 1e-36) {
        EXPECT_LE(result[i], 1e-36F) << "s = " << x;
        continue;
      }
      worst.Add(s[i], result[i], exact);
    }
    EXPECT_LT(worst.error, 5e-6) << "at s = " << worst.at;
  });
}

// The kernel skips its clear and opaque tests in lines with no such cells: the count per line
// has to follow every rate update, or a line would be swept without them.
TEST(AxisClassBuffers, ShortcutCellCountsFollowRateUpdates) {
  const OccupancyGrid grid = testing::RandomMap(23, 17, 5);
  ThreadPool pool(1);
  for (const bool x_major : {true, false}) {
    detail::AxisClassBuffers<float> buffers(grid, MiParams{}, x_major, pool);
    const int majors = x_major ? grid.width() : grid.height();
    const int minors = x_major ? grid.height() : grid.width();
    const auto expect_counts = [&](const char* when) {
      for (int major = 0; major < majors; ++major) {
        int count = 0;
        for (int minor = 0; minor < minors; ++minor) {
          const int x = x_major ? major : minor;
          const int y = x_major ? minor : major;
          count += detail::IsShortcutRate(buffers.LambdaAt(x, y)) ? 1 : 0;
        }
        ASSERT_EQ(buffers.Rates().shortcut_cells[major], count) << when << ", line " << major;
      }
    };
    expect_counts("built");
    // Random occupancies have none; free, occupied and back to uncertain, some twice over.
    EXPECT_EQ(buffers.Rates().shortcut_cells[3], 0);
    std::mt19937 rng(11);
    const float values[] = {0.0F, 1.0F, 0.4F, OccupancyGrid::kUnknown, 1e-25F, 0.999F};
    for (int i = 0; i < 300; ++i) {
      const int x = static_cast<int>(rng() % static_cast<unsigned>(grid.width()));
      const int y = static_cast<int>(rng() % static_cast<unsigned>(grid.height()));
      buffers.SetRate(x, y, values[rng() % std::size(values)]);
    }
    expect_counts("after updates");
  }
}

}  // namespace
}  // namespace fcmi
