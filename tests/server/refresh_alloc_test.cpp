// A map's refresh when memory runs out: one allocation on the compute thread fails, at each
// allocation of a refresh in turn. The map's callers hear that the server ran out of memory (or
// get the surface, where the failure was absorbed), nothing crashes, no update is lost, and the
// next update brings the surface of the whole grid. A separate binary, as it replaces operator
// new.
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <new>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "../core/error_figures.hpp"
#include "compute_scheduler.hpp"
#include "compute_thread_hold.hpp"
#include "fcmi/surface.hpp"
#include "map_registry.hpp"
#include "small_maps.hpp"
#include "store.hpp"
#include "test_files.hpp"

namespace {

// Set on the compute thread only: the handlers' threads and the pool's workers allocate freely.
thread_local bool t_counted = false;
// Allocations the counted thread may still make before one fails (once); negative: none fails.
std::atomic<long> g_allocations_before_failure{-1};

void* Allocate(std::size_t size, std::size_t alignment) {
  if (t_counted && g_allocations_before_failure.load() >= 0 &&
      g_allocations_before_failure.fetch_sub(1) == 0) {
    throw std::bad_alloc();
  }
  const std::size_t bytes = size == 0 ? 1 : size;
  void* p = alignment <= alignof(std::max_align_t)
                ? std::malloc(bytes)
                : std::aligned_alloc(alignment, (bytes + alignment - 1) / alignment * alignment);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}

}  // namespace

void* operator new(std::size_t size) { return Allocate(size, alignof(std::max_align_t)); }
void* operator new(std::size_t size, std::align_val_t alignment) {
  return Allocate(size, static_cast<std::size_t>(alignment));
}
// GCC takes free() in a replacement operator delete for a mismatch with new; it is the pair.
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t /*size*/) noexcept { std::free(p); }
void operator delete(void* p, std::align_val_t /*alignment*/) noexcept { std::free(p); }
void operator delete(void* p, std::size_t /*size*/, std::align_val_t /*alignment*/) noexcept {
  std::free(p);
}
#pragma GCC diagnostic pop

