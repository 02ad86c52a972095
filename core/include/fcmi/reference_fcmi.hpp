#pragma once

#include "fcmi/grid.hpp"
#include "fcmi/params.hpp"
#include "fcmi/surface.hpp"

namespace fcmi {

// A plain, scalar, double-precision transcription of the paper's Algorithm 1 (alpha/beta
// moments, log(lambda) and powers per crossing) over the same ray layout as the fast engine.
// It is the speed baseline, and the fast engine must reproduce it to rounding.
[[nodiscard]] Surface<double> ComputeSurfaceReference(const OccupancyGrid& grid,
                                                      const MiParams& params,
                                                      int rays_per_cell = 2);

}  // namespace fcmi
