#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "convert.hpp"
#include "fcmi/grid.hpp"
#include "fcmi/map_state.hpp"

namespace fcmi::server {

// Durable maps: metadata, a snapshot of the cells, and the updates accepted since, each
// recorded before the client hears of it. SQLite in WAL mode, one file in the data directory.
class Store {
 public:
  // Opens (creating) the store in `data_dir`. Throws std::runtime_error naming the file.
  static std::unique_ptr<Store> Open(const std::string& data_dir);
  virtual ~Store() = default;

  virtual void PutMap(const std::string& id, const MapConfig& config, const OccupancyGrid& grid,
                      std::uint64_t version) = 0;
  virtual void AppendUpdate(const std::string& id, std::uint64_t version,
                            const MapUpdate& update) = 0;
  virtual void DeleteMap(const std::string& id) = 0;
  // Replaces a map's snapshot and drops the updates it includes.
  virtual void Compact(const std::string& id, const OccupancyGrid& grid, std::uint64_t version) = 0;

  // Calls visit for every stored map with its grid and version after replaying its updates.
  using Visitor = std::function<void(const std::string& id, const MapConfig& config,
                                     OccupancyGrid grid, std::uint64_t version)>;
  virtual void LoadAll(const Visitor& visit) = 0;
};

}  // namespace fcmi::server
