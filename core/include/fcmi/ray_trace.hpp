#pragma once

#include <cmath>
#include <cstddef>
#include <limits>

#include "fcmi/grid.hpp"

namespace fcmi {

// Crossings shorter than this many cells are rounding, not geometry: a ray through a cell's
// corner (every 45 degree beam from a cell centre) touches the diagonal neighbours for about
// 1e-16 cells, and an occupied cell, at rate Lambda, would block it for that. Skipping them
// makes the answer independent of how the corner rounds (mirrored maps agree).
inline constexpr double kMinCrossingLength = 1e-9;

// Walks the exact ray from `start` (grid coordinates) in direction theta through the grid,
// calling visit(cell_index, length) for each cell crossed for at least kMinCrossingLength, in
// order from the start, until the ray leaves the grid. Lengths are in cells. O(ray length).
template <typename Visit>
void TraceRay(const GridGeometry& geometry, GridPoint start, double theta, Visit&& visit) {
  // Checked before the conversion to int, which is undefined for NaN and far-off points.
  const bool inside =
      start.x >= 0.0 && start.y >= 0.0 && start.x < geometry.width && start.y < geometry.height;
  if (!inside || !std::isfinite(theta)) return;
  const double dx = std::cos(theta);
  const double dy = std::sin(theta);
  int cx = static_cast<int>(std::floor(start.x));
  int cy = static_cast<int>(std::floor(start.y));
  if (!geometry.Contains(cx, cy)) return;
  constexpr double kInf = std::numeric_limits<double>::infinity();
  const int step_x = dx > 0 ? 1 : -1;
  const int step_y = dy > 0 ? 1 : -1;
  // Ray parameter at which the next vertical / horizontal grid line is reached.
  const double next_x = dx > 0 ? cx + 1.0 : cx;
  const double next_y = dy > 0 ? cy + 1.0 : cy;
  double t_x = dx != 0 ? (next_x - start.x) / dx : kInf;
  double t_y = dy != 0 ? (next_y - start.y) / dy : kInf;
  const double dt_x = dx != 0 ? 1.0 / std::abs(dx) : kInf;
  const double dt_y = dy != 0 ? 1.0 / std::abs(dy) : kInf;
  double t = 0.0;
  for (;;) {
    const double t_next = std::min(t_x, t_y);
    if (t_next - t >= kMinCrossingLength) visit(geometry.Index(cx, cy), t_next - t);
    t = t_next;
    if (t_x <= t_y) {
      cx += step_x;
      t_x += dt_x;
    } else {
      cy += step_y;
      t_y += dt_y;
    }
    if (!geometry.Contains(cx, cy)) return;
  }
}

}  // namespace fcmi
