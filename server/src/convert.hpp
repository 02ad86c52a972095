#pragma once

// Translation between the fcmi.v1 messages and the engine's types, with the validation that
// turns bad requests into statuses that name the field.

#include <grpcpp/grpcpp.h>

#include <span>
#include <string>
#include <vector>

#include "fcmi/field_of_view.hpp"
#include "fcmi/grid.hpp"
#include "fcmi/map_state.hpp"
#include "fcmi/params.hpp"
#include "fcmi/v1/fcmi.pb.h"
#include "fcmi/viewpoints.hpp"
#include "server_options.hpp"

namespace fcmi::server {

// A status to return, carried as an exception through the conversion helpers.
class RpcError : public std::exception {
 public:
  RpcError(grpc::StatusCode code, std::string message)
      : status_(code, message), message_(std::move(message)) {}
  [[nodiscard]] const grpc::Status& status() const { return status_; }
  // Its own copy: grpc::Status::error_message() returns a temporary.
  [[nodiscard]] const char* what() const noexcept override { return message_.c_str(); }

 private:
  grpc::Status status_;
  std::string message_;
};

[[noreturn]] void Fail(grpc::StatusCode code, const std::string& message);
inline void Require(bool condition, grpc::StatusCode code, const std::string& message) {
  if (!condition) Fail(code, message);
}

// A map's fixed settings, with the defaults filled in.
struct MapConfig {
  GridGeometry geometry;
  MiParams params;
  double fov = kFullCircle;
  std::int64_t created_unix_ms = 0;
};

// INVALID_ARGUMENT unless the ID is 1-64 characters of [A-Za-z0-9._-], not starting with '.'
// or '-'.
// `field` names the ID in errors: map IDs are also page tokens.
void ValidateMapId(const std::string& id, const std::string& field = "map_id");

[[nodiscard]] GridGeometry ToGeometry(const v1::GridGeometry& g, const ServerLimits& limits);
[[nodiscard]] MapConfig ToConfig(const v1::CreateMapRequest& request, const ServerLimits& limits);
void FillSettings(const MapConfig& config, v1::MapSettings* settings);
void FillGeometry(const GridGeometry& geometry, v1::GridGeometry* out);

// `count` occupancy values (kUnknown for unknown) from any encoding; `field` names the
// message field in errors.
[[nodiscard]] std::vector<float> ToOccupancy(const v1::CellValues& cells, std::size_t count,
                                             const std::string& field);

// An update in the engine's terms; INVALID_ARGUMENT for anything outside the map or malformed,
// RESOURCE_EXHAUSTED for a patch above the limit.
[[nodiscard]] MapUpdate ToUpdate(const v1::UpdateMapRequest& request, const GridGeometry& geometry,
                                 const ServerLimits& limits);

// The values of a region of a row-major grid `width` wide, row-major.
[[nodiscard]] std::vector<float> Crop(std::span<const float> full, int width, const CellRect& r);

// A region inside the map; unset means the whole map.
[[nodiscard]] CellRect ToRegion(const v1::Region& region, bool present,
                                const GridGeometry& geometry, const std::string& field);

// The field of view of a request: radians, and whether a fixed heading was asked for.
struct FieldOfViewRequest {
  double fov = kFullCircle;
  std::optional<double> heading;  // world frame
};
// A requested field of view in radians, 0 meaning the map's own; `field` names it in errors.
[[nodiscard]] double ToFieldOfViewAngle(double fov, const MapConfig& config,
                                        const std::string& field);
[[nodiscard]] FieldOfViewRequest ToFieldOfView(const v1::FieldOfView& fov, bool present,
                                               const MapConfig& config, const std::string& field);

[[nodiscard]] ViewpointQuery ToViewpointQuery(const v1::GetViewpointsRequest& request,
                                              const GridGeometry& geometry,
                                              const ServerLimits& limits);
// Throws INVALID_ARGUMENT naming `field` when a request lists more than limits.max_poses
// poses: each costs a scan of its own.
void RequirePoseCount(int count, const ServerLimits& limits, const std::string& field);
// Throws RESOURCE_EXHAUSTED, naming --max-pose-work and `fewer` (what to send less of), when
// `scans` scans of `beams_in_view` beams may trace more than limits.max_pose_work cells: every
// ray counted at its longest, width + height cells.
void RequireTraceWork(std::uint64_t scans, int beams_in_view, const GridGeometry& geometry,
                      const ServerLimits& limits, const std::string& fewer);
// Throws INVALID_ARGUMENT past limits.max_poses claims.
[[nodiscard]] std::vector<ClaimedPose> ToClaims(const v1::GetViewpointsRequest& request,
                                                const ServerLimits& limits);
void FillViewpoint(const Viewpoint& v, v1::Viewpoint* out);

}  // namespace fcmi::server
