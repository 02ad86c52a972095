#include "common.hpp"

namespace fcmi::server {

grpc::Status GetMap(ServiceContext& service, const v1::GetMapRequest& request,
                    v1::GetMapResponse* reply) {
  return Guarded([&] {
    ValidateMapId(request.map_id());
    const auto entry = service.registry.Find(request.map_id());
    FillInfo(*entry, reply->mutable_info());
    if (!request.include_cells()) return;
    auto [grid, version] = entry->LatestGrid();
    reply->mutable_info()->set_version(version);
    auto* values = reply->mutable_cells()->mutable_values();
    values->Reserve(static_cast<int>(grid.cells().size()));
    for (const float v : grid.cells()) {
      values->Add(OccupancyGrid::IsUnknown(v) ? -1.0F : v);
    }
  });
}

}  // namespace fcmi::server