namespace fcmi::server {
namespace {

constexpr int kWidth = 24;
constexpr int kHeight = 20;

MapConfig SmallConfig() { return testing::SmallConfig(kWidth, kHeight, 8); }

// A patch of random values, applied to `grid` too, as the map should apply it.
MapUpdate SentPatch(std::mt19937& rng, OccupancyGrid& grid) {
  MapUpdate update = testing::RandomPatch(rng, grid.geometry(), 5);
  ApplyUpdate(update, grid);
  return update;
}

// A registry whose compute thread (the only thread computing) is the one where allocations
// fail.
struct CountedCompute {
  explicit CountedCompute(const ServerLimits& limits) : registry(limits, scheduler, nullptr) {
    scheduler.Post([] { t_counted = true; });
  }
  ComputeScheduler scheduler{1};
  MapRegistry registry;
};

// The snapshot of `version` (the first snapshot, whatever its version, without one), or null
// once the map says its surface failed (or after a minute).
std::shared_ptr<const MapSnapshot> SurfaceOrFailure(MapEntry& entry,
                                                    std::optional<std::uint64_t> version) {
  const std::optional<std::uint64_t> after =
      version ? std::optional<std::uint64_t>(*version - 1) : std::nullopt;
  for (int tries = 0; tries < 12000; ++tries) {
    auto snapshot = entry.WaitNewer(after, std::chrono::milliseconds(5));
    if (snapshot && (!version || snapshot->version >= *version)) return snapshot;
    if (!entry.failure().empty()) return nullptr;
  }
  ADD_FAILURE() << "neither a surface nor a failure";
  return nullptr;
}

// The map's first snapshot, or null once the map says its surface failed.
std::shared_ptr<const MapSnapshot> FirstSurface(MapEntry& entry) {
  return SurfaceOrFailure(entry, std::nullopt);
}

// The snapshot holds every update sent, and the surface of that grid.
void ExpectWholeSurface(const MapSnapshot& snapshot, const OccupancyGrid& grid) {
  ASSERT_EQ(std::vector<float>(snapshot.grid.cells().begin(), snapshot.grid.cells().end()),
            std::vector<float>(grid.cells().begin(), grid.cells().end()));
  const Surface<double> full = ComputeSurfaceF64(grid, SmallConfig().params);
  EXPECT_LT(fcmi::testing::MaxErrorOverMax(snapshot.surface.mi, full.mi), 1e-4);
}

// The first surface of a new map, and an update's incremental pass with its layouts kept or
// built for the pass.
enum class Pass { kFirst, kIncremental, kIncrementalBuildingLayouts };

class RefreshAllocation : public ::testing::TestWithParam<Pass> {};

TEST_P(RefreshAllocation, EachFailedAllocationIsReportedAndTheNextUpdateRecovers) {
  ServerLimits limits;
  if (GetParam() == Pass::kIncrementalBuildingLayouts) limits.max_kept_layout_bytes = 0;
  limits.first_surface_retry = std::chrono::hours(1);  // only updates try again here
  CountedCompute compute(limits);
  MapRegistry& registry = compute.registry;
  std::mt19937 rng(7);
  const OccupancyGrid initial = testing::RandomGrid(SmallConfig().geometry, 7);
  OccupancyGrid grid = initial;
  const auto make_map = [&] { return registry.Create("m", SmallConfig(), initial); };
  std::shared_ptr<MapEntry> entry;
  if (GetParam() != Pass::kFirst) {
    entry = make_map();
    ASSERT_NE(FirstSurface(*entry), nullptr) << "no first surface";
  }
  int failures = 0;
  long allocations = 0;
  for (long allowed = 0;; ++allowed) {
    SCOPED_TRACE("allocations allowed: " + std::to_string(allowed));
    g_allocations_before_failure = allowed;
    std::shared_ptr<const MapSnapshot> snapshot;
    if (GetParam() == Pass::kFirst) {
      if (entry) registry.Delete("m");
      grid = initial;
      entry = make_map();
      snapshot = FirstSurface(*entry);
    } else {
      snapshot =
          SurfaceOrFailure(*entry, registry.Update(entry, SentPatch(rng, grid), std::nullopt));
    }
    const bool failed_somewhere = g_allocations_before_failure.load() < 0;
    g_allocations_before_failure = -1;
    if (snapshot == nullptr) {
      ++failures;
      EXPECT_NE(entry->failure().find("ran out of memory"), std::string::npos) << entry->failure();
      // The next update tries again, and its surface is the whole grid's.
      const std::uint64_t next = registry.Update(entry, SentPatch(rng, grid), std::nullopt);
      snapshot = SurfaceOrFailure(*entry, next);
      ASSERT_NE(snapshot, nullptr) << entry->failure();
    }
    ASSERT_NO_FATAL_FAILURE(ExpectWholeSurface(*snapshot, grid));
    if (!failed_somewhere) {  // the refresh made fewer allocations than allowed
      allocations = allowed;
      break;
    }
    ASSERT_LT(allowed, 100000) << "a refresh that never ends its allocations";
  }
  EXPECT_GT(failures, 0);
  std::printf("a refresh made %ld allocations on the compute thread; %d failures reported\n",
              allocations, failures);
}

INSTANTIATE_TEST_SUITE_P(Passes, RefreshAllocation,
                         ::testing::Values(Pass::kFirst, Pass::kIncremental,
                                           Pass::kIncrementalBuildingLayouts));

// A map that gets no updates tries again by itself, each time later, until memory is back.
TEST(SurfaceRetry, AFailedSurfaceIsTriedAgainByItselfEachTimeLater) {
  ServerLimits limits;
  limits.first_surface_retry = std::chrono::milliseconds(500);
  CountedCompute compute(limits);
  const OccupancyGrid grid = testing::RandomGrid(SmallConfig().geometry, 3);
  const auto start = std::chrono::steady_clock::now();
  // On the compute thread, in this order: the first try fails, and so does the retry.
  const auto fail_next = [] { g_allocations_before_failure = 0; };
  std::shared_ptr<MapEntry> entry;
  {
    testing::ComputeThreadHold hold(compute.scheduler);
    compute.scheduler.Post(fail_next);
    entry = compute.registry.Create("m", SmallConfig(), grid);
    compute.scheduler.Post(fail_next);
  }
  auto failed_saying = [&](const std::string& words) {
    for (int tries = 0; tries < 10000; ++tries) {
      if (entry->failure().find(words) != std::string::npos) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return false;
  };
  // The second message stands for a second, until the third try.
  ASSERT_TRUE(failed_saying("ran out of memory; it is tried again 1 s after this failure"))
      << entry->failure();
  std::shared_ptr<const MapSnapshot> snapshot;
  for (int tries = 0; tries < 600 && snapshot == nullptr; ++tries) {
    snapshot = entry->WaitNewer(std::nullopt, std::chrono::milliseconds(100));
  }
  ASSERT_NE(snapshot, nullptr) << entry->failure();
  // Each try waited its turn: 0.5 s, then 1 s.
  EXPECT_GE(std::chrono::steady_clock::now() - start, std::chrono::milliseconds(1500));
  EXPECT_EQ(snapshot->version, 0U);
  ASSERT_NO_FATAL_FAILURE(ExpectWholeSurface(*snapshot, grid));
  EXPECT_EQ(entry->failure(), "");
}

// An update whose patches hold the whole map twice: the log then holds two grids' worth, and
// the map is compacted. `grid` gets it too.
MapUpdate CompactingUpdate(std::mt19937& rng, OccupancyGrid& grid) {
  MapUpdate update = testing::RandomPatch(rng, grid.geometry(), 5);
  const OccupancyGrid whole = testing::RandomGrid(grid.geometry(), static_cast<unsigned>(rng()));
  for (int copy = 0; copy < 2; ++copy) {
    update.patches.push_back({0, 0, kWidth, kHeight, {whole.cells().begin(), whole.cells().end()}});
  }
  ApplyUpdate(update, grid);
  return update;
}

// The same on the handler's side: one allocation of an update fails, at each of its allocations
// in turn. The update is either refused, and nowhere (in memory or in the store), or made, and
// everywhere; a refresh that could not be scheduled is scheduled by the next update.
TEST(UpdateAllocation, EachFailedAllocationRefusesTheUpdateWhollyOrMakesIt) {
  const testing::TempDir dir;
  std::mt19937 rng(11);
  OccupancyGrid grid = testing::RandomGrid(SmallConfig().geometry, 11);
  std::uint64_t version = 0;
  int refused = 0;
  long allocations = 0;
  {
    auto store = Store::Open(dir.path.string());
    // Allocations fail on this thread alone, not on the compute thread, which may be busy with
    // the last update's refresh.
    ComputeScheduler scheduler(1);
    MapRegistry registry(ServerLimits{}, scheduler, store.get());
    const auto entry = registry.Create("m", SmallConfig(), grid);
    t_counted = true;
    for (long allowed = 0;; ++allowed) {
      SCOPED_TRACE("allocations allowed: " + std::to_string(allowed));
      OccupancyGrid changed = grid;
      MapUpdate update = CompactingUpdate(rng, changed);
      g_allocations_before_failure = allowed;
      bool made = false;
      try {
        version = registry.Update(entry, std::move(update), std::nullopt);
        made = true;
      } catch (const std::bad_alloc&) {
      } catch (const RpcError& e) {
        EXPECT_EQ(e.status().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << e.what();
        EXPECT_NE(std::string(e.what()).find("ran out of memory"), std::string::npos) << e.what();
      }
      const bool failed_somewhere = g_allocations_before_failure.load() < 0;
      g_allocations_before_failure = -1;
      ASSERT_EQ(entry->version(), version);
      if (made) {
        grid = changed;
      } else {
        ++refused;
      }
      const auto [cells, at] = entry->LatestCells({0, 0, kWidth, kHeight});
      ASSERT_EQ(at, version);
      ASSERT_EQ(cells, std::vector<float>(grid.cells().begin(), grid.cells().end()));
      if (!failed_somewhere) {
        allocations = allowed;
        break;
      }
      ASSERT_LT(allowed, 100000) << "an update that never ends its allocations";
    }
    t_counted = false;
    // One more update, and the surface follows the whole grid.
    version = registry.Update(entry, SentPatch(rng, grid), std::nullopt);
    const auto snapshot = SurfaceOrFailure(*entry, version);
    ASSERT_NE(snapshot, nullptr) << entry->failure();
    ASSERT_NO_FATAL_FAILURE(ExpectWholeSurface(*snapshot, grid));
  }
  EXPECT_GT(refused, 0);
  std::printf("an update made %ld allocations on its thread; %d refused\n", allocations, refused);
  // The store holds what memory held: each refused update is in neither.
  int maps = 0;
  Store::Open(dir.path.string())
      ->LoadAll([&](const std::string& id, const MapConfig& /*config*/, const OccupancyGrid& stored,
                    std::uint64_t stored_version, std::uint64_t /*snapshot_version*/) {
        ++maps;
        EXPECT_EQ(id, "m");
        EXPECT_EQ(stored_version, version);
        EXPECT_EQ(std::vector<float>(stored.cells().begin(), stored.cells().end()),
                  std::vector<float>(grid.cells().begin(), grid.cells().end()));
      });
  EXPECT_EQ(maps, 1);
}

// SQLite's own allocations (malloc, not operator new) failing: the update is refused the same
// way, and is neither in memory nor in the store.
TEST(UpdateAllocation, AStoreOutOfMemoryRefusesTheUpdateWholly) {
  const testing::TempDir dir;
  std::mt19937 rng(13);
  OccupancyGrid grid = testing::RandomGrid(SmallConfig().geometry, 13);
  std::uint64_t version = 0;
  {
    auto store = Store::Open(dir.path.string());
    ComputeScheduler scheduler(1);
    MapRegistry registry(ServerLimits{}, scheduler, store.get());
    const auto entry = registry.Create("m", SmallConfig(), grid);
    OccupancyGrid changed = grid;
    MapUpdate update = CompactingUpdate(rng, changed);
    // Less room than the update's record takes.
    sqlite3_hard_heap_limit64(sqlite3_memory_used() + 1024);
    try {
      (void)registry.Update(entry, std::move(update), std::nullopt);
      ADD_FAILURE() << "an update made with no memory for its record";
    } catch (const RpcError& e) {
      EXPECT_EQ(e.status().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << e.what();
      EXPECT_NE(std::string(e.what()).find("ran out of memory"), std::string::npos) << e.what();
    }
    sqlite3_hard_heap_limit64(0);
    EXPECT_EQ(entry->version(), 0U);
    EXPECT_EQ(entry->LatestCells({0, 0, kWidth, kHeight}).first,
              std::vector<float>(grid.cells().begin(), grid.cells().end()));
    version = registry.Update(entry, SentPatch(rng, grid), std::nullopt);
    EXPECT_EQ(version, 1U);
  }
  Store::Open(dir.path.string())
      ->LoadAll([&](const std::string& /*id*/, const MapConfig& /*config*/,
                    const OccupancyGrid& stored, std::uint64_t stored_version,
                    std::uint64_t /*snapshot_version*/) {
        EXPECT_EQ(stored_version, version);
        EXPECT_EQ(std::vector<float>(stored.cells().begin(), stored.cells().end()),
                  std::vector<float>(grid.cells().begin(), grid.cells().end()));
      });
}

// And for a new map: it is refused wholly (neither served nor stored) or made, and then gets its
// surface, from a retry where its first refresh could not be queued.
TEST(CreateAllocation, EachFailedAllocationRefusesTheMapWhollyOrMakesIt) {
  const testing::TempDir dir;
  auto store = Store::Open(dir.path.string());
  ServerLimits limits;
  limits.first_surface_retry = std::chrono::milliseconds(20);
  ComputeScheduler scheduler(1);
  MapRegistry registry(limits, scheduler, store.get());
  const OccupancyGrid grid = testing::RandomGrid(SmallConfig().geometry, 5);
  int refused = 0;
  long allocations = 0;
  for (long allowed = 0;; ++allowed) {
    SCOPED_TRACE("allocations allowed: " + std::to_string(allowed));
    t_counted = true;
    g_allocations_before_failure = allowed;
    std::shared_ptr<MapEntry> entry;
    try {
      entry = registry.Create("m", SmallConfig(), grid);
    } catch (const std::bad_alloc&) {
    } catch (const RpcError& e) {
      EXPECT_EQ(e.status().error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << e.what();
    }
    const bool failed_somewhere = g_allocations_before_failure.load() < 0;
    g_allocations_before_failure = -1;
    t_counted = false;
    int stored = 0;
    store->LoadAll([&](const std::string& /*id*/, const MapConfig& /*config*/,
                       const OccupancyGrid& /*grid*/, std::uint64_t /*version*/,
                       std::uint64_t /*snapshot_version*/) { ++stored; });
    if (entry == nullptr) {
      ++refused;
      EXPECT_EQ(registry.size(), 0U);
      EXPECT_EQ(stored, 0);
    } else {
      EXPECT_EQ(stored, 1);
      const auto snapshot = FirstSurface(*entry);
      ASSERT_NE(snapshot, nullptr) << entry->failure();
      ASSERT_NO_FATAL_FAILURE(ExpectWholeSurface(*snapshot, grid));
      registry.Delete("m");
    }
    if (!failed_somewhere) {
      allocations = allowed;
      break;
    }
    ASSERT_LT(allowed, 100000) << "a creation that never ends its allocations";
  }
  EXPECT_GT(refused, 0);
  std::printf("a creation made %ld allocations on its thread; %d refused\n", allocations, refused);
}

}  // namespace
}  // namespace fcmi::server
