#pragma once

#include <optional>
#include <string>
#include <vector>

#include "fcmi/grid.hpp"
#include "fcmi/params.hpp"
#include "fcmi/viewpoints.hpp"

namespace fcmi::cli {

struct SurfaceStats {
  double min = 0.0;
  double max = 0.0;
  double mean = 0.0;
};

// Everything `fcmi compute` reports about one run.
struct ComputeReport {
  std::string input;
  GridGeometry geometry;
  MiParams params;
  std::string precision;
  int threads = 0;
  int rays_per_cell = 0;
  std::string simd;
  double seconds = 0.0;
  SurfaceStats stats;
  double min_separation_m = 0.0;
  double clearance_m = 0.0;
  bool conditioned = false;
  double fov_deg = 360.0;
  // A fixed heading: the beam's the surface was computed for, and the one asked for, which
  // was rounded to it. None means 360 or the best heading per cell.
  std::optional<double> heading_deg;
  std::optional<double> requested_heading_deg;
  std::vector<Viewpoint> top;
  int top_requested = 0;     // --top K
  std::string candidates;    // "free" or "any"
  std::string surface_path;  // empty when not written
  std::string heatmap_path;
  std::string best_heading_path;
};

template <typename T>
[[nodiscard]] SurfaceStats ComputeStats(const std::vector<T>& values);

[[nodiscard]] const char* SemanticsName(Semantics semantics);
[[nodiscard]] std::string FormatSummary(const ComputeReport& report);
[[nodiscard]] std::string FormatJson(const ComputeReport& report);

}  // namespace fcmi::cli
