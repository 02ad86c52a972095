#include "fcmi/surface.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <utility>

#include "error_figures.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/reference_fcmi.hpp"
#include "fcmi/support/process_memory.hpp"
#include "fcmi/thread_pool.hpp"
#include "simd_targets.hpp"
#include "test_maps.hpp"

namespace fcmi {
namespace {

using testing::MaxErrorOverMax;

// Largest relative error over cells above `floor` times the maximum.
template <typename A, typename B>
double MaxRelativeError(const std::vector<A>& fast, const std::vector<B>& ref, double floor) {
  const double peak = *std::max_element(ref.begin(), ref.end());
  double worst = 0.0;
  for (std::size_t i = 0; i < ref.size(); ++i) {
    if (ref[i] <= floor * peak) continue;
    worst = std::max(worst, std::abs(static_cast<double>(fast[i]) - ref[i]) / ref[i]);
  }
  return worst;
}

TEST(Surface, SimdPassReproducesTheScalarReference) {
  const OccupancyGrid maps[] = {testing::RandomMap(61, 43, 1), testing::RandomRooms(70, 52, 2),
                                testing::ShippedMap("classroom_incomplete_small")};
  for (const OccupancyGrid& grid : maps) {
    // 8 and 200 beams hold beams at 45 degrees, where either axis is valid.
    for (const auto& [beams, rays] : {std::pair{37, 1}, {37, 2}, {37, 3}, {200, 1}, {8, 2}}) {
      const MiParams params{.beams = beams};
      SurfaceOptions options;
      options.rays_per_cell = rays;
      const Surface<double> fast = ComputeSurfaceF64(grid, params, options);
      const Surface<double> ref = ComputeSurfaceReference(grid, params, rays);
      EXPECT_LT(MaxErrorOverMax(fast.mi, ref.mi), 1e-9)
          << grid.width() << " beams " << beams << " rays " << rays;
      EXPECT_LT(MaxRelativeError(fast.mi, ref.mi, 0.01), 1e-9);
    }
  }
}

// Lines with no free or occupied cells are swept without the kernel's tests for them, the
// others with: both kinds side by side, in both axis classes, against the reference.
TEST(Surface, LinesWithAndWithoutCertainCellsAgreeWithTheReference) {
  OccupancyGrid grid = testing::RandomMap(47, 39, 6);
  for (int i = 0; i < 39; i += 3) grid.Set((i * 7) % 47, i, i % 2 == 0 ? 0.0F : 1.0F);
  for (int x = 0; x < 47; x += 4) grid.Set(x, (x * 5) % 39, 1.0F);
  const MiParams params{.beams = 40};
  const Surface<double> ref = ComputeSurfaceReference(grid, params, 2);
  EXPECT_LT(MaxErrorOverMax(ComputeSurfaceF64(grid, params).mi, ref.mi), 1e-9);
  EXPECT_LT(MaxRelativeError(ComputeSurface(grid, params).mi, ref.mi, 0.01), 1e-4);
}

// The reference holds up to the largest ln Lambda the parameters allow, where the powers of
// an opaque cell's s pass the double range.
TEST(Surface, SimdPassReproducesTheReferenceAtTheLargestLambda) {
  const OccupancyGrid grid = testing::RandomRooms(30, 25, 4);
  for (const double ln_lambda : {360.0, 700.0}) {
    const MiParams params{.beams = 16, .ln_lambda = ln_lambda};
    const Surface<double> ref = ComputeSurfaceReference(grid, params, 2);
    ASSERT_TRUE(std::ranges::all_of(ref.mi, [](double v) { return std::isfinite(v); }));
    EXPECT_LT(MaxErrorOverMax(ComputeSurfaceF64(grid, params).mi, ref.mi), 1e-9) << ln_lambda;
  }
}

TEST(Surface, ReferenceAgreementFailsForAnotherLayout) {
  // The comparison above can fail: a different ray density gives a different surface.
  const OccupancyGrid grid = testing::RandomMap(40, 40, 3);
  const MiParams params{.beams = 24};
  const Surface<double> fast = ComputeSurfaceF64(grid, params, {.rays_per_cell = 2});
  const Surface<double> other = ComputeSurfaceReference(grid, params, 1);
  EXPECT_GT(MaxErrorOverMax(fast.mi, other.mi), 1e-4);
}

TEST(Surface, FloatAgreesWithDoubleOnShippedMaps) {
  for (const char* name : {"classroom_incomplete", "cubicles", "classroom_incomplete_small",
                           "bucket", "tb3_sandbox", "depot"}) {
    const OccupancyGrid grid = testing::ShippedMap(name);
    const MiParams params;
    const Surface<float> f32 = ComputeSurface(grid, params);
    const Surface<double> f64 = ComputeSurfaceF64(grid, params);
    const double peak = *std::max_element(f64.mi.begin(), f64.mi.end());
    if (peak < 1e-6) {
      // depot is fully known once its thresholds are applied: nothing to learn anywhere.
      EXPECT_LT(*std::max_element(f32.mi.begin(), f32.mi.end()), 1e-6) << name;
      continue;
    }
    EXPECT_LT(MaxRelativeError(f32.mi, f64.mi, 0.01), 1e-4) << name;
  }
}

TEST(Surface, IdenticalForAnyThreadCountAndRun) {
  const OccupancyGrid grid = testing::RandomRooms(150, 110, 5);
  const MiParams params{.beams = 48};
  const Surface<float> one = ComputeSurface(grid, params, {.threads = 1});
  for (const int threads : {2, 3, 5}) {
    const Surface<float> many = ComputeSurface(grid, params, {.threads = threads});
    EXPECT_EQ(one.mi, many.mi) << threads << " threads";
  }
  ThreadPool pool(4);
  SurfaceOptions shared;
  shared.pool = &pool;
  EXPECT_EQ(ComputeSurface(grid, params, shared).mi, one.mi);
  EXPECT_EQ(ComputeSurface(grid, params, shared).mi, one.mi);
  const Surface<double> d1 = ComputeSurfaceF64(grid, params, {.threads = 1});
  const Surface<double> d3 = ComputeSurfaceF64(grid, params, {.threads = 3});
  EXPECT_EQ(d1.mi, d3.mi);
  // Above 2^19 cells several threads sweep the axis classes one after the other.
  const OccupancyGrid large = testing::RandomRooms(800, 700, 6);
  const MiParams few_beams{.beams = 8};
  EXPECT_EQ(ComputeSurface(large, few_beams, {.threads = 1}).mi,
            ComputeSurface(large, few_beams, {.threads = 2}).mi);
}

TEST(Surface, FiniteAndNonNegativeForExtremeProbabilities) {
  const float values[] = {0.0F,   1.0F,  1e-7F, 1.0F - 1e-7F, 0.5F, OccupancyGrid::kUnknown,
                          1e-30F, 0.999F};
  std::vector<float> cells(97 * 61);
  for (std::size_t i = 0; i < cells.size(); ++i) cells[i] = values[(i * 7 + i / 97) % 8];
  const OccupancyGrid grid({97, 61, 0.05, {}}, cells);
  for (const double ln_lambda : {1.0, 100 * std::log(2.0), std::log(9e100), 700.0}) {
    for (const Semantics semantics : {Semantics::kPerCell, Semantics::kPerMetre}) {
      const MiParams params{.beams = 40, .ln_lambda = ln_lambda, .semantics = semantics};
      const Surface<float> f32 = ComputeSurface(grid, params);
      const Surface<double> f64 = ComputeSurfaceF64(grid, params);
      for (std::size_t i = 0; i < cells.size(); ++i) {
        ASSERT_TRUE(std::isfinite(f32.mi[i]) && f32.mi[i] >= 0.0F) << ln_lambda << " cell " << i;
        ASSERT_TRUE(std::isfinite(f64.mi[i]) && f64.mi[i] >= 0.0) << ln_lambda << " cell " << i;
      }
      if (ln_lambda < 300) {
        EXPECT_LT(MaxRelativeError(f32.mi, f64.mi, 0.01), 1e-4) << ln_lambda;
      }
    }
  }
}

TEST(Surface, DegenerateShapes) {
  // Long thin grids have many windows of rays that each cross the grid in a few steps only.
  ThreadPool two(2);
  for (const auto& [w, h] :
       {std::pair{1, 1}, {1, 40}, {40, 1}, {2, 2}, {3, 70}, {3000, 2}, {1, 2500}, {1200, 5}}) {
    const OccupancyGrid grid = testing::RandomMap(w, h, 8);
    const MiParams params{.beams = 30};
    const Surface<double> ref = ComputeSurfaceReference(grid, params, 2);
    for (ThreadPool* pool : {static_cast<ThreadPool*>(nullptr), &two}) {
      SurfaceOptions options;
      options.pool = pool;
      options.threads = 1;
      const Surface<double> fast = ComputeSurfaceF64(grid, params, options);
      EXPECT_LT(MaxErrorOverMax(fast.mi, ref.mi), 1e-9) << w << "x" << h;
    }
  }
}

TEST(Surface, ReportsProgressUpToOne) {
  const OccupancyGrid grid = testing::RandomMap(30, 30, 1);
  std::vector<double> seen;
  SurfaceOptions options;
  options.progress = [&](double f) { seen.push_back(f); };
  (void)ComputeSurface(grid, MiParams{.beams = 20}, options);
  // A report after every loop: with several threads, one loop sweeps a beam pair of each axis
  // class, so the 10 pairs of 20 beams take 5.
  ASSERT_GE(seen.size(), 5U);
  EXPECT_TRUE(std::is_sorted(seen.begin(), seen.end()));
  EXPECT_DOUBLE_EQ(seen.back(), 1.0);
}

// Passes reuse the memory of earlier ones (see ReleaseCachedMemory): what a surface of
// another map left there must not reach the next one.
TEST(Surface, ReusedMemoryGivesTheSameSurface) {
  const OccupancyGrid first = testing::RandomRooms(83, 51, 11);
  const OccupancyGrid other = testing::RandomMap(83, 51, 12);
  const MiParams params{.beams = 24};
  const Surface<float> fresh = ComputeSurface(first, params);
  (void)ComputeSurface(other, params);
  EXPECT_EQ(ComputeSurface(first, params).mi, fresh.mi);
  (void)ComputeSurfaceF64(other, params);
  ReleaseCachedMemory();
  EXPECT_EQ(ComputeSurface(first, params).mi, fresh.mi);
}

TEST(Surface, RejectsBadOptions) {
  const OccupancyGrid grid = testing::RandomMap(10, 10, 1);
  EXPECT_THROW((void)ComputeSurface(grid, MiParams{}, {.rays_per_cell = 0}), std::invalid_argument);
  EXPECT_THROW((void)ComputeSurface(grid, MiParams{.beams = 0}), std::invalid_argument);
  EXPECT_THROW((void)ComputeSurface(grid, MiParams{.p_unknown = -0.1}), std::invalid_argument);
}

TEST(Surface, UnknownPriorIsAParameter) {
  const OccupancyGrid grid = testing::ShippedMap("tb3_sandbox");
  const Surface<float> low = ComputeSurface(grid, MiParams{.beams = 32, .p_unknown = 0.2});
  const Surface<float> high = ComputeSurface(grid, MiParams{.beams = 32, .p_unknown = 0.8});
  EXPECT_NE(low.mi, high.mi);
}

}  // namespace
}  // namespace fcmi

