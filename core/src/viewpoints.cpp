#include "fcmi/viewpoints.hpp"

#include <algorithm>
#include <numeric>

namespace fcmi {

std::vector<Viewpoint> TopViewpoints(const Surface<float>& surface, const OccupancyGrid& grid,
                                     int k, double min_separation_m) {
  std::vector<Viewpoint> picked;
  if (k <= 0 || surface.mi.empty()) return picked;
  const GridGeometry& geometry = surface.geometry;
  std::vector<std::size_t> order(surface.mi.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return surface.mi[a] > surface.mi[b]; });
  const double min_cells = min_separation_m / geometry.resolution;
  for (const std::size_t index : order) {
    if (static_cast<int>(picked.size()) >= k || !(surface.mi[index] > 0.0F)) break;
    const int x = static_cast<int>(index % geometry.width);
    const int y = static_cast<int>(index / geometry.width);
    const bool too_close = std::any_of(picked.begin(), picked.end(), [&](const Viewpoint& v) {
      const double dx = v.cell_x - x;
      const double dy = v.cell_y - y;
      return dx * dx + dy * dy < min_cells * min_cells;
    });
    if (too_close) continue;
    picked.push_back({x, y, grid.CellCentreWorld(x, y), surface.mi[index]});
  }
  return picked;
}

}  // namespace fcmi
