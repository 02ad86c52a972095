#include "common.hpp"

namespace fcmi::server {

grpc::Status GetMap(ServiceContext& service, const v1::GetMapRequest& request,
                    v1::GetMapResponse* reply) {
  return Guarded([&] {
    ValidateMapId(request.map_id());
    const auto entry = service.registry.Find(request.map_id());
    FillInfo(*entry, reply->mutable_info());
    if (!request.include_cells()) return;
    const CellRect region =
        ToRegion(request.region(), request.has_region(), entry->config().geometry, "region");
    // Refused up front, with a way out, rather than failing in gRPC's send with its own words.
    const std::size_t cells = static_cast<std::size_t>(region.width) * region.height;
    Require(cells * sizeof(float) + ServerLimits::kReplyOverheadBytes <=
                service.limits.max_message_bytes,
            grpc::StatusCode::RESOURCE_EXHAUSTED,
            "the " + std::to_string(cells) + " cells asked for take about " +
                std::to_string(cells * sizeof(float)) + " bytes, over this server's message " +
                "limit of " + std::to_string(service.limits.max_message_bytes) +
                " bytes: ask for a smaller region");
    // Only the region is copied under the map's lock, which its updates wait for.
    const auto [region_cells, version] = entry->LatestCells(region);
    reply->mutable_info()->set_version(version);
    auto* values = reply->mutable_cells()->mutable_values();
    values->Reserve(static_cast<int>(cells));
    for (const float v : region_cells) {
      values->Add(OccupancyGrid::IsUnknown(v) ? -1.0F : v);
    }
  });
}

}  // namespace fcmi::server
