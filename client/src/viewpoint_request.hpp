#pragma once

#include <CLI/CLI.hpp>
#include <string>
#include <vector>

#include "fcmi/v1/fcmi.pb.h"

namespace fcmi::cli {

// The viewpoint options `viewpoints` and `watch` share.
struct ViewpointArgs {
  int k = 5;
  double min_separation_m = 0.0;
  double clearance_m = 0.0;
  bool conditioned = false;
  bool any_cell = false;
  std::vector<std::string> claimed;  // x,y[,heading in degrees]
  double fov_deg = 0.0;              // 0: the map's
};

void AddViewpointOptions(CLI::App& command, ViewpointArgs& args);
// Throws UsageError for a malformed --claimed.
[[nodiscard]] v1::GetViewpointsRequest ViewpointsRequest(const std::string& id,
                                                         const ViewpointArgs& args);

}  // namespace fcmi::cli
