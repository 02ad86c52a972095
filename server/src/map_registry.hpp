#pragma once

#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "compute_scheduler.hpp"
#include "convert.hpp"
#include "fcmi/map_state.hpp"
#include "server_options.hpp"

namespace fcmi::server {

class Store;

// What readers see of a map: grid, surface and version that belong together.
struct MapSnapshot {
  std::uint64_t version = 0;
  OccupancyGrid grid;
  Surface<float> surface;  // 360 degrees
};

// One map. Handlers append accepted updates; the compute thread folds them into the map state
// and publishes a new snapshot. `mutex` guards everything but `state`.
class MapEntry {
 public:
  MapEntry(std::string id, MapConfig config, OccupancyGrid grid)
      : id_(std::move(id)), config_(std::move(config)), latest_(std::move(grid)) {}

  [[nodiscard]] const std::string& id() const { return id_; }
  [[nodiscard]] const MapConfig& config() const { return config_; }

  // The latest published snapshot, or null before the first surface.
  [[nodiscard]] std::shared_ptr<const MapSnapshot> Snapshot() const;
  // Waits for a snapshot newer than `after` (or any, if none yet), the map's deletion, or
  // `timeout`; null if none.
  [[nodiscard]] std::shared_ptr<const MapSnapshot> WaitNewer(std::optional<std::uint64_t> after,
                                                             std::chrono::milliseconds timeout);
  [[nodiscard]] std::uint64_t version() const;
  [[nodiscard]] bool deleted() const;
  // Why the surface of the current version could not be computed (the server ran out of
  // memory, say); empty when it was, or when an update since has queued another try.
  [[nodiscard]] std::string failure() const;
  // The grid at version(), copied under the lock, with that version.
  [[nodiscard]] std::pair<OccupancyGrid, std::uint64_t> LatestGrid() const;
  // The map state behind the latest snapshot. Only tasks on the compute thread may use it.
  [[nodiscard]] const MapState* StateForCompute() const { return state_.get(); }

 private:
  friend class MapRegistry;

  const std::string id_;
  const MapConfig config_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::uint64_t version_ = 0;
  std::uint64_t compacted_version_ = 0;  // of the store's snapshot, as far as known
  OccupancyGrid latest_;
  std::vector<MapUpdate> pending_;
  std::uint64_t pending_cells_ = 0;
  // Set once the queued updates hold more cells than the map: they are dropped, and the next
  // refresh takes the whole latest grid as one update, so memory stays bounded while a long
  // pass runs.
  bool pending_whole_ = false;
  std::shared_ptr<const MapSnapshot> snapshot_;
  bool refresh_queued_ = false;
  bool deleted_ = false;
  std::string failure_;
  std::uint64_t failed_version_ = 0;  // the version failure_ is about
  std::unique_ptr<MapState> state_;   // the compute thread's alone
};

// Maps by ID, their updates in order, and the refreshes that keep their surfaces current.
class MapRegistry {
 public:
  MapRegistry(const ServerLimits& limits, ComputeScheduler& scheduler, Store* store);

  // Throws RpcError: ALREADY_EXISTS, RESOURCE_EXHAUSTED.
  std::shared_ptr<MapEntry> Create(const std::string& id, const MapConfig& config,
                                   OccupancyGrid grid);
  // Throws RpcError NOT_FOUND.
  [[nodiscard]] std::shared_ptr<MapEntry> Find(const std::string& id) const;
  void Delete(const std::string& id);
  // Up to `limit` maps with IDs after `after`, in ID order.
  // Of those `visible` admits, when set.
  [[nodiscard]] std::vector<std::shared_ptr<MapEntry>> List(
      const std::string& after, std::size_t limit,
      const std::function<bool(const std::string&)>& visible = {}) const;
  [[nodiscard]] std::size_t size() const;

  // Applies a validated update (after storing it) and returns the new version. Throws
  // RpcError FAILED_PRECONDITION when expected_version is given and differs.
  std::uint64_t Update(const std::shared_ptr<MapEntry>& entry_ptr, MapUpdate update,
                       std::optional<std::uint64_t> expected_version);

  // Restores a map and its version from the store, without storing it again; the updates after
  // the stored snapshot's version still count towards the next compaction.
  void Restore(const std::string& id, const MapConfig& config, OccupancyGrid grid,
               std::uint64_t version, std::uint64_t snapshot_version);

 private:
  void ScheduleRefresh(const std::shared_ptr<MapEntry>& entry);
  void Refresh(MapEntry& entry);
  // Keeps an accepted update for the next refresh; entry.mutex_ held.
  static void QueueForRefresh(MapEntry& entry, MapUpdate update);
  // Replaces the map's stored snapshot with its latest grid; entry.mutex_ held.
  void CompactStored(MapEntry& entry);

  ServerLimits limits_;
  ComputeScheduler& scheduler_;
  Store* store_;
  mutable std::mutex mutex_;
  std::map<std::string, std::shared_ptr<MapEntry>> maps_;
  // IDs whose creation is writing to the store: taken, but not yet served.
  std::set<std::string> creating_;
  std::uint64_t total_cells_ = 0;  // of the maps served and being created
};

}  // namespace fcmi::server
