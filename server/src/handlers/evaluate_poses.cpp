#include <cmath>

#include "common.hpp"
#include "fcmi/field_of_view.hpp"
#include "fcmi/oracle.hpp"

namespace fcmi::server {

namespace {

// Refused up front, with a way out: the bound counts every ray at its longest, so a request
// within it takes at most about max_pose_work times 30 ns of one core.
void RequirePoseWork(int poses, int beams_in_view, const GridGeometry& geometry,
                     const ServerLimits& limits) {
  const std::uint64_t ray_cells = static_cast<std::uint64_t>(geometry.width) + geometry.height;
  const std::uint64_t work =
      static_cast<std::uint64_t>(poses) * static_cast<std::uint64_t>(beams_in_view) * ray_cells;
  Require(work <= limits.max_pose_work, grpc::StatusCode::RESOURCE_EXHAUSTED,
          std::to_string(poses) + " poses of " + std::to_string(beams_in_view) +
              " beams each may trace up to " + std::to_string(work) +
              " cells, over this server's limit of " + std::to_string(limits.max_pose_work) +
              " (--max-pose-work): send fewer poses per request");
}

}  // namespace

grpc::Status EvaluatePoses(ServiceContext& service, grpc::ServerContext& context,
                           const v1::EvaluatePosesRequest& request,
                           v1::EvaluatePosesResponse* reply) {
  return Guarded([&] {
    ValidateMapId(request.map_id());
    RequirePoseCount(request.poses_size(), service.limits, "poses");
    const auto entry = service.registry.Find(request.map_id());
    const MapConfig& config = entry->config();
    const double fov = ToFieldOfViewAngle(request.fov(), config, "fov");
    RequirePoseWork(request.poses_size(), FieldOfViewWindow(config.params.beams, fov).count,
                    config.geometry, service.limits);
    for (int i = 0; i < request.poses_size(); ++i) {
      const v1::Pose& p = request.poses(i);
      Require(std::isfinite(p.x()) && std::isfinite(p.y()) &&
                  (!p.has_heading() || std::isfinite(p.heading())),
              grpc::StatusCode::INVALID_ARGUMENT, "poses[" + std::to_string(i) + "] is not finite");
      Require(fov >= kFullCircle || p.has_heading(), grpc::StatusCode::INVALID_ARGUMENT,
              "poses[" + std::to_string(i) + "] needs a heading with a limited field of view");
    }
    const auto snapshot = AwaitSnapshot(service, *entry, context);
    const PoseEvaluator oracle(snapshot->grid, config.params);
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