namespace fcmi {
namespace {

TEST(Surface, EveryInstructionSetAgrees) {
  const std::string widest = ActiveSimdTarget();
  const OccupancyGrid grid = testing::RandomRooms(90, 70, 6);
  const MiParams params{.beams = 30};
  const Surface<double> f64 = ComputeSurfaceF64(grid, params);
  int tried = 0;
  testing::ForEachSimdTarget([&](const char* target) {
    ++tried;
    EXPECT_STREQ(ActiveSimdTarget(), target);
    const Surface<float> f32 = ComputeSurface(grid, params);
    EXPECT_LT(MaxRelativeError(f32.mi, f64.mi, 0.01), 1e-4) << target;
  });
  EXPECT_EQ(ActiveSimdTarget(), widest);
  EXPECT_GE(tried, 2);
  EXPECT_FALSE(LimitSimdTarget("NOT-A-TARGET"));
}

}  // namespace
}  // namespace fcmi

namespace fcmi {
namespace {

// Mean |discrete Laplacian| over interior cells, relative to the mean value: streaks from a
// layout that samples some cells twice and others never show up as high roughness.
double Roughness(const std::vector<double>& v, int width, int height) {
  double lap = 0.0;
  double mean = 0.0;
  int n = 0;
  for (int y = 1; y + 1 < height; ++y) {
    for (int x = 1; x + 1 < width; ++x) {
      const std::size_t i = static_cast<std::size_t>(y) * width + x;
      lap += std::abs(4 * v[i] - v[i - 1] - v[i + 1] - v[i - width] - v[i + width]);
      mean += v[i];
      ++n;
    }
  }
  return lap / mean;
}

TEST(Surface, NoMoireInAnOpenRoom) {
  // A 120 x 90 room, lightly uncertain floor, walls all round: the true surface is smooth.
  const int w = 120;
  const int h = 90;
  std::vector<float> cells(static_cast<std::size_t>(w) * h, 0.03F);
  for (int x = 0; x < w; ++x) cells[x] = cells[static_cast<std::size_t>(h - 1) * w + x] = 1.0F;
  for (int y = 0; y < h; ++y) cells[static_cast<std::size_t>(y) * w] = cells[y * w + w - 1] = 1.0F;
  const OccupancyGrid grid({w, h, 0.05, {}}, cells);
  const MiParams params;
  const Surface<float> fast = ComputeSurface(grid, params);
  // Compare a patch of the room with the exact 200-beam sum.
  const int x0 = 30, y0 = 25, pw = 40, ph = 30;
  const PoseEvaluator oracle(grid, params);
  std::vector<double> exact(static_cast<std::size_t>(pw) * ph);
  std::vector<double> patch(exact.size());
  ThreadPool pool;
  pool.ParallelFor(exact.size(), [&](std::size_t i) {
    const int x = x0 + static_cast<int>(i) % pw;
    const int y = y0 + static_cast<int>(i) / pw;
    exact[i] = oracle.EvaluateCell(x, y);
    patch[i] = fast.at(x, y);
  });
  const double rough_fast = Roughness(patch, pw, ph);
  const double rough_exact = Roughness(exact, pw, ph);
  std::printf("[moire] roughness fast %.2e, exact sum %.2e\n", rough_fast, rough_exact);
  EXPECT_LT(rough_fast, 2.0 * rough_exact + 1e-3);
  EXPECT_LT(MaxRelativeError(patch, exact, 0.0), 0.02);
  // The measure sees streaks: a cell in five getting 3% more (as from a second crossing of
  // one beam in a hundred) fails it.
  std::vector<double> streaky = patch;
  for (std::size_t i = 0; i < streaky.size(); i += 5) streaky[i] *= 1.03;
  EXPECT_GT(Roughness(streaky, pw, ph), 2.0 * rough_exact + 1e-3);
}

}  // namespace
}  // namespace fcmi

