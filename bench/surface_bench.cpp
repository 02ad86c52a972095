// fcmi-bench: the FCMI surface against the plain scalar baseline and an O(ray length) per
// cell-beam evaluator, as ratios within one run (absolute times drift on shared machines).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <map>
#include <random>
#include <string>

#include "bench_maps.hpp"
#include "fcmi/beam_recursion.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/ray_layout.hpp"
#include "fcmi/reference_fcmi.hpp"
#include "fcmi/support/process_memory.hpp"
#include "fcmi/surface.hpp"
#include "fcmi/thread_pool.hpp"
#include "sweep.hpp"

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

// The engine on RandomGrid(range(0)) with range(1) threads (0: all), `rays_per_cell` rays.
template <Precision P>
void TimeEngine(benchmark::State& state, int rays_per_cell) {
  const OccupancyGrid& grid = RandomGrid(static_cast<int>(state.range(0)));
  const int threads = state.range(1) > 0 ? static_cast<int>(state.range(1)) : DefaultThreadCount();
  ThreadPool pool(threads);
  SurfaceOptions options;
  options.pool = &pool;
  options.rays_per_cell = rays_per_cell;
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

template <Precision P>
void BM_Fcmi(benchmark::State& state) {
  TimeEngine<P>(state, SurfaceOptions{}.rays_per_cell);
}

// The layout with one ray per cell width: half the work, less accurate than the exact N-beam
// sum (see docs/performance.md).
void BM_FcmiOneRayPerCell(benchmark::State& state) { TimeEngine<Precision::kFloat32>(state, 1); }

// Every cell evaluated by the per-pose oracle: O(ray length) per cell-beam, as FSMI-style
// methods are.
void TimePerPose(benchmark::State& state, const OccupancyGrid& grid, const PoseEvaluator& oracle) {
  for (auto _ : state) {
    double sum = 0.0;
    for (int y = 0; y < grid.height(); ++y) {
      for (int x = 0; x < grid.width(); ++x) sum += oracle.EvaluateCell(x, y);
    }
    benchmark::DoNotOptimize(sum);
  }
  SetCellBeamCounters(state, grid, 1);
}

void BM_PerPose(benchmark::State& state) {
  const OccupancyGrid& grid = RandomGrid(static_cast<int>(state.range(0)));
  TimePerPose(state, grid, PoseEvaluator(grid, MiParams{.beams = kBeams}));
}

// The same with rates computed as the rays cross their cells (the server's per-pose calls),
// on a random map, where no two neighbours share a rate.
void BM_PerPoseBorrowing(benchmark::State& state) {
  const OccupancyGrid& grid = RandomGrid(static_cast<int>(state.range(0)));
  TimePerPose(state, grid, PoseEvaluator::OverBorrowedGrid(grid, MiParams{.beams = kBeams}));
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

// The kernel's piece code on straight rays in lockstep vectors, one ray per cell row and one
// piece per cell, 200 times over the map: one coefficient evaluation per cell-beam. It prices
// an evaluation, and the engine's time over it counts the evaluations the engine pays for.
void BM_StraightRays(benchmark::State& state) {
  const OccupancyGrid& grid = RandomGrid(static_cast<int>(state.range(0)));
  const MiParams params{.beams = kBeams};
  ThreadPool pool(1);
  detail::AxisClassBuffers<float> buffers(grid, params, /*x_major=*/true, pool);
  detail::StraightSweepTask<float> task;
  task.rates = buffers.Rates();
  task.out = buffers.Out();
  task.weight = static_cast<float>(kFullCircle / kBeams);
  task.blocked_b1 = BeamState<float>::Blocked(params.ln_lambda).b1;
  task.rays = grid.height();
  task.lines = grid.width();
  for (auto _ : state) {
    for (int beam = 0; beam < kBeams; ++beam) detail::SweepStraightRays(task);
    benchmark::ClobberMemory();
  }
  SetCellBeamCounters(state, grid, 1);
}

// Coefficient evaluations per cell of one step: each piece takes one, except the two equal
// halves of a cell that a ray crosses without changing rows, which share one.
int StepEvaluations(const LayoutStep& step) { return step.repeats_first ? 1 : step.piece_count; }

// Coefficient evaluations per cell-beam of the engine's layout on a side x side map. Each
// phase's rays sample every cell of a column once, so a step's evaluations count once per
// cell of the column; two phases that share their half pieces there evaluate them once.
double LayoutEvaluationsPerCellBeam(int side) {
  double evaluations = 0.0;
  for (int j = 0; j < kBeams; ++j) {
    const AngleLayout layout =
        BuildAngleLayout(side, side, kFullCircle * j / kBeams, SurfaceOptions{}.rays_per_cell);
    for (std::size_t s = 0; s < layout.phases[0].steps.size(); ++s) {
      int per_cell = 0;
      for (const PhaseLayout& phase : layout.phases) per_cell += StepEvaluations(phase.steps[s]);
      if (layout.phases.size() == 2 &&
          SharesHalfPieces(layout.phases[0].steps[s], layout.phases[1].steps[s])) {
        per_cell -= 1;
      }
      evaluations += static_cast<double>(per_cell) * layout.minor_size;
    }
  }
  return evaluations / (static_cast<double>(side) * side * kBeams);
}

// Peak memory of one float32 surface beyond the input grid, per cell.
void BM_MemoryPerCell(benchmark::State& state) {
  const int side = static_cast<int>(state.range(0));
  const OccupancyGrid& grid = RandomGrid(side);
  double per_cell = 0.0;
  for (auto _ : state) {
    // Memory kept from earlier surfaces would be reused and not counted.
    ReleaseCachedMemory();
    const support::PeakMemoryProbe probe;
    const Surface<float> surface = ComputeSurface(grid, MiParams{.beams = 8});
    per_cell =
        static_cast<double>(probe.AddedBytes()) / static_cast<double>(grid.geometry().CellCount());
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
BENCHMARK(fcmi::BM_PerPoseBorrowing)->Arg(100)->Unit(benchmark::kMillisecond)->Iterations(1);
BENCHMARK(fcmi::BM_StraightRays)->Arg(250)->Arg(1000)->Unit(benchmark::kMillisecond);
BENCHMARK(fcmi::BM_Fcmi<Precision::kFloat32>)
    ->ArgsProduct({{100, 250, 500, 1000, 2000}, {1, 0}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(fcmi::BM_FcmiOneRayPerCell)
    ->ArgsProduct({{1000}, {1, 0}})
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

// Prints, after the usual table, each benchmark's time per cell-beam (best and median over
// --benchmark_repetitions) and its speed-up over the scalar baseline with one ray per cell
// (BM_Baseline/1000/1, else BM_Baseline/250/1) measured in the same run, then what all
// threads give over one. The best of several runs is the figure least disturbed by the
// machine's other load; with random interleaving the runs of each case spread over the whole run.
class RatioReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& run : runs) {
      const auto cells = run.counters.find("cell_beams");
      if (run.run_type == Run::RT_Aggregate || cells == run.counters.end() || run.iterations == 0) {
        continue;
      }
      const double seconds = run.real_accumulated_time / static_cast<double>(run.iterations);
      samples_[run.benchmark_name()].push_back(seconds / cells->second.value);
    }
  }

  void Finalize() override {
    ConsoleReporter::Finalize();
    const Figures baseline = BaselineFigures();
    std::printf("\n%-62s %4s %9s %9s %9s %9s\n", "benchmark (ns per cell-beam)", "runs", "best",
                "median", "best x", "median x");
    for (const auto& [name, samples] : samples_) {
      const Figures f = Summarise(samples);
      std::printf("%-62s %4zu %9.3f %9.3f %8.1fx %8.1fx\n", name.c_str(), f.runs, 1e9 * f.best,
                  1e9 * f.median, Ratio(baseline.best, f.best), Ratio(baseline.median, f.median));
    }
    PrintThreadScaling();
    PrintCostModel();
  }

 private:
  struct Figures {
    std::size_t runs = 0;
    double best = 0.0;
    double median = 0.0;
  };

  static Figures Summarise(std::vector<double> values) {
    std::sort(values.begin(), values.end());
    return {values.size(), values.front(), values[values.size() / 2]};
  }

  // Interleaved runs arrive in random order; they are listed by family and size, comparing
  // digit runs by value, so that .../250/... comes before .../1000/...
  struct NaturalOrder {
    bool operator()(const std::string& a, const std::string& b) const {
      std::size_t i = 0;
      std::size_t j = 0;
      while (i < a.size() && j < b.size()) {
        if (std::isdigit(static_cast<unsigned char>(a[i])) != 0 &&
            std::isdigit(static_cast<unsigned char>(b[j])) != 0) {
          const std::size_t a_end = a.find_first_not_of("0123456789", i);
          const std::size_t b_end = b.find_first_not_of("0123456789", j);
          const std::string x = a.substr(i, a_end - i);
          const std::string y = b.substr(j, b_end - j);
          if (x.size() != y.size()) return x.size() < y.size();
          if (x != y) return x < y;
          i = a_end == std::string::npos ? a.size() : a_end;
          j = b_end == std::string::npos ? b.size() : b_end;
          continue;
        }
        if (a[i] != b[j]) return a[i] < b[j];
        ++i;
        ++j;
      }
      return a.size() - i < b.size() - j;
    }
  };

  static double Ratio(double reference, double value) {
    return reference > 0.0 && value > 0.0 ? reference / value : 0.0;
  }

  // The samples of the first run whose name starts with `prefix`, or null.
  [[nodiscard]] const std::vector<double>* Samples(const std::string& prefix) const {
    for (const auto& [name, samples] : samples_) {
      if (name.rfind(prefix, 0) == 0) return &samples;
    }
    return nullptr;
  }

  [[nodiscard]] Figures BaselineFigures() const {
    for (const char* name : {"fcmi::BM_Baseline/1000/1/", "fcmi::BM_Baseline/250/1/"}) {
      if (const std::vector<double>* samples = Samples(name)) return Summarise(*samples);
    }
    return {};
  }

  // Engine runs on all threads (".../N/0/...") against the same case on one (".../N/1/...").
  void PrintThreadScaling() const {
    bool header = false;
    for (const auto& [all, samples] : samples_) {
      const std::size_t at = all.find("/0/");
      if (all.find("BM_Fcmi") == std::string::npos || at == std::string::npos) continue;
      const std::string one = all.substr(0, at) + "/1/" + all.substr(at + 3);
      if (!samples_.contains(one)) continue;
      if (!header) {
        std::printf("\n%-62s %9s %9s\n", "all threads over one (wall time)", "best", "median");
        header = true;
      }
      const Figures single = Summarise(samples_.at(one));
      const Figures multi = Summarise(samples);
      std::printf("%-62s %8.2fx %8.2fx\n", all.c_str(), Ratio(single.best, multi.best),
                  Ratio(single.median, multi.median));
    }
  }

  // The engine on one thread against the price of one evaluation, both at 1000 x 1000.
  void PrintCostModel() const {
    const std::vector<double>* straight = Samples("fcmi::BM_StraightRays/1000");
    const std::vector<double>* engine = Samples("fcmi::BM_Fcmi<Precision::kFloat32>/1000/1/");
    if (straight == nullptr || engine == nullptr) return;
    const double evaluation = Summarise(*straight).best;
    const double measured = Summarise(*engine).best;
    const double evaluations = fcmi::LayoutEvaluationsPerCellBeam(1000);
    std::printf(
        "\ncost model, 1000 x 1000, float32, one thread (best runs):\n"
        "  one evaluation per cell-beam (straight rays)   %7.3f ns per cell-beam\n"
        "  the layout's evaluations per cell-beam          %7.2f\n"
        "  the layout at that price                        %7.3f ns per cell-beam\n"
        "  the engine                                      %7.3f ns per cell-beam, %.2f "
        "evaluations' time\n",
        1e9 * evaluation, evaluations, 1e9 * evaluation * evaluations, 1e9 * measured,
        measured / evaluation);
  }

  std::map<std::string, std::vector<double>, NaturalOrder> samples_;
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
