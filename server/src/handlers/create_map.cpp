#include <chrono>
#include <random>

#include "common.hpp"

namespace fcmi::server {

namespace {

std::string GenerateId() {
  static thread_local std::mt19937_64 rng{std::random_device{}()};
  constexpr char kHex[] = "0123456789abcdef";
  std::string id = "map-";
  for (int i = 0; i < 12; ++i) id += kHex[rng() % 16];
  return id;
}

}  // namespace

grpc::Status CreateMap(ServiceContext& service, const v1::CreateMapRequest& request,
                       v1::MapInfo* reply) {
  return Guarded([&] {
    const std::string id = request.map_id().empty() ? GenerateId() : request.map_id();
    ValidateMapId(id);
    MapConfig config = ToConfig(request, service.limits);
    config.created_unix_ms = std::chrono::duration_cast<std::chrono::milliseconds>(
                                 std::chrono::system_clock::now().time_since_epoch())
                                 .count();
    service.registry.RequireRoomFor(id, config);
    const std::size_t cells = config.geometry.CellCount();
    std::vector<float> values = request.has_cells()
                                    ? ToOccupancy(request.cells(), cells, "cells")
                                    : std::vector<float>(cells, OccupancyGrid::kUnknown);
    auto entry =
        service.registry.Create(id, config, OccupancyGrid(config.geometry, std::move(values)));
    FillInfo(*entry, reply);
  });
}

}  // namespace fcmi::server
