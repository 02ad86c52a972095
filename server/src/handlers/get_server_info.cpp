#include "common.hpp"

namespace fcmi::server {

grpc::Status GetServerInfo(ServiceContext& service, v1::ServerInfo* reply) {
  return Guarded([&] {
    reply->set_version(FCMI_VERSION);
    reply->set_compute_threads(static_cast<std::uint32_t>(service.scheduler.threads()));
    const ServerLimits& from = service.limits;
    v1::ServerLimits& to = *reply->mutable_limits();
    to.set_max_message_bytes(from.max_message_bytes);
    to.set_message_overhead_bytes(static_cast<std::uint32_t>(ServerLimits::kReplyOverheadBytes));
    to.set_max_map_side(from.MaxSide());
    to.set_max_cells_per_map(from.max_cells_per_map);
    to.set_max_total_cells(from.max_total_cells);
    to.set_max_maps(from.max_maps);
    to.set_max_beams(from.max_beams);
    to.set_max_patch_cells(from.max_patch_cells);
    to.set_max_patches_per_update(from.max_patches_per_update);
    to.set_max_viewpoints(from.max_viewpoints);
    to.set_max_poses(from.max_poses);
    to.set_max_pose_work(from.max_pose_work);
    to.set_max_selection_work(from.max_selection_work);
    to.set_max_calls(from.max_calls);
    to.set_max_calls_per_client(from.max_calls_per_client);
  });
}

}  // namespace fcmi::server
