#include <cmath>

#include "common.hpp"
#include "fcmi/field_of_view.hpp"
#include "fcmi/oracle.hpp"

namespace fcmi::server {

grpc::Status EvaluatePoses(ServiceContext& service, grpc::ServerContext& context,
                           const v1::EvaluatePosesRequest& request,
                           v1::EvaluatePosesResponse* reply) {
  return Guarded([&] {
    ValidateMapId(request.map_id());
    RequirePoseCount(request.poses_size(), service.limits, "poses");
    const auto entry = service.registry.Find(request.map_id());
    const MapConfig& config = entry->config();
    const double fov = ToFieldOfViewAngle(request.fov(), config, "fov");
    // The bound counts every ray at its longest, so a request within it takes at most about
    // max_pose_work times 30 ns of one core (70 ns where every cell holds its own value, as
    // each crossing then computes its rate: see below).
    RequireTraceWork(static_cast<std::uint64_t>(request.poses_size()),
                     FieldOfViewWindow(config.params.beams, fov).count, config.geometry,
                     service.limits, "poses per request");
    for (int i = 0; i < request.poses_size(); ++i) {
      const v1::Pose& p = request.poses(i);
      Require(std::isfinite(p.x()) && std::isfinite(p.y()) &&
                  (!p.has_heading() || std::isfinite(p.heading())),
              grpc::StatusCode::INVALID_ARGUMENT, "poses[" + std::to_string(i) + "] is not finite");
      Require(fov >= kFullCircle || p.has_heading(), grpc::StatusCode::INVALID_ARGUMENT,
              "poses[" + std::to_string(i) + "] needs a heading with a limited field of view");
    }
    const auto snapshot = AwaitSnapshot(service, *entry, context);
    // Rates computed as the rays cross their cells, not a table of the whole map's: many such
    // calls at once on a large map would each hold 24 bytes per cell.
    const auto oracle = PoseEvaluator::OverBorrowedGrid(snapshot->grid, config.params);
    reply->set_version(snapshot->version);
    for (int i = 0; i < request.poses_size(); ++i) {
      // Each pose is an exact evaluation on this thread: a deadline, a shutdown and a deleted
      // map stop them too.
      ThrowIfEnded(context);
      ThrowIfStopping(service);
      ThrowIfDeleted(*entry);
      const v1::Pose& p = request.poses(i);
      reply->add_mi(oracle.EvaluateWorld({p.x(), p.y()}, p.has_heading() ? p.heading() : 0.0, fov));
    }
  });
}

}  // namespace fcmi::server
