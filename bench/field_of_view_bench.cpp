// Limited fields of view against the 360 degree surface of the same map, in the same run.
#include <benchmark/benchmark.h>

#include <chrono>
#include <numbers>

#include "bench_maps.hpp"
#include "fcmi/field_of_view.hpp"

namespace fcmi {
namespace {

double Radians(std::int64_t degrees) {
  return static_cast<double>(degrees) * std::numbers::pi / 180;
}

void ReportAgainstFull(benchmark::State& state, int side, double seconds) {
  state.counters["full_360_ms"] = 1e3 * bench::FullSurfaceSeconds(side);
  state.counters["of_360_time"] =
      seconds / static_cast<double>(state.iterations()) / bench::FullSurfaceSeconds(side);
}

// Times `compute(grid, params, fov)` per iteration against the 360 degree surface.
template <typename Compute>
void TimeAgainstFull(benchmark::State& state, Compute&& compute) {
  const int side = static_cast<int>(state.range(0));
  const OccupancyGrid& grid = bench::RandomGrid(side);
  const MiParams params{.beams = bench::kBeams};
  double seconds = 0.0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    benchmark::DoNotOptimize(compute(grid, params, Radians(state.range(1))));
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  ReportAgainstFull(state, side, seconds);
}

// Args: side, field of view in degrees.
void BM_BestHeading(benchmark::State& state) {
  TimeAgainstFull(state, [](const OccupancyGrid& g, const MiParams& p, double fov) {
    return ComputeBestHeading(g, p, fov);
  });
}

void BM_HeadingSurface(benchmark::State& state) {
  TimeAgainstFull(state, [](const OccupancyGrid& g, const MiParams& p, double fov) {
    return ComputeHeadingSurface(g, p, fov, 0);
  });
}

}  // namespace
}  // namespace fcmi

BENCHMARK(fcmi::BM_BestHeading)
    ->ArgsProduct({{250, 1000}, {90, 180}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(fcmi::BM_HeadingSurface)
    ->ArgsProduct({{250, 1000}, {90, 180}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
