// fcmi-bench: the FCMI surface against the plain scalar baseline and an O(ray length) per
// cell-beam evaluator, as ratios within one run (absolute times drift on shared machines).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cstdio>
#include <map>
#include <random>
#include <string>

#include "bench_maps.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/reference_fcmi.hpp"
#include "fcmi/support/process_memory.hpp"
#include "fcmi/surface.hpp"
#include "fcmi/thread_pool.hpp"

namespace fcmi {
namespace {

using bench::kBeams;
using bench::RandomGrid;
using bench::ShippedGrid;

void SetCellBeamCounters(benchmark::State& state, const OccupancyGrid& grid, int threads) {
  const double cell_beams = static_cast<double>(grid.geometry().CellCount()) * kBeams;
  state.counters["cell_beams"] = cell_beams;
  // Seconds per cell-beam per thread, shown in ns by the reporter below.
  state.counters["per_cell_beam_thread"] =
      benchmark::Counter(cell_beams / threads, benchmark::Counter::kIsIterationInvariantRate |
                                                   benchmark::Counter::kInvert);
}

void BM_Baseline(benchmark::State& state) {
  const OccupancyGrid& grid = RandomGrid(static_cast<int>(state.range(0)));
  const MiParams params{.beams = kBeams};
  const int rays = static_cast<int>(state.range(1));
  for (auto _ : state) benchmark::DoNotOptimize(ComputeSurfaceReference(grid, params, rays));
  SetCellBeamCounters(state, grid, 1);
}

template <Precision P>
void BM_Fcmi(benchmark::State& state) {
  const OccupancyGrid& grid = RandomGrid(static_cast<int>(state.range(0)));
  const int threads = state.range(1) > 0 ? static_cast<int>(state.range(1)) : DefaultThreadCount();
  ThreadPool pool(threads);
  SurfaceOptions options;
  options.pool = &pool;
  const MiParams params{.beams = kBeams};
  for (auto _ : state) {
    if constexpr (P == Precision::kFloat32) {
      benchmark::DoNotOptimize(ComputeSurface(grid, params, options));
    } else {
      benchmark::DoNotOptimize(ComputeSurfaceF64(grid, params, options));
    }
  }
  SetCellBeamCounters(state, grid, threads);
}

// Every cell evaluated by the per-pose oracle: O(ray length) per cell-beam, as FSMI-style
// methods are.
void BM_PerPose(benchmark::State& state) {
  const OccupancyGrid& grid = RandomGrid(static_cast<int>(state.range(0)));
  const PoseEvaluator oracle(grid, MiParams{.beams = kBeams});
  for (auto _ : state) {
    double sum = 0.0;
    for (int y = 0; y < grid.height(); ++y) {
      for (int x = 0; x < grid.width(); ++x) sum += oracle.EvaluateCell(x, y);
    }
    benchmark::DoNotOptimize(sum);
  }
  SetCellBeamCounters(state, grid, 1);
}

void BM_ShippedMap(benchmark::State& state, const std::string& name) {
  const OccupancyGrid& grid = ShippedGrid(name);
  ThreadPool pool(1);
  SurfaceOptions options;
  options.pool = &pool;
  for (auto _ : state) {
    benchmark::DoNotOptimize(ComputeSurface(grid, MiParams{.beams = kBeams}, options));
  }
  SetCellBeamCounters(state, grid, 1);
}

// Peak memory of one float32 surface beyond the input grid, per cell.
void BM_MemoryPerCell(benchmark::State& state) {
  const int side = static_cast<int>(state.range(0));
  const OccupancyGrid& grid = RandomGrid(side);
  double per_cell = 0.0;
  for (auto _ : state) {
    support::ResetPeakMemory();
    const std::size_t before = support::StatusBytes("VmRSS:");
    const Surface<float> surface = ComputeSurface(grid, MiParams{.beams = 8});
    per_cell = static_cast<double>(support::StatusBytes("VmHWM:") - before) /
               static_cast<double>(grid.geometry().CellCount());
    benchmark::DoNotOptimize(surface.mi.data());
  }
  state.counters["bytes_per_cell"] = per_cell;
}

}  // namespace
}  // namespace fcmi

