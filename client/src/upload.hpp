#pragma once

#include <span>
#include <string>

#include "fcmi/grid.hpp"
#include "fcmi/v1/fcmi.pb.h"

namespace fcmi::cli {

// Occupancy values for the wire: unknown cells as -1.
void FillOccupancy(std::span<const float> cells, v1::CellValues* out);

// A patch file: a 2-D .npy array, a map_server YAML, or a PGM/PNG image read with map_server's
// default thresholds (trinary). Throws io::MapError.
[[nodiscard]] OccupancyGrid LoadPatchFile(const std::string& path);

}  // namespace fcmi::cli
