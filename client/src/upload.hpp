#pragma once

#include <cstddef>
#include <functional>
#include <span>
#include <string>

#include "fcmi/grid.hpp"
#include "fcmi/v1/fcmi.pb.h"
#include "remote.hpp"

namespace fcmi::cli {

// The most cells one message carries (4 MiB of floats), well within the default 64 MiB message
// limit: larger maps go up, and come down, in bands of rows.
inline constexpr std::size_t kMaxCellsPerMessage = std::size_t{1} << 20;

// The most cells one message to or from this server may carry: kMaxCellsPerMessage, or fewer
// where its message limit is lower (at least 1). Throws RemoteError.
[[nodiscard]] std::size_t CellsPerMessage(Remote& remote);
// The same for one patch of an update, which must also keep within the server's patch limit.
[[nodiscard]] std::size_t CellsPerPatch(Remote& remote);

// Calls `band(y, rows)` for the rows of a grid `width` cells wide and `height` tall, in order, in
// bands of at most `band_cells` cells (at least one row each); stops early when `band` returns
// false.
void ForEachBand(int width, int height, std::size_t band_cells,
                 const std::function<bool(int y, int rows)>& band);

// Occupancy values for the wire: unknown cells as -1.
void FillOccupancy(std::span<const float> cells, v1::CellValues* out);

// A patch file: a 2-D .npy array, a map_server YAML, or a PGM/PNG image read with map_server's
// default thresholds (trinary). Throws io::MapError.
[[nodiscard]] OccupancyGrid LoadPatchFile(const std::string& path);

}  // namespace fcmi::cli
