#pragma once

#include <cstdint>
#include <span>
#include <vector>

#include "fcmi/grid.hpp"

namespace fcmi {

// Exact Euclidean distance, in cells, from each cell's centre to the centre of the nearest
// cell marked in `obstacle` (one byte per cell, row-major; nonzero marks). Space outside the
// grid counts as obstacle, one cell beyond the edge. Separable squared-distance transform
// (lower envelope of parabolas), O(cells).
[[nodiscard]] std::vector<float> DistanceToObstacles(const GridGeometry& geometry,
                                                     std::span<const std::uint8_t> obstacle);

}  // namespace fcmi
