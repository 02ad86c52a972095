#include "map_registry.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <new>

#include "fcmi/number_text.hpp"
#include "store.hpp"

namespace fcmi::server {

namespace {
using grpc::StatusCode;

std::string SecondsText(std::chrono::milliseconds wait) {
  return NumberText(static_cast<double>(wait.count()) / 1000.0);
}

[[noreturn]] void FailOutOfMemory() {
  Fail(StatusCode::RESOURCE_EXHAUSTED,
       "the server ran out of memory recording this; nothing was changed; retry later");
}

// Runs a store operation; its failure refuses the request, and nothing is applied. A full disk
// is a resource the operator can give back; a read-only or failing one makes the service
// unavailable for writes until it is fixed.
template <typename Operation>
void Stored(Operation&& operation) {
  try {
    operation();
  } catch (const StoreError& e) {
    switch (e.failure()) {
      case StoreFailure::kFull:
        Fail(StatusCode::RESOURCE_EXHAUSTED,
             std::string("the data directory is full; nothing was changed; free space there "
                         "and retry: ") +
                 e.what());
      case StoreFailure::kReadOnly:
        Fail(StatusCode::UNAVAILABLE,
             std::string("the data directory is read-only; nothing was changed; reads are "
                         "still served: ") +
                 e.what());
      case StoreFailure::kTooLarge:
        Fail(StatusCode::RESOURCE_EXHAUSTED,
             std::string("the record is larger than the store takes (SQLite's limit of about "
                         "1 GB); nothing was changed; use a smaller map or update: ") +
                 e.what());
      case StoreFailure::kOutOfMemory:
        FailOutOfMemory();
      case StoreFailure::kOther:
        break;
    }
    Fail(StatusCode::UNAVAILABLE, std::string("the store could not record this: ") + e.what());
  } catch (const std::bad_alloc&) {
    // The store allocates only before it writes.
    FailOutOfMemory();
  } catch (const std::exception& e) {
    Fail(StatusCode::UNAVAILABLE, std::string("the store could not record this: ") + e.what());
  }
}

// Updates between compactions of a map's stored snapshot, or updates holding this many times
// the grid's size, whichever comes first.
constexpr std::uint64_t kCompactEvery = 256;
constexpr std::uint64_t kCompactAtGridSizes = 2;

// The size of an update in the log, roughly: 4 bytes per value, a patch's or cell's place.
std::uint64_t LoggedBytes(const MapUpdate& update) {
  std::uint64_t bytes = update.cells.size() * 12;
  for (const CellPatch& patch : update.patches) bytes += patch.values.size() * 4 + 16;
  return bytes;
}
}  // namespace

std::shared_ptr<const MapSnapshot> MapEntry::Snapshot() const {
  const std::scoped_lock lock(mutex_);
  return snapshot_;
}

std::shared_ptr<const MapSnapshot> MapEntry::WaitNewer(std::optional<std::uint64_t> after,
                                                       std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  auto ready = [&] { return deleted_ || (snapshot_ && (!after || snapshot_->version > *after)); };
  changed_.wait_for(lock, timeout, ready);
  if (deleted_ || !ready()) return nullptr;
  return snapshot_;
}

std::uint64_t MapEntry::version() const {
  const std::scoped_lock lock(mutex_);
  return version_;
}

bool MapEntry::deleted() const { return deleted_.load(); }

std::string MapEntry::failure() const {
  const std::scoped_lock lock(mutex_);
  // An accepted update advances version_ and queues a retry: the old failure says nothing of
  // that, and readers waiting for it must not end on it.
  return failed_version_ == version_ ? failure_ : std::string();
}

std::pair<std::vector<float>, std::uint64_t> MapEntry::LatestCells(const CellRect& region) const {
  const std::scoped_lock lock(mutex_);
  Require(!deleted_, StatusCode::NOT_FOUND, "map " + id_ + " was deleted");
  return {Crop(latest_.cells(), latest_.width(), region), version_};
}

std::unique_ptr<StreamRegistration> MapEntry::OpenStream(std::function<void()> cancel) {
  const std::scoped_lock lock(streams_mutex_);
  const std::uint64_t key = next_stream_++;
  streams_.emplace(key, std::move(cancel));
  return std::make_unique<StreamRegistration>(*this, key);
}

void MapEntry::CancelStreams() {
  // Under the lock, so that no call can end (and its context go) while it is cancelled.
  const std::scoped_lock lock(streams_mutex_);
  for (const auto& [key, cancel] : streams_) cancel();
}

StreamRegistration::~StreamRegistration() {
  const std::scoped_lock lock(entry_->streams_mutex_);
  entry_->streams_.erase(key_);
}

MapRegistry::MapRegistry(const ServerLimits& limits, ComputeScheduler& scheduler, Store* store)
    : limits_(limits), scheduler_(scheduler), store_(store) {}

void MapRegistry::RequireRoomLocked(const std::string& id, std::uint64_t cells) const {
  Require(!maps_.contains(id) && !creating_.contains(id), StatusCode::ALREADY_EXISTS,
          "map " + id + " already exists");
  Require(maps_.size() + creating_.size() < limits_.max_maps, StatusCode::RESOURCE_EXHAUSTED,
          "the server already holds the limit of " + std::to_string(limits_.max_maps) + " maps");
  Require(total_cells_ + cells <= limits_.max_total_cells, StatusCode::RESOURCE_EXHAUSTED,
          "map " + id + " would take the server past its budget of " +
              std::to_string(limits_.max_total_cells) + " cells");
}

void MapRegistry::RequireRoomFor(const std::string& id, const MapConfig& config) const {
  const std::scoped_lock lock(mutex_);
  RequireRoomLocked(id, config.geometry.CellCount());
}

std::shared_ptr<MapEntry> MapRegistry::Create(const std::string& id, const MapConfig& config,
                                              OccupancyGrid grid) {
  const std::uint64_t cells = config.geometry.CellCount();
  {
    const std::scoped_lock lock(mutex_);
    RequireRoomLocked(id, cells);
    creating_.insert(id);
    total_cells_ += cells;
  }
  // The ID and its cells are reserved, so the store write runs without the registry's lock:
  // writing a large map must not hold up the calls on every other map. The entry and its node
  // in the list of maps are made first, so that nothing can fail between a stored map and its
  // being served.
  std::shared_ptr<MapEntry> entry;
  decltype(maps_)::node_type served;
  try {
    entry = std::make_shared<MapEntry>(id, config, std::move(grid));
    decltype(maps_) one;
    one.emplace(id, entry);
    served = one.extract(one.begin());
    // Not yet published: no other thread can see the entry's grid.
    if (store_ != nullptr) Stored([&] { store_->PutMap(id, config, entry->latest_, 0); });
  } catch (...) {
    const std::scoped_lock lock(mutex_);
    creating_.erase(id);
    total_cells_ -= cells;
    throw;
  }
  {
    const std::scoped_lock lock(mutex_);
    creating_.erase(id);
    maps_.insert(std::move(served));  // a node handle: no allocation
  }
  ScheduleRefresh(entry);
  return entry;
}

void MapRegistry::Restore(const std::string& id, const MapConfig& config, OccupancyGrid grid,
                          std::uint64_t version, std::uint64_t snapshot_version) {
  auto entry = std::make_shared<MapEntry>(id, config, std::move(grid));
  entry->version_ = version;
  entry->compacted_version_ = snapshot_version;
  const GridGeometry& g = config.geometry;
  std::string past;  // the limit the map is past, if any
  {
    const std::scoped_lock lock(mutex_);
    if (g.CellCount() > limits_.max_cells_per_map) {
      past = "--max-cells-per-map " + std::to_string(limits_.max_cells_per_map);
    } else if (static_cast<std::uint64_t>(std::max(g.width, g.height)) > limits_.MaxSide()) {
      past = "the side of " + std::to_string(limits_.MaxSide()) +
             " cells that --max-message-bytes " + std::to_string(limits_.max_message_bytes) +
             " allows";
    } else if (total_cells_ + g.CellCount() > limits_.max_total_cells) {
      past = "--max-total-cells " + std::to_string(limits_.max_total_cells);
    } else if (maps_.size() >= limits_.max_maps) {
      past = "--max-maps " + std::to_string(limits_.max_maps);
    }
    maps_.emplace(id, entry);
    total_cells_ += g.CellCount();
  }
  // Kept maps are served whatever the limits are now: refusing one would hide data the store
  // holds. The operator hears of it, and requests that cannot be answered say why.
  if (!past.empty()) {
    spdlog::warn(
        "map {} ({} x {} cells) is past {}; it is served, and what it can no longer "
        "answer is refused with the reason",
        id, g.width, g.height, past);
  }
  ScheduleRefresh(entry);
}

std::shared_ptr<MapEntry> MapRegistry::Find(const std::string& id) const {
  const std::scoped_lock lock(mutex_);
  const auto it = maps_.find(id);
  Require(it != maps_.end(), StatusCode::NOT_FOUND, "no map " + id);
  return it->second;
}

void MapRegistry::Delete(const std::string& id) {
  const std::shared_ptr<MapEntry> entry = Find(id);
  {
    const std::scoped_lock compaction_lock(entry->compaction_mutex_);
    // Under the map's write lock an update is either stored before the deletion (and deleted
    // with the map) or refused after it: none may land in the store for a map that is gone.
    // Neither the registry's lock nor the map's is held across the store write, so it holds up
    // only this map's writers, not its readers or the compute thread.
    const std::scoped_lock write_lock(entry->write_mutex_);
    {
      const std::scoped_lock entry_lock(entry->mutex_);
      Require(!entry->deleted_, StatusCode::NOT_FOUND, "no map " + id);
    }
    if (store_ != nullptr) Stored([&] { store_->DeleteMap(id); });
    const std::scoped_lock entry_lock(entry->mutex_);
    entry->deleted_ = true;
    // What the map holds goes now, whoever still holds the entry: a call's own snapshot is all
    // that stays until the call ends.
    entry->snapshot_.reset();
    entry->latest_ = OccupancyGrid();
    entry->pending_.clear();
    entry->pending_.shrink_to_fit();
  }
  // The map state is the compute thread's: a task there, ahead of those queued, drops it once
  // the task running now (perhaps this map's refresh, which stops at its next check) is done.
  scheduler_.PostFirst([entry] { entry->state_.reset(); });
  timer_.Post(DeadlineTimer::Clock::now() + limits_.stuck_stream_grace,
              [entry] { entry->CancelStreams(); });
  {
    // Until here the ID stays taken, so a new map of it cannot start before the old is gone.
    const std::scoped_lock lock(mutex_);
    const auto it = maps_.find(id);
    if (it != maps_.end() && it->second == entry) {
      maps_.erase(it);
      total_cells_ -= entry->config().geometry.CellCount();
    }
  }
  entry->changed_.notify_all();
}

std::vector<std::shared_ptr<MapEntry>> MapRegistry::List(
    const std::string& after, std::size_t limit,
    const std::function<bool(const std::string&)>& visible) const {
  const std::scoped_lock lock(mutex_);
  std::vector<std::shared_ptr<MapEntry>> out;
  for (auto it = maps_.upper_bound(after); it != maps_.end() && out.size() < limit; ++it) {
    if (!visible || visible(it->first)) out.push_back(it->second);
  }
  return out;
}

std::size_t MapRegistry::size() const {
  const std::scoped_lock lock(mutex_);
  return maps_.size();
}

std::uint64_t MapRegistry::Update(const std::shared_ptr<MapEntry>& entry_ptr, MapUpdate update,
                                  std::optional<std::uint64_t> expected_version) {
  MapEntry& entry = *entry_ptr;
  std::uint64_t version = 0;
  std::optional<std::pair<OccupancyGrid, std::uint64_t>> compaction;  // the grid and its version
  {
    // The map's writers take turns; its readers and the compute thread wait only for the
    // brief checks and the change in memory, never for the store (which may be busy writing
    // another map).
    const std::scoped_lock write_lock(entry.write_mutex_);
    {
      const std::scoped_lock lock(entry.mutex_);
      Require(!entry.deleted_, StatusCode::NOT_FOUND, "no map " + entry.id());
      Require(!expected_version || *expected_version == entry.version_,
              StatusCode::FAILED_PRECONDITION,
              "expected_version " + std::to_string(expected_version.value_or(0)) +
                  " does not match map " + entry.id() + " at version " +
                  std::to_string(entry.version_));
      version = entry.version_ + 1;
    }
    // Durable before it is visible: a crash after this line replays it.
    if (store_ != nullptr) Stored([&] { store_->AppendUpdate(entry.id(), version, update); });
    const std::scoped_lock lock(entry.mutex_);
    // From here on the update is stored: nothing may fail the call, or a client would retry
    // an update that was made. What needs memory falls back to what needs none.
    ApplyUpdate(update, entry.latest_);
    entry.version_ = version;
    entry.logged_bytes_ += LoggedBytes(update);
    QueueForRefresh(entry, std::move(update));
    const std::uint64_t grid_bytes = entry.config().geometry.CellCount() * 4;
    if (store_ != nullptr && !entry.compacting_ && version >= entry.compaction_not_before_ &&
        (version >= entry.compacted_version_ + kCompactEvery ||
         entry.logged_bytes_ >= kCompactAtGridSizes * grid_bytes)) {
      try {
        compaction.emplace(entry.latest_, version);
        entry.compacting_ = true;
        entry.bytes_compacting_ = entry.logged_bytes_;
      } catch (const std::bad_alloc&) {
        spdlog::warn("map {}: compaction deferred: no memory for a copy of the grid", entry.id());
      }
    }
  }
  ScheduleRefresh(entry_ptr);
  // Written without the map's lock: its readers, its listing and the compute thread's checks
  // do not wait for a whole grid to reach the disk.
  if (compaction) CompactStored(entry, compaction->first, compaction->second);
  return version;
}

void MapRegistry::QueueForRefresh(MapEntry& entry, MapUpdate update) {
  if (entry.pending_whole_) return;  // latest_ holds it already
  std::uint64_t cells = update.cells.size();
  for (const CellPatch& patch : update.patches) cells += patch.values.size();
  entry.pending_cells_ += cells;
  if (entry.pending_cells_ <= entry.config().geometry.CellCount()) {
    try {
      entry.pending_.push_back(std::move(update));
      return;
    } catch (const std::bad_alloc&) {
      // The whole grid, which latest_ holds already, needs no memory to queue.
    }
  }
  entry.pending_.clear();
  entry.pending_.shrink_to_fit();
  entry.pending_whole_ = true;
}

void MapRegistry::CompactStored(MapEntry& entry, const OccupancyGrid& grid, std::uint64_t version) {
  // Deletion waits for this lock, so no compaction can land after the map's rows are gone and
  // overwrite a new map of the same ID.
  const std::scoped_lock compaction_lock(entry.compaction_mutex_);
  bool done = false;
  if (!entry.deleted()) {
    // The update is already recorded: a failed compaction only leaves a longer log to replay,
    // and is tried again with a later update.
    try {
      store_->Compact(entry.id(), grid, version);
      done = true;
    } catch (const std::exception& e) {
      spdlog::warn("map {}: compaction deferred: {}", entry.id(), e.what());
    }
  }
  const std::scoped_lock lock(entry.mutex_);
  entry.compacting_ = false;
  if (done) {
    entry.compacted_version_ = std::max(entry.compacted_version_, version);
    // Updates logged while it was written still count.
    entry.logged_bytes_ -= std::min(entry.logged_bytes_, entry.bytes_compacting_);
    entry.compaction_backoff_ = 1;
  } else {
    // From the map's version now: updates go on while a large grid fails to be written.
    entry.compaction_not_before_ = entry.version_ + entry.compaction_backoff_;
    entry.compaction_backoff_ = std::min(2 * entry.compaction_backoff_, kCompactEvery);
  }
}

void MapRegistry::ScheduleRefresh(const std::shared_ptr<MapEntry>& entry) {
  {
    const std::scoped_lock lock(entry->mutex_);
    if (entry->refresh_queued_) return;
    entry->refresh_queued_ = true;
  }
  try {
    scheduler_.Post([this, entry] { Refresh(entry); });
  } catch (const std::exception& e) {
    // Not queued after all (memory ran short): a retry or the next update queues it.
    {
      const std::scoped_lock lock(entry->mutex_);
      entry->refresh_queued_ = false;
    }
    spdlog::warn(
        "map {}: refresh not scheduled ({}); it is tried again in {} s, or at the map's "
        "next update",
        entry->id(), e.what(), SecondsText(limits_.first_surface_retry));
    SetRetry(entry, limits_.first_surface_retry);
  }
}

void MapRegistry::SetRetry(const std::shared_ptr<MapEntry>& entry, std::chrono::milliseconds wait) {
  std::uint64_t generation = 0;
  {
    const std::scoped_lock lock(entry->mutex_);
    generation = ++entry->retry_generation_;
  }
  try {
    timer_.Post(DeadlineTimer::Clock::now() + wait,
                [this, weak = std::weak_ptr<MapEntry>(entry), generation] {
                  if (const std::shared_ptr<MapEntry> entry = weak.lock()) {
                    Retry(entry, generation);
                  }
                });
  } catch (const std::exception& e) {
    spdlog::warn("map {}: no retry of its surface set ({}); the next update tries again",
                 entry->id(), e.what());
  }
}

void MapRegistry::Retry(const std::shared_ptr<MapEntry>& entry, std::uint64_t generation) {
  {
    const std::scoped_lock lock(entry->mutex_);
    // Superseded, gone, queued already, or current: an update since may have done it.
    if (generation != entry->retry_generation_ || entry->deleted_ || entry->refresh_queued_ ||
        (entry->snapshot_ && entry->snapshot_->version == entry->version_)) {
      return;
    }
  }
  ScheduleRefresh(entry);
}

void MapRegistry::StopTimer() { timer_.Stop(); }

void MapRegistry::Refresh(const std::shared_ptr<MapEntry>& entry_ptr) {
  MapEntry& entry = *entry_ptr;
  std::vector<MapUpdate> pending;
  std::uint64_t version = 0;
  std::optional<OccupancyGrid> initial;
  // Everything in one try, the copies taken under the lock included: those can run out of
  // memory too, and the callers waiting for this surface must hear of it.
  try {
    {
      const std::scoped_lock lock(entry.mutex_);
      entry.refresh_queued_ = false;
      if (entry.deleted_) return;
      version = entry.version_;
      pending.swap(entry.pending_);
      if (entry.pending_whole_) {
        const GridGeometry& g = entry.config().geometry;
        MapUpdate whole;
        whole.patches.push_back({0,
                                 0,
                                 g.width,
                                 g.height,
                                 {entry.latest_.cells().begin(), entry.latest_.cells().end()}});
        pending = {std::move(whole)};
      }
      entry.pending_cells_ = 0;
      entry.pending_whole_ = false;
      if (!entry.state_) initial = entry.latest_;
    }
    MapStateOptions options;
    options.pool = &scheduler_.pool();
    options.max_kept_layout_bytes = limits_.max_kept_layout_bytes;
    // A shutdown does not wait for a long pass (the surface is recomputed at the next start),
    // nor does a deleted map keep the compute thread from the others.
    options.progress = [this, &entry](double /*done*/) {
      if (scheduler_.stopping() || entry.deleted()) throw TaskCancelled();
    };
    if (initial) {
      entry.state_ =
          std::make_unique<MapState>(std::move(*initial), entry.config().params, options);
    } else {
      for (const MapUpdate& update : pending) entry.state_->Submit(update);
      entry.state_->Refresh();
    }
    auto snapshot = std::make_shared<MapSnapshot>(
        MapSnapshot{version, entry.state_->grid(), ToFloatSurface(entry.state_->surface())});
    const std::scoped_lock lock(entry.mutex_);
    // Deleted while the snapshot was made: what the deletion freed stays freed.
    if (entry.deleted_) throw TaskCancelled();
    entry.snapshot_ = std::move(snapshot);
    entry.failure_.clear();
    entry.retry_wait_ = std::chrono::milliseconds(0);
  } catch (const TaskCancelled&) {
    entry.state_.reset();
    return;
  } catch (const std::exception& e) {
    const bool out_of_memory = dynamic_cast<const std::bad_alloc*>(&e) != nullptr;
    RecordFailure(entry_ptr, version, out_of_memory ? "the server ran out of memory" : e.what(),
                  out_of_memory);
    return;
  }
  entry.changed_.notify_all();
}

void MapRegistry::RecordFailure(const std::shared_ptr<MapEntry>& entry_ptr, std::uint64_t version,
                                const std::string& reason, bool out_of_memory) {
  MapEntry& entry = *entry_ptr;
  // One map's failure must not take the others down; its next update starts it afresh.
  entry.state_.reset();
  std::chrono::milliseconds wait{};
  std::string failure;
  {
    const std::scoped_lock lock(entry.mutex_);
    entry.failure_ = "the surface of map " + entry.id() + " at version " + std::to_string(version) +
                     " could not be computed: " + reason;
    if (out_of_memory) {
      const auto longest =
          std::max(limits_.first_surface_retry, ServerLimits::kLongestSurfaceRetry);
      wait = entry.retry_wait_.count() == 0 ? limits_.first_surface_retry
                                            : std::min(2 * entry.retry_wait_, longest);
      entry.retry_wait_ = wait;
      entry.failure_ += "; it is tried again " + SecondsText(wait) +
                        " s after this failure, or at the map's next update";
    }
    entry.failed_version_ = version;
    failure = entry.failure_;
  }
  spdlog::error("{}", failure);
  entry.changed_.notify_all();
  if (out_of_memory) SetRetry(entry_ptr, wait);
}

}  // namespace fcmi::server