using fcmi::BM_ShippedMap;
using fcmi::Precision;

BENCHMARK(fcmi::BM_MemoryPerCell)->Arg(2000)->Iterations(1)->Unit(benchmark::kMillisecond);
// Baseline: the scalar transcription of Algorithm 1, one ray per cell (the paper's layout)
// and two (the engine's layout).
BENCHMARK(fcmi::BM_Baseline)
    ->ArgsProduct({{250}, {1, 2}})
    ->Unit(benchmark::kMillisecond)
    ->Iterations(1);
BENCHMARK(fcmi::BM_Baseline)->Args({1000, 1})->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(fcmi::BM_PerPose)->Arg(100)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(fcmi::BM_Fcmi<Precision::kFloat32>)
    ->ArgsProduct({{100, 250, 500, 1000, 2000}, {1, 0}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(fcmi::BM_Fcmi<Precision::kFloat64>)
    ->ArgsProduct({{250, 1000}, {1, 0}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK_CAPTURE(BM_ShippedMap, classroom_incomplete, "classroom_incomplete")
    ->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ShippedMap, cubicles, "cubicles")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ShippedMap, depot, "depot")->Unit(benchmark::kMillisecond);
BENCHMARK_CAPTURE(BM_ShippedMap, tb3_sandbox, "tb3_sandbox")->Unit(benchmark::kMillisecond);

namespace {

// Prints, after the usual table, each run's time per cell-beam and its speed-up over the
// scalar baseline with one ray per cell (BM_Baseline/N/1) measured in the same run.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& run : runs) {
      const auto cells = run.counters.find("cell_beams");
      if (cells == run.counters.end() || run.iterations == 0) continue;
      const double seconds = run.real_accumulated_time / static_cast<double>(run.iterations);
      rows_.push_back({run.benchmark_name(), seconds / cells->second.value});
    }
  }

  void Finalize() override {
    ConsoleReporter::Finalize();
    double baseline = 0.0;
    for (const Row& row : rows_) {
      if (row.name.find("BM_Baseline/1000/1") != std::string::npos ||
          (baseline == 0.0 && row.name.find("BM_Baseline/250/1") != std::string::npos)) {
        baseline = row.seconds_per_cell_beam;
      }
    }
    std::printf("\n%-70s %14s %12s\n", "benchmark", "ns/cell-beam", "vs baseline");
    for (const Row& row : rows_) {
      const double ratio = baseline > 0.0 ? baseline / row.seconds_per_cell_beam : 0.0;
      std::printf("%-70s %14.3f %11.1fx\n", row.name.c_str(), 1e9 * row.seconds_per_cell_beam,
                  ratio);
    }
  }

 private:
  struct Row {
    std::string name;
    double seconds_per_cell_beam;
  };
  std::vector<Row> rows_;
};

}  // namespace

int main(int argc, char** argv) {
  // --simd=NAME limits the engine to one instruction set (SSE4, AVX2, AVX3, ...).
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg.rfind("--simd=", 0) != 0) continue;
    if (!fcmi::LimitSimdTarget(arg.substr(7))) {
      std::fprintf(stderr, "fcmi-bench: this CPU has no SIMD target %s\n", arg.c_str() + 7);
      return 1;
    }
    std::copy(argv + i + 1, argv + argc, argv + i);
    --argc;
    break;
  }
  benchmark::Initialize(&argc, argv);
  if (benchmark::ReportUnrecognizedArguments(argc, argv)) return 1;
  std::printf("SIMD target: %s, threads available: %d\n", fcmi::ActiveSimdTarget(),
              fcmi::DefaultThreadCount());
  RatioReporter reporter;
  benchmark::RunSpecifiedBenchmarks(&reporter);
  benchmark::Shutdown();
  return 0;
}
