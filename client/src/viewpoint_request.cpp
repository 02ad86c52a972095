#include "viewpoint_request.hpp"

#include "angles.hpp"
#include "remote_format.hpp"
#include "validators.hpp"

namespace fcmi::cli {

namespace {}

void AddViewpointOptions(CLI::App& command, ViewpointArgs& args) {
  command.add_option("-k,--k", args.k, "How many viewpoints")
      ->check(ClosedRange(1, 1000))
      ->capture_default_str();
  command.add_option("--min-separation", args.min_separation_m, "Least metres between viewpoints")
      ->check(AtLeast(0.0))
      ->capture_default_str();
  command
      .add_option("--clearance", args.clearance_m,
                  "Least metres to an occupied or unknown cell or the map's edge")
      ->check(AtLeast(0.0))
      ->capture_default_str();
  command.add_flag("--conditioned", args.conditioned,
                   "Pick for a fleet: each viewpoint conditioned on the ones before it");
  command.add_flag("--any-cell", args.any_cell, "Allow cells that are not known free");
  command.add_option("--claimed", args.claimed,
                     "A viewpoint another robot holds, x,y[,heading in degrees]; repeatable");
  command.add_option("--fov", args.fov_deg, "Field of view in degrees (default: the map's)")
      ->check(OpenClosedRange(0, 360));
}

v1::GetViewpointsRequest ViewpointsRequest(const std::string& id, const ViewpointArgs& args) {
  v1::GetViewpointsRequest request;
  request.set_map_id(id);
  request.set_k(static_cast<std::uint32_t>(args.k));
  request.set_min_separation_m(args.min_separation_m);
  request.set_clearance_m(args.clearance_m);
  request.set_conditioned(args.conditioned);
  request.set_any_cell(args.any_cell);
  for (const std::string& claim : args.claimed) {
    const std::vector<double> v = ParseNumbers(claim, 2, 3, "--claimed");
    v1::Pose* pose = request.add_claimed();
    pose->set_x(v[0]);
    pose->set_y(v[1]);
    if (v.size() == 3) pose->set_heading(v[2] * kRadiansPerDegree);
  }
  if (args.fov_deg > 0) request.mutable_field_of_view()->set_fov(args.fov_deg * kRadiansPerDegree);
  return request;
}

}  // namespace fcmi::cli
