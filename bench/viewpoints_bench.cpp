// Top-k viewpoints, plain and conditioned for a fleet, against a full recompute of the same
// map state in the same run.
#include <benchmark/benchmark.h>

#include <chrono>
#include <map>
#include <memory>

#include "bench_maps.hpp"
#include "fcmi/map_state.hpp"
#include "fcmi/viewpoints.hpp"

namespace fcmi {
namespace {

struct TimedState {
  std::unique_ptr<MapState> state;
  double full_seconds = 0.0;
};

TimedState& StateFor(int side) {
  static std::map<int, TimedState> cache;
  auto it = cache.find(side);
  if (it == cache.end()) {
    TimedState timed;
    timed.state =
        std::make_unique<MapState>(bench::RandomGrid(side), MiParams{.beams = bench::kBeams});
    const auto start = std::chrono::steady_clock::now();
    timed.state->Recompute();
    timed.full_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    it = cache.emplace(side, std::move(timed)).first;
  }
  return it->second;
}

// Args: side, k, conditioned (0 or 1).
void BM_Viewpoints(benchmark::State& state) {
  const int side = static_cast<int>(state.range(0));
  TimedState& timed = StateFor(side);
  ViewpointQuery query;
  query.k = static_cast<int>(state.range(1));
  query.min_separation_m = 10.0;
  const bool conditioned = state.range(2) != 0;
  double seconds = 0.0;
  for (auto _ : state) {
    const auto start = std::chrono::steady_clock::now();
    if (conditioned) {
      benchmark::DoNotOptimize(ConditionedViewpoints(*timed.state, query));
    } else {
      benchmark::DoNotOptimize(TopViewpoints(timed.state->surface(), timed.state->grid(), query));
    }
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  state.counters["full_ms"] = 1e3 * timed.full_seconds;
  state.counters["of_full_time"] =
      seconds / static_cast<double>(state.iterations()) / timed.full_seconds;
}

}  // namespace
}  // namespace fcmi

BENCHMARK(fcmi::BM_Viewpoints)
    ->ArgsProduct({{250, 1000}, {1, 4, 16}, {0, 1}})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
