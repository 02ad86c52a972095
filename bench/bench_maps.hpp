#pragma once

#include <string>

#include "fcmi/grid.hpp"

namespace fcmi::bench {

inline constexpr int kBeams = 200;

// A side x side map with every cell uncertain (occupancy uniform in [0, 1]), seeded by side.
const OccupancyGrid& RandomGrid(int side);
// A map shipped in data/maps, by name.
const OccupancyGrid& ShippedGrid(const std::string& name);

// Seconds of one float32 360 degree surface of RandomGrid(side) on all threads, measured on
// first use: the yardstick that other passes report ratios against within one run.
double FullSurfaceSeconds(int side);

}  // namespace fcmi::bench
