#pragma once

// Pieces shared by the plain and the conditioned viewpoint selections.

#include <span>

#include "fcmi/grid.hpp"
#include "fcmi/viewpoints.hpp"

namespace fcmi::detail {

// Whether cell (x, y) is at least min_separation_m from every point taken (grid coordinates).
[[nodiscard]] bool FarEnough(const GridGeometry& geometry, int x, int y,
                             std::span<const GridPoint> taken, double min_separation_m);

void ValidateQuery(const OccupancyGrid& grid, const ViewpointQuery& query);

}  // namespace fcmi::detail
