// Incremental passes against a full recompute of the same map, measured in the same run.
#include <benchmark/benchmark.h>

#include <chrono>
#include <cmath>
#include <map>
#include <memory>
#include <random>

#include "bench_maps.hpp"
#include "fcmi/map_state.hpp"

namespace fcmi {
namespace {

enum class UpdateKind { kPatch64, kDisc200, kScattered };

struct MeasuredState {
  std::unique_ptr<MapState> state;
  double full_seconds = 0.0;
};

// How a benchmark's map state runs its passes.
enum class PassMode {
  kDefault,
  kForced,   // every pass stays incremental however much work it plans
  kRebuilt,  // no layouts kept: each pass builds them
};

// One map state per side and mode, with the time of one full recompute measured once.
MeasuredState& StateFor(int side, PassMode mode) {
  static std::map<std::pair<int, PassMode>, MeasuredState> cache;
  auto it = cache.find({side, mode});
  if (it == cache.end()) {
    MeasuredState measured;
    MapStateOptions options;
    if (mode == PassMode::kForced) options.max_work_fraction = 1e9;
    if (mode == PassMode::kRebuilt) options.max_kept_layout_bytes = 0;
    measured.state = std::make_unique<MapState>(bench::RandomGrid(side),
                                                MiParams{.beams = bench::kBeams}, options);
    const auto start = std::chrono::steady_clock::now();
    measured.state->Recompute();
    measured.full_seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    it = cache.emplace(std::make_pair(side, mode), std::move(measured)).first;
  }
  return it->second;
}

// An update of the given kind near the map's centre, with fresh random values.
MapUpdate MakeUpdate(UpdateKind kind, int side, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> unit(0.0F, 1.0F);
  MapUpdate update;
  const int centre = side / 2;
  switch (kind) {
    case UpdateKind::kPatch64: {
      CellPatch patch{centre - 32, centre - 32, 64, 64, std::vector<float>(64 * 64)};
      for (float& v : patch.values) v = unit(rng);
      update.patches.push_back(std::move(patch));
      break;
    }
    case UpdateKind::kDisc200: {
      const int radius = std::min(200, side / 4);
      for (int y = -radius; y <= radius; ++y) {
        for (int x = -radius; x <= radius; ++x) {
          if (x * x + y * y <= radius * radius) {
            update.cells.push_back({centre + x, centre + y, unit(rng)});
          }
        }
      }
      break;
    }
    case UpdateKind::kScattered: {
      std::uniform_int_distribution<int> at(0, side - 1);
      const auto count = static_cast<std::size_t>(side) * side / 1000;
      for (std::size_t i = 0; i < count; ++i) update.cells.push_back({at(rng), at(rng), unit(rng)});
      break;
    }
  }
  return update;
}

void BM_Incremental(benchmark::State& state) {
  const int side = static_cast<int>(state.range(0));
  const auto kind = static_cast<UpdateKind>(state.range(1));
  MeasuredState& measured = StateFor(side, static_cast<PassMode>(state.range(2)));
  std::mt19937_64 rng(static_cast<std::uint64_t>(state.range(1)));
  double work = 0.0;
  double seconds = 0.0;
  int full_passes = 0;
  for (auto _ : state) {
    state.PauseTiming();
    const MapUpdate update = MakeUpdate(kind, side, rng);
    state.ResumeTiming();
    const auto start = std::chrono::steady_clock::now();
    measured.state->Submit(update);
    const RefreshStats stats = measured.state->Refresh();
    seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    work += stats.work_fraction;
    full_passes += stats.full ? 1 : 0;
  }
  const auto iterations = static_cast<double>(state.iterations());
  state.counters["work_fraction"] = work / iterations;
  state.counters["full_passes"] = full_passes;
  state.counters["full_ms"] = 1e3 * measured.full_seconds;
  state.counters["of_full_time"] = seconds / iterations / measured.full_seconds;
}

}  // namespace
}  // namespace fcmi

// Args: side, kind (0: 64 x 64 patch, 1: disc of radius 200, 2: 0.1% of cells scattered),
// mode (0: as configured by default; 1: incremental whatever the planned work, instead of
// falling back to a full pass; 2: the layouts built for each pass instead of kept).
BENCHMARK(fcmi::BM_Incremental)
    ->ArgsProduct({{500, 2000}, {0, 1, 2}, {0}})
    ->Args({2000, 2, 1})
    ->Args({500, 0, 2})
    ->Args({2000, 0, 2})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
