#pragma once

#include <cstdint>
#include <vector>

#include "fcmi/grid.hpp"
#include "fcmi/params.hpp"
#include "fcmi/surface.hpp"

namespace fcmi {

// The beams a sensor with field of view `fov` sees at heading index h (heading h * 2 pi /
// beams, grid frame): beams h + first .. h + first + count - 1, modulo beams. These are the
// beams theta_j in [heading - fov/2, heading + fov/2), as for the per-pose query.
struct BeamWindow {
  int first = 0;
  int count = 0;
};

// Throws std::invalid_argument unless 0 < fov <= 2 pi.
[[nodiscard]] BeamWindow FieldOfViewWindow(int beams, double fov);

// The heading index nearest a grid-frame heading in radians, in [0, beams); any finite heading
// (std::invalid_argument for others, and for beams <= 0).
[[nodiscard]] int NearestHeadingIndex(int beams, double heading);

// For every cell, the heading of the best scan and its MI. Headings are the multiples of
// heading_step beams.
struct BestHeadingSurface {
  GridGeometry geometry;
  int beams = 0;
  std::vector<float> mi;
  std::vector<std::int32_t> heading_index;  // in beams: heading = index * 2 pi / beams

  [[nodiscard]] float at(int x, int y) const { return mi[geometry.Index(x, y)]; }
  // Grid-frame heading of cell (x, y), radians in [0, 2 pi).
  [[nodiscard]] double HeadingAt(int x, int y) const;
  // Every cell's heading in the world frame (the map's yaw added), radians in [-pi, pi],
  // row-major.
  [[nodiscard]] std::vector<float> WorldHeadings() const;
};

// The MI surface of a sensor with field of view `fov` pointing at heading index
// `heading_index` from every cell (one pass over the window's beams).
[[nodiscard]] Surface<float> ComputeHeadingSurface(const OccupancyGrid& grid,
                                                   const MiParams& params, double fov,
                                                   int heading_index,
                                                   const SurfaceOptions& options = {});

// The best heading per cell (the paper's Remark 4): the window slides over the headings,
// adding the beams that enter and subtracting those that leave, so every beam is swept about
// twice: O(beams x cells) time and O(cells) memory whatever the number of headings.
// heading_step >= 1 picks a coarser set of headings. Ties go to the lower heading index.
[[nodiscard]] BestHeadingSurface ComputeBestHeading(const OccupancyGrid& grid,
                                                    const MiParams& params, double fov,
                                                    int heading_step = 1,
                                                    const SurfaceOptions& options = {});

}  // namespace fcmi
