// The server's own concurrency without the network: handlers' threads writing, reading,
// creating and deleting maps while the compute thread refreshes them, against the real
// registry, scheduler and store. Built under ThreadSanitizer by scripts/sanitized-tests.sh
// (gRPC's own threads are not in play here, so its uninstrumented code cannot hide a race).
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <functional>
#include <future>
#include <map>
#include <mutex>
#include <optional>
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

namespace fcmi::server {
namespace {

namespace fs = std::filesystem;
using testing::ComputeThreadHold;
using testing::TempDir;

constexpr int kWidth = 40;
constexpr int kHeight = 32;

MapConfig SmallConfig() { return testing::SmallConfig(kWidth, kHeight, 16); }

OccupancyGrid RandomGrid(unsigned seed) {
  return testing::RandomGrid(SmallConfig().geometry, seed);
}

MapUpdate RandomPatch(std::mt19937& rng) {
  return testing::RandomPatch(rng, SmallConfig().geometry, 6);
}

// Waits until the map's published snapshot reaches `version` (version >= 1).
std::shared_ptr<const MapSnapshot> AwaitVersion(MapEntry& entry, std::uint64_t version) {
  for (int tries = 0; tries < 600; ++tries) {
    if (auto snapshot = entry.WaitNewer(version - 1, std::chrono::milliseconds(100))) {
      return snapshot;
    }
  }
  return nullptr;
}

std::vector<float> CellsOf(const OccupancyGrid& grid) {
  return {grid.cells().begin(), grid.cells().end()};
}

// What the writers did: each accepted update with the version the registry gave it.
class UpdateLog {
 public:
  void Record(std::uint64_t version, MapUpdate update) {
    const std::scoped_lock lock(mutex_);
    updates_.emplace(version, std::move(update));
  }
  // The grid after every recorded update, applied in version order.
  [[nodiscard]] OccupancyGrid Replay(OccupancyGrid grid) const {
    const std::scoped_lock lock(mutex_);
    for (const auto& [version, update] : updates_) ApplyUpdate(update, grid);
    return grid;
  }
  [[nodiscard]] std::uint64_t Count() const {
    const std::scoped_lock lock(mutex_);
    return updates_.size();
  }

