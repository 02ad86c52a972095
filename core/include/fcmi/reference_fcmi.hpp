#pragma once

#include "fcmi/grid.hpp"
#include "fcmi/params.hpp"
#include "fcmi/surface.hpp"

namespace fcmi {

// A plain, scalar, double-precision transcription of the paper's Algorithm 1 (alpha/beta
// moments, log(lambda) per crossing, one ray per cell width, each cell's value taken where
// the ray leaves it towards the sensor). Kept as the speed baseline and as a readable
// reference; the fast engine is ComputeSurface.
[[nodiscard]] Surface<double> ComputeSurfaceReference(const OccupancyGrid& grid,
                                                      const MiParams& params);

}  // namespace fcmi