#if defined(__x86_64__) || defined(__i386__)
#include <xmmintrin.h>

namespace fcmi {
namespace {

TEST(Surface, LeavesTheCallersFloatingPointModeAlone) {
  // The kernel flushes subnormals while it runs; the caller's mode (control bits, not the
  // sticky exception flags in bits 0-5) must come back intact.
  constexpr unsigned kControl = ~0x3Fu;
  const unsigned before = _mm_getcsr() & kControl;
  (void)ComputeSurface(testing::RandomRooms(50, 40, 1), MiParams{.beams = 8}, {.threads = 1});
  EXPECT_EQ(_mm_getcsr() & kControl, before);
  EXPECT_EQ(before & 0x8040u, 0u);  // and the default mode keeps subnormals
}

}  // namespace
}  // namespace fcmi
#endif

namespace fcmi {
namespace {

TEST(Surface, PeakMemoryStaysUnder24BytesPerCell) {
#if defined(__SANITIZE_ADDRESS__)
  GTEST_SKIP() << "AddressSanitizer's redzones and quarantine inflate the process's memory";
#endif
  // Measured where the target is set: 2000 x 2000.
  const OccupancyGrid grid = testing::RandomMap(2000, 2000, 4);
  // Memory kept from earlier surfaces would be reused and not counted.
  ReleaseCachedMemory();
  const support::PeakMemoryProbe probe;
  if (!probe.Available()) GTEST_SKIP() << "no /proc/self/status";
  const Surface<float> surface = ComputeSurface(grid, MiParams{.beams = 4});
  const double per_cell =
      static_cast<double>(probe.AddedBytes()) / static_cast<double>(grid.geometry().CellCount());
  std::printf("[memory] %.1f bytes per cell beyond the input\n", per_cell);
  EXPECT_LE(per_cell, 24.0);
  EXPECT_GE(per_cell, 4.0);  // the surface itself: the measurement sees allocations
}

}  // namespace
}  // namespace fcmi
