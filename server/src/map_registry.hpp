#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include "compute_scheduler.hpp"
#include "convert.hpp"
#include "deadline_timer.hpp"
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

class MapEntry;

// A streaming call registered with its map, until destroyed (see MapEntry::OpenStream).
class StreamRegistration {
 public:
  StreamRegistration(MapEntry& entry, std::uint64_t key) : entry_(&entry), key_(key) {}
  ~StreamRegistration();
  StreamRegistration(const StreamRegistration&) = delete;
  StreamRegistration& operator=(const StreamRegistration&) = delete;

 private:
  MapEntry* entry_;
  std::uint64_t key_;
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
  // The cells of `region` at version(), row-major, copied under the lock, with that version.
  // Throws RpcError NOT_FOUND once the map is deleted.
  [[nodiscard]] std::pair<std::vector<float>, std::uint64_t> LatestCells(
      const CellRect& region) const;
  // Registers a streaming call of this map by the way to cancel it, until the registration is
  // destroyed: calls still open a while after the map's deletion are cancelled then.
  [[nodiscard]] std::unique_ptr<StreamRegistration> OpenStream(std::function<void()> cancel);
  void CancelStreams();
  // The map state behind the latest snapshot. Only tasks on the compute thread may use it.
  [[nodiscard]] const MapState* StateForCompute() const { return state_.get(); }

 private:
  friend class MapRegistry;
  friend class StreamRegistration;

  const std::string id_;
  const MapConfig config_;
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::uint64_t version_ = 0;
  std::uint64_t compacted_version_ = 0;  // of the store's snapshot, as far as known
  bool compacting_ = false;              // a compaction is being written
  // What the updates logged since the last compaction hold, roughly: a client that resends
  // its whole map with every update fills the log long before kCompactEvery updates.
  std::uint64_t logged_bytes_ = 0;
  std::uint64_t bytes_compacting_ = 0;  // of those, what the compaction being written covers
  // After failed compactions (a disk with room for updates but not for a grid) the next is
  // tried only from this version on, further off each time: else every update would rewrite
  // the grid under the store's lock, holding up every map's writes.
  std::uint64_t compaction_not_before_ = 0;
  std::uint64_t compaction_backoff_ = 1;
  std::mutex compaction_mutex_;  // held while one is, and by the deletion
  // Held by an update across its store write, and by the deletion: the map's writers take
  // turns without holding mutex_ while the store works. Taken after compaction_mutex_ and
  // before mutex_.
  std::mutex write_mutex_;
  OccupancyGrid latest_;
  std::vector<MapUpdate> pending_;
  std::uint64_t pending_cells_ = 0;
  // Set once the queued updates hold more cells than the map: they are dropped, and the next
  // refresh takes the whole latest grid as one update, so memory stays bounded while a long
  // pass runs.
  bool pending_whole_ = false;
  std::shared_ptr<const MapSnapshot> snapshot_;
  bool refresh_queued_ = false;
  // Set under mutex_, read without it by deleted(): every pose of an evaluation and every beam
  // of a pass asks.
  std::atomic<bool> deleted_{false};
  std::string failure_;
  std::uint64_t failed_version_ = 0;  // the version failure_ is about
  // How long the last failure waits before its retry: 0 after a surface was computed.
  std::chrono::milliseconds retry_wait_{0};
  // Counts the retries set: only the latest may run, so one map has one retry at a time.
  std::uint64_t retry_generation_ = 0;
  std::unique_ptr<MapState> state_;  // the compute thread's alone

  std::mutex streams_mutex_;  // not mutex_: a cancel must not wait for a store write
  std::uint64_t next_stream_ = 0;
  std::map<std::uint64_t, std::function<void()>> streams_;
};

// Maps by ID, their updates in order, and the refreshes that keep their surfaces current.
class MapRegistry {
 public:
  MapRegistry(const ServerLimits& limits, ComputeScheduler& scheduler, Store* store);

  // Throws what Create would for the ID and size (taken, too many maps or cells), so that a
  // refused creation is refused before its grid is built. Create checks again.
  void RequireRoomFor(const std::string& id, const MapConfig& config) const;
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

  // Stops the retries and the cancels of deleted maps' streams, for a shutdown: before the
  // scheduler they use is gone.
  void StopTimer();

 private:
  void RequireRoomLocked(const std::string& id, std::uint64_t cells) const;  // mutex_ held
  // Queues the map's refresh unless one is queued; where that fails (memory ran short), sets a
  // retry. Never throws: the update or map it follows is made already.
  void ScheduleRefresh(const std::shared_ptr<MapEntry>& entry);
  void Refresh(const std::shared_ptr<MapEntry>& entry_ptr);
  // Drops the entry's map state and tells the callers waiting for its surface why. Memory that
  // ran short may be back later: `out_of_memory` sets a retry, as a map that gets no updates
  // must not keep such a failure for good.
  void RecordFailure(const std::shared_ptr<MapEntry>& entry_ptr, std::uint64_t version,
                     const std::string& reason, bool out_of_memory);
  // Calls Retry after `wait`.
  void SetRetry(const std::shared_ptr<MapEntry>& entry, std::chrono::milliseconds wait);
  // Queues a refresh unless a later retry has been set, or the map is gone, has one queued, or
  // has the surface of its version.
  void Retry(const std::shared_ptr<MapEntry>& entry, std::uint64_t generation);
  // Keeps an accepted update for the next refresh; entry.mutex_ held.
  static void QueueForRefresh(MapEntry& entry, MapUpdate update);
  // Replaces the map's stored snapshot with `grid` at `version`; entry.mutex_ not held.
  void CompactStored(MapEntry& entry, const OccupancyGrid& grid, std::uint64_t version);

  ServerLimits limits_;
  ComputeScheduler& scheduler_;
  Store* store_;
  mutable std::mutex mutex_;
  std::map<std::string, std::shared_ptr<MapEntry>> maps_;
  // IDs whose creation is writing to the store: taken, but not yet served.
  std::set<std::string> creating_;
  std::uint64_t total_cells_ = 0;  // of the maps served and being created
  // Cancels a deleted map's streams still open limits_.stuck_stream_grace after the deletion.
  // A client that stops reading leaves its call blocked in a write, which no check of the
  // deletion reaches; the call would keep the map's entry (and the snapshot it sends) for as
  // long as the connection lives. Also runs the retries of failed surfaces.
  DeadlineTimer timer_;
};

}  // namespace fcmi::server
