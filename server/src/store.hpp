#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <stdexcept>
#include <string>

#include "convert.hpp"
#include "fcmi/grid.hpp"
#include "fcmi/map_state.hpp"

namespace fcmi::server {

// Why a store operation failed: a full or read-only data directory is the operator's to fix,
// and the client is told which; a record past SQLite's size limit will never fit.
enum class StoreFailure { kFull, kReadOnly, kTooLarge, kOutOfMemory, kOther };

class StoreError : public std::runtime_error {
 public:
  StoreError(StoreFailure failure, const std::string& what)
      : std::runtime_error(what), failure_(failure) {}
  [[nodiscard]] StoreFailure failure() const { return failure_; }

 private:
  StoreFailure failure_;
};

struct StoreOptions {
  // Open a store whose write-ahead log is damaged (see FindLogDamage) as SQLite reads it,
  // dropping the transactions after the damage, once the damaged log is copied beside it.
  // Without it such a store is refused, and nothing is changed.
  bool drop_damaged_log = false;
};

// Durable maps: metadata, a snapshot of the cells, and the updates accepted since, each
// recorded before the client hears of it. SQLite in WAL mode, one file in the data directory.
class Store {
 public:
  // Opens (creating) the store in `data_dir`. Throws std::runtime_error naming the file. A
  // store that cannot be written (a read-only directory or file) opens for reading only.
  static std::unique_ptr<Store> Open(const std::string& data_dir, const StoreOptions& options = {});
  virtual ~Store() = default;

  // True when every write will fail with StoreFailure::kReadOnly.
  [[nodiscard]] virtual bool read_only() const = 0;
  [[nodiscard]] virtual const std::string& path() const = 0;

  // The write operations throw StoreError; a failed one leaves the store as it was.

  virtual void PutMap(const std::string& id, const MapConfig& config, const OccupancyGrid& grid,
                      std::uint64_t version) = 0;
  virtual void AppendUpdate(const std::string& id, std::uint64_t version,
                            const MapUpdate& update) = 0;
  virtual void DeleteMap(const std::string& id) = 0;
  // Replaces a map's snapshot and drops the updates it includes.
  virtual void Compact(const std::string& id, const OccupancyGrid& grid, std::uint64_t version) = 0;

  // Calls visit for every stored map with its grid and version after replaying its updates,
  // and the version of the snapshot they were replayed onto.
  using Visitor =
      std::function<void(const std::string& id, const MapConfig& config, OccupancyGrid grid,
                         std::uint64_t version, std::uint64_t snapshot_version)>;
  virtual void LoadAll(const Visitor& visit) = 0;
};

}  // namespace fcmi::server
