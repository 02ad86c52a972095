#pragma once

#include <vector>

#include "fcmi/surface.hpp"

namespace fcmi {

struct Viewpoint {
  int cell_x = 0;
  int cell_y = 0;
  WorldPoint world;  // centre of the cell
  double mi = 0.0;
};

// The k best cells by MI, greedily, each at least min_separation_m metres from the ones
// already picked (simple non-maximum suppression). Ties break by lower cell index.
[[nodiscard]] std::vector<Viewpoint> TopViewpoints(const Surface<float>& surface,
                                                   const OccupancyGrid& grid, int k,
                                                   double min_separation_m);

}  // namespace fcmi