 private:
  mutable std::mutex mutex_;
  std::map<std::uint64_t, MapUpdate> updates_;
};

TEST(RegistryConcurrency, WritersReadersAndDeletionsKeepEveryUpdateInOrder) {
  const TempDir dir;
  const OccupancyGrid initial = RandomGrid(1);
  constexpr int kWriters = 3;
  // Enough updates for the store to compact the map's snapshot on the way.
  constexpr int kUpdatesPerWriter = 100;
  UpdateLog log;
  std::uint64_t final_version = 0;
  {
    auto store = Store::Open(dir.path.string());
    ComputeScheduler scheduler(2);
    MapRegistry registry(ServerLimits{}, scheduler, store.get());
    const auto shared = registry.Create("shared", SmallConfig(), initial);

    std::atomic<bool> writing{true};
    std::atomic<int> failures{0};
    std::vector<std::thread> threads;
    threads.reserve(kWriters + 3);
    for (int w = 0; w < kWriters; ++w) {
      threads.emplace_back([&, w] {
        std::mt19937 rng(100 + w);
        for (int i = 0; i < kUpdatesPerWriter; ++i) {
          MapUpdate update = RandomPatch(rng);
          const MapUpdate copy = update;
          log.Record(registry.Update(shared, std::move(update), std::nullopt), copy);
        }
      });
    }
    // Readers: every snapshot they see is whole (surface and grid of one size, finite,
    // non-negative MI) and newer than the one before.
    for (int r = 0; r < 2; ++r) {
      threads.emplace_back([&] {
        std::optional<std::uint64_t> seen;
        while (writing.load()) {
          // As GetMap reads a map: the latest grid and version, never behind the surface.
          const std::uint64_t before = shared->version();
          const auto [cells, version] =
              shared->LatestCells({0, 0, initial.width(), initial.height()});
          if (cells.size() != initial.cells().size() || version < before ||
              (seen && version < *seen)) {
            ++failures;
          }
          const auto snapshot = shared->WaitNewer(seen, std::chrono::milliseconds(1));
          if (!snapshot) continue;
          const bool whole = snapshot->surface.mi.size() == snapshot->grid.cells().size() &&
                             std::all_of(snapshot->surface.mi.begin(), snapshot->surface.mi.end(),
                                         [](float v) { return std::isfinite(v) && v >= 0.0F; });
          if (!whole || (seen && snapshot->version <= *seen)) ++failures;
          seen = snapshot->version;
        }
      });
    }
    // Other maps come and go meanwhile; a deleted map is gone for finders and updaters.
    threads.emplace_back([&] {
      std::mt19937 rng(7);
      for (int i = 0; i < 20; ++i) {
        const std::string id = "churn-" + std::to_string(i);
        const auto entry = registry.Create(id, SmallConfig(), RandomGrid(10 + i));
        registry.Update(entry, RandomPatch(rng), std::nullopt);
        (void)registry.List("", 100);
        registry.Delete(id);
        try {
          (void)registry.Find(id);
          ++failures;
        } catch (const RpcError& e) {
          if (e.status().error_code() != grpc::StatusCode::NOT_FOUND) ++failures;
        }
        try {
          registry.Update(entry, RandomPatch(rng), std::nullopt);
          ++failures;
        } catch (const RpcError& e) {
          if (e.status().error_code() != grpc::StatusCode::NOT_FOUND) ++failures;
        }
      }
    });
    for (int w = 0; w < kWriters; ++w) threads[static_cast<std::size_t>(w)].join();
    writing = false;
    for (std::size_t t = kWriters; t < threads.size(); ++t) threads[t].join();
    EXPECT_EQ(failures.load(), 0);
    EXPECT_EQ(registry.size(), 1U);

    final_version = shared->version();
    ASSERT_EQ(final_version, static_cast<std::uint64_t>(kWriters * kUpdatesPerWriter));
    ASSERT_EQ(log.Count(), final_version);
    const auto snapshot = AwaitVersion(*shared, final_version);
    ASSERT_NE(snapshot, nullptr) << "no surface at version " << final_version;
    const OccupancyGrid expected = log.Replay(initial);
    EXPECT_EQ(CellsOf(snapshot->grid), CellsOf(expected));
    // The incrementally kept surface is the surface of the final grid.
    const Surface<double> full = ComputeSurfaceF64(expected, SmallConfig().params);
    EXPECT_LT(fcmi::testing::MaxErrorOverMax(snapshot->surface.mi, full.mi), 1e-4);
  }
  // Everything accepted is in the store, and nothing of the deleted maps.
  auto store = Store::Open(dir.path.string());
  std::map<std::string, std::pair<OccupancyGrid, std::uint64_t>> stored;
  store->LoadAll([&](const std::string& id, const MapConfig&, OccupancyGrid grid,
                     std::uint64_t version, std::uint64_t) {
    stored.emplace(id, std::pair{std::move(grid), version});
  });
  ASSERT_EQ(stored.size(), 1U);
  ASSERT_TRUE(stored.contains("shared"));
  EXPECT_EQ(stored.at("shared").second, final_version);
  EXPECT_EQ(CellsOf(stored.at("shared").first), CellsOf(log.Replay(initial)));
}

// Rows the store holds for a map's update log, read straight from its database file.
int StoredUpdateRows(const fs::path& dir, const std::string& id) {
  sqlite3* db = nullptr;
  const std::string path = (dir / "fcmi.sqlite3").string();
  if (sqlite3_open_v2(path.c_str(), &db, SQLITE_OPEN_READONLY, nullptr) != SQLITE_OK) {
    sqlite3_close(db);
    return -1;
  }
  sqlite3_stmt* query = nullptr;
  int rows = -1;
  if (sqlite3_prepare_v2(db, "SELECT COUNT(*) FROM updates WHERE id = ?", -1, &query, nullptr) ==
      SQLITE_OK) {
    sqlite3_bind_text(query, 1, id.c_str(), -1, SQLITE_TRANSIENT);
    if (sqlite3_step(query) == SQLITE_ROW) rows = sqlite3_column_int(query, 0);
  }
  sqlite3_finalize(query);
  sqlite3_close(db);
  return rows;
}

TEST(RegistryConcurrency, UpdatesRacingADeletionLeaveNothingInTheStore) {
  const TempDir dir;
  OccupancyGrid expected = RandomGrid(99);
  {
    auto store = Store::Open(dir.path.string());
    ComputeScheduler scheduler(1);
    MapRegistry registry(ServerLimits{}, scheduler, store.get());
    for (int round = 0; round < 8; ++round) {
      const auto entry = registry.Create("raced", SmallConfig(), RandomGrid(round));
      std::atomic<int> accepted{0};
      std::vector<std::thread> writers;
      for (int w = 0; w < 3; ++w) {
        writers.emplace_back([&, w] {
          std::mt19937 rng(round * 10 + w);
          try {
            for (;;) {
              registry.Update(entry, RandomPatch(rng), std::nullopt);
              ++accepted;
            }
          } catch (const RpcError& e) {
            EXPECT_EQ(e.status().error_code(), grpc::StatusCode::NOT_FOUND);
          }
        });
      }
      while (accepted.load() < 20) std::this_thread::yield();
      registry.Delete("raced");
      for (std::thread& writer : writers) writer.join();
      EXPECT_EQ(StoredUpdateRows(dir.path, "raced"), 0) << "round " << round;
    }
    // A map of an ID used before starts with an empty log.
    const auto entry = registry.Create("raced", SmallConfig(), expected);
    std::mt19937 rng(5);
    const MapUpdate update = RandomPatch(rng);
    EXPECT_EQ(registry.Update(entry, update, std::nullopt), 1U);
    ApplyUpdate(update, expected);
  }  // the store is closed: it is opened again below
  std::vector<std::pair<std::string, std::uint64_t>> loaded;
  Store::Open(dir.path.string())
      ->LoadAll([&](const std::string& id, const MapConfig&, const OccupancyGrid& grid,
                    std::uint64_t version, std::uint64_t) {
        loaded.emplace_back(id, version);
        EXPECT_EQ(CellsOf(grid), CellsOf(expected));
      });
  ASSERT_EQ(loaded.size(), 1U);
  EXPECT_EQ(loaded[0].second, 1U);
}

TEST(RegistryConcurrency, AMapWhoseSurfaceFailsLeavesTheOthersServed) {
  ComputeScheduler scheduler(1);
  MapRegistry registry(ServerLimits{}, scheduler, nullptr);
  MapConfig broken = SmallConfig();
  broken.params.beams = 0;  // the map state refuses it on the compute thread
  const auto bad = registry.Create("bad", broken, RandomGrid(1));
  const auto good = registry.Create("good", SmallConfig(), RandomGrid(2));
  const auto snapshot = good->WaitNewer(std::nullopt, std::chrono::seconds(60));
  ASSERT_NE(snapshot, nullptr);
  EXPECT_EQ(bad->Snapshot(), nullptr);
  EXPECT_NE(bad->failure().find("could not be computed"), std::string::npos) << bad->failure();
  EXPECT_TRUE(good->failure().empty());
}

// Readers end on a failure only while no retry is queued: an accepted update makes the old
// failure stale at once, and a failure of the retry counts again.
TEST(RegistryConcurrency, AFailureCountsOnlyForTheVersionItFailedAt) {
  ComputeScheduler scheduler(1);
  MapRegistry registry(ServerLimits{}, scheduler, nullptr);
  MapConfig broken = SmallConfig();
  broken.params.beams = 0;  // every pass of this map fails
  const auto bad = registry.Create("bad", broken, RandomGrid(1));
  auto failed_at = [&](const std::string& version) {
    for (int tries = 0; tries < 6000; ++tries) {
      if (bad->failure().find("at version " + version + " ") != std::string::npos) return true;
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return false;
  };
  ASSERT_TRUE(failed_at("0")) << bad->failure();
  // Hold the compute thread, so that the retry is queued but not yet run.
  ComputeThreadHold hold(scheduler);
  std::mt19937 rng(4);
  EXPECT_EQ(registry.Update(bad, RandomPatch(rng), std::nullopt), 1U);
  EXPECT_EQ(bad->failure(), "");
  hold.Release();
  EXPECT_TRUE(failed_at("1")) << bad->failure();
}

// Updates queued behind a long pass, more cells than the map holds, are folded in as the
// whole latest grid: the surface that follows is still the surface of the final grid.
TEST(RegistryConcurrency, UpdatesQueuedBehindALongPassConvergeToTheFinalGrid) {
  ComputeScheduler scheduler(1);
  MapRegistry registry(ServerLimits{}, scheduler, nullptr);
  const OccupancyGrid initial = RandomGrid(3);
  const auto entry = registry.Create("busy", SmallConfig(), initial);
  ASSERT_NE(entry->WaitNewer(std::nullopt, std::chrono::seconds(60)), nullptr);
  ComputeThreadHold hold(scheduler);
  std::mt19937 rng(11);
  OccupancyGrid expected = initial;
  std::uint64_t version = 0;
  for (int i = 0; i < 400; ++i) {  // about 3600 cells into a 1280-cell map
    const MapUpdate update = RandomPatch(rng);
    ApplyUpdate(update, expected);
    version = registry.Update(entry, update, std::nullopt);
  }
  hold.Release();
  const auto snapshot = AwaitVersion(*entry, version);
  ASSERT_NE(snapshot, nullptr);
  EXPECT_EQ(CellsOf(snapshot->grid), CellsOf(expected));
  const Surface<double> full = ComputeSurfaceF64(expected, SmallConfig().params);
  EXPECT_LT(fcmi::testing::MaxErrorOverMax(snapshot->surface.mi, full.mi), 1e-4);
}

// The real store, whose writes of one map ID can be held at a gate: a slow disk, on demand.
class GatedStore : public Store {
 public:
  GatedStore(std::unique_ptr<Store> inner, std::string gated_id)
      : inner_(std::move(inner)), gated_id_(std::move(gated_id)) {}
  [[nodiscard]] bool read_only() const override { return inner_->read_only(); }
  [[nodiscard]] const std::string& path() const override { return inner_->path(); }
  void PutMap(const std::string& id, const MapConfig& config, const OccupancyGrid& grid,
              std::uint64_t version) override {
    Pass(id);
    inner_->PutMap(id, config, grid, version);
  }
  void AppendUpdate(const std::string& id, std::uint64_t version,
                    const MapUpdate& update) override {
    Pass(id);
    inner_->AppendUpdate(id, version, update);
  }
  void DeleteMap(const std::string& id) override {
    Pass(id);
    inner_->DeleteMap(id);
  }
  void Compact(const std::string& id, const OccupancyGrid& grid, std::uint64_t version) override {
    if (id == gated_id_) {
      ++compactions_tried_;
      if (compactions_fail_) {
        throw StoreError(StoreFailure::kFull, "no space for a grid (a test's failure)");
      }
    }
    inner_->Compact(id, grid, version);
  }
  void LoadAll(const Visitor& visit) override { inner_->LoadAll(visit); }

  // The next write of the gated ID waits, from when it arrives until Open.
  void Close() {
    const std::scoped_lock lock(mutex_);
    closed_ = true;
    waiting_ = false;
  }
  void AwaitWriter() {
    std::unique_lock lock(mutex_);
    changed_.wait(lock, [&] { return waiting_; });
  }
  void Open() {
    const std::scoped_lock lock(mutex_);
    closed_ = false;
    changed_.notify_all();
  }
  // Compactions of the gated ID fail as on a disk with room for updates but not for a grid.
  void FailCompactions(bool fail) { compactions_fail_ = fail; }
  [[nodiscard]] int compactions_tried() const { return compactions_tried_; }
  // The next write of the gated ID fails as on a full disk.
  void FailNextWrite() {
    const std::scoped_lock lock(mutex_);
    fail_next_ = true;
  }

 private:
  void Pass(const std::string& id) {
    if (id != gated_id_) return;
    std::unique_lock lock(mutex_);
    waiting_ = true;
    changed_.notify_all();
    changed_.wait(lock, [&] { return !closed_; });
    if (fail_next_) {
      fail_next_ = false;
      throw StoreError(StoreFailure::kFull, "no space left (a test's failure)");
    }
  }

  std::unique_ptr<Store> inner_;
  std::string gated_id_;
  std::mutex mutex_;
  std::condition_variable changed_;
  bool closed_ = false;
  bool waiting_ = false;
  bool fail_next_ = false;
  std::atomic<bool> compactions_fail_ = false;
  std::atomic<int> compactions_tried_ = 0;
};

// A registry on the real store in a directory of its own, its writes of one map ID gated.
struct GatedRegistry {
  explicit GatedRegistry(const std::string& gated_id, const ServerLimits& limits = {})
      : store(Store::Open(dir.path.string()), gated_id), registry(limits, scheduler, &store) {}
  const TempDir dir;
  GatedStore store;
  ComputeScheduler scheduler{1};
  MapRegistry registry;
};

grpc::StatusCode CodeOf(const std::function<void()>& call) {
  try {
    call();
  } catch (const RpcError& e) {
    return e.status().error_code();
  }
  return grpc::StatusCode::OK;
}

// A map's creation or deletion waiting on the store holds up that map only: calls on the
// others go on, and its ID stays taken until the write is done.
TEST(RegistryConcurrency, AStoreWriteForOneMapDoesNotHoldUpTheOthers) {
  GatedRegistry gated("slow");
  GatedStore& store = gated.store;
  MapRegistry& registry = gated.registry;
  (void)registry.Create("other", SmallConfig(), RandomGrid(1));
  auto calls_on_other = [&] {
    std::mt19937 rng(3);
    (void)registry.Update(registry.Find("other"), RandomPatch(rng), std::nullopt);
    return registry.List("", 10).size();
  };
  // Runs `operation` with its store write held at the gate and the calls on "other" beside
  // it; nothing (a failure recorded, the gate opened) if those calls waited for the write.
  struct HeldWrite {
    std::future<void> operation;
    std::future<std::size_t> others;
  };
  auto hold_write = [&](std::function<void()> operation,
                        const std::string& what) -> std::optional<HeldWrite> {
    store.Close();
    HeldWrite held{std::async(std::launch::async, std::move(operation)), {}};
    store.AwaitWriter();
    held.others = std::async(std::launch::async, calls_on_other);
    if (held.others.wait_for(std::chrono::seconds(20)) != std::future_status::ready) {
      ADD_FAILURE() << "calls on another map waited for " << what << "'s store write";
      store.Open();
      return std::nullopt;
    }
    return held;
  };

  auto creation = hold_write([&] { (void)registry.Create("slow", SmallConfig(), RandomGrid(2)); },
                             "a creation");
  if (!creation) return;
  EXPECT_EQ(CodeOf([&] { (void)registry.Create("slow", SmallConfig(), RandomGrid(4)); }),
            grpc::StatusCode::ALREADY_EXISTS);
  EXPECT_EQ(CodeOf([&] { (void)registry.Find("slow"); }), grpc::StatusCode::NOT_FOUND);
  store.Open();
  creation->operation.get();
  EXPECT_EQ(creation->others.get(), 1U);  // "other" only: "slow" was not served yet
  EXPECT_EQ(registry.Find("slow")->id(), "slow");

  auto deletion = hold_write([&] { registry.Delete("slow"); }, "a deletion");
  if (!deletion) return;
  EXPECT_EQ(CodeOf([&] { (void)registry.Create("slow", SmallConfig(), RandomGrid(5)); }),
            grpc::StatusCode::ALREADY_EXISTS);
  store.Open();
  deletion->operation.get();
  EXPECT_EQ(deletion->others.get(), 2U);
  EXPECT_EQ(CodeOf([&] { (void)registry.Find("slow"); }), grpc::StatusCode::NOT_FOUND);
  EXPECT_EQ(CodeOf([&] { registry.Delete("slow"); }), grpc::StatusCode::NOT_FOUND);
}

// An update waiting on the store holds up only the map's other writers: its version, snapshot
// and cells are read meanwhile (the compute thread takes the same lock).
TEST(RegistryConcurrency, AnUpdateWaitingOnTheStoreHoldsUpNoReaderOfItsMap) {
  GatedRegistry gated("slow");
  GatedStore& store = gated.store;
  MapRegistry& registry = gated.registry;
  const auto entry = registry.Create("slow", SmallConfig(), RandomGrid(2));
  store.Close();
  std::mt19937 rng(5);
  auto update = std::async(std::launch::async,
                           [&] { return registry.Update(entry, RandomPatch(rng), std::nullopt); });
  store.AwaitWriter();
  auto reads = std::async(std::launch::async, [&] {
    (void)entry->Snapshot();
    (void)entry->LatestCells(CellRect{0, 0, 2, 2});
    return entry->version();
  });
  const bool waited = reads.wait_for(std::chrono::seconds(20)) != std::future_status::ready;
  store.Open();
  EXPECT_FALSE(waited) << "reading the map waited for its update's store write";
  EXPECT_EQ(reads.get(), 0U);  // the update is not visible before it is stored
  EXPECT_EQ(update.get(), 1U);
  EXPECT_EQ(entry->version(), 1U);
}

// A failed store write gives the ID and its place under the limits back.
TEST(RegistryConcurrency, AFailedCreationLeavesTheIdFree) {
  ServerLimits limits;
  limits.max_maps = 1;
  GatedRegistry gated("unlucky", limits);
  GatedStore& store = gated.store;
  MapRegistry& registry = gated.registry;
  store.FailNextWrite();
  EXPECT_EQ(CodeOf([&] { (void)registry.Create("unlucky", SmallConfig(), RandomGrid(1)); }),
            grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_EQ(registry.size(), 0U);
  EXPECT_EQ(registry.Create("unlucky", SmallConfig(), RandomGrid(1))->id(), "unlucky");
}

// A compaction that fails is tried again further and further apart, not with every update
// (each try rewrites the whole grid under the store's lock), and once it succeeds the updates
// count towards the next one as before.
TEST(RegistryConcurrency, FailedCompactionsBackOff) {
  GatedRegistry gated("full");
  GatedStore& store = gated.store;
  MapRegistry& registry = gated.registry;
  const auto entry = registry.Create("full", SmallConfig(), RandomGrid(1));
  store.FailCompactions(true);
  std::mt19937 rng(9);
  constexpr int kUpdates = 600;  // past the count that compacts (256) by far
  for (int i = 0; i < kUpdates; ++i) (void)registry.Update(entry, RandomPatch(rng), std::nullopt);
  const int failed = store.compactions_tried();
  EXPECT_GE(failed, 4);
  EXPECT_LE(failed, 16) << "a failing compaction was retried with (nearly) every update";
  store.FailCompactions(false);
  for (int i = 0; i < 300; ++i) (void)registry.Update(entry, RandomPatch(rng), std::nullopt);
  EXPECT_GE(store.compactions_tried(), failed + 1);
  EXPECT_LE(store.compactions_tried(), failed + 3);
}

// A cancelled call whose job waits behind a long task returns at once; its job never runs.
TEST(ComputeScheduler, ACancelledJobStillQueuedIsAbandonedAtOnce) {
  ComputeScheduler scheduler(1);
  std::promise<void> release;
  std::shared_future<void> released = release.get_future().share();
  std::promise<void> started;
  scheduler.Post([released, &started] {
    started.set_value();
    released.wait();
  });
  started.get_future().wait();  // the compute thread holds it: the queue is empty
  std::atomic<bool> cancel{false};
  std::atomic<bool> ran{false};
  auto call = std::async(std::launch::async, [&] {
    return CodeOf([&] {
      (void)scheduler.Run<int>(
          [&](const std::atomic<bool>&) {
            ran = true;
            return 1;
          },
          [&] { return cancel.load(); });
    });
  });
  cancel = true;
  const bool returned = call.wait_for(std::chrono::seconds(20)) == std::future_status::ready;
  // Still in the queue, behind the blocked task, but not waiting for the compute thread.
  const std::size_t queued = scheduler.queued();
  release.set_value();
  EXPECT_TRUE(returned) << "the cancelled call waited for the task ahead of it";
  EXPECT_EQ(queued, 0U);
  EXPECT_THROW(call.get(), TaskCancelled);
  // The queue goes on, and the abandoned job is skipped.
  EXPECT_EQ(scheduler.Run<int>([](const std::atomic<bool>&) { return 7; }, {}), 7);
  EXPECT_FALSE(ran.load());
}

// Lanes take turns, one task each, and each keeps its own order: a client that queued many
// jobs delays its own, not another client's or the maps' refreshes; PostFirst goes ahead of all.
TEST(ComputeScheduler, LanesTakeTurns) {
  ComputeScheduler scheduler(1);
  ComputeThreadHold hold(scheduler);  // everything below queues behind it
  std::vector<std::string> order;     // written on the compute thread only
  auto note = [&order](std::string what) { return [&order, what] { order.push_back(what); }; };
  for (int i = 0; i < 4; ++i) scheduler.Post(note("busy " + std::to_string(i)), "busy client");
  scheduler.Post(note("refresh"));
  scheduler.Post(note("other"), "other client");
  scheduler.Post(note("busy 4"), "busy client");
  scheduler.PostFirst(note("first"));
  hold.Release();
  // Queued last in the busy lane, so it runs last: once it returns, `order` is complete.
  (void)scheduler.Run<int>([](const std::atomic<bool>&) { return 0; }, {}, "busy client");
  const std::vector<std::string> expected = {"first",  "busy 0", "refresh", "other",
                                             "busy 1", "busy 2", "busy 3",  "busy 4"};
  EXPECT_EQ(order, expected);
}

TEST(ComputeScheduler, ATaskThatThrowsDoesNotStopTheThread) {
  ComputeScheduler scheduler(1);
  scheduler.Post([] { throw std::runtime_error("boom"); });
  const int value = scheduler.Run<int>([](const std::atomic<bool>&) { return 42; }, {});
  EXPECT_EQ(value, 42);
}

}  // namespace
}  // namespace fcmi::server
