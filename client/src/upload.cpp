#include "upload.hpp"

#include <algorithm>
#include <cstdint>
#include <optional>

#include "fcmi/io/map_io.hpp"

namespace fcmi::cli {

std::size_t CellsPerMessage(Remote& remote) {
  const std::optional<v1::ServerInfo>& info = remote.ServerInfo();
  if (!info) return kMaxCellsPerMessage;
  const v1::ServerLimits& limits = info->limits();
  const std::uint64_t overhead = limits.message_overhead_bytes();
  const std::uint64_t room = limits.max_message_bytes() > overhead
                                 ? (limits.max_message_bytes() - overhead) / sizeof(float)
                                 : 0;
  return static_cast<std::size_t>(std::clamp<std::uint64_t>(room, 1, kMaxCellsPerMessage));
}

std::size_t CellsPerPatch(Remote& remote) {
  const std::size_t cells = CellsPerMessage(remote);
  const std::optional<v1::ServerInfo>& info = remote.ServerInfo();
  if (!info || info->limits().max_patch_cells() == 0) return cells;
  return static_cast<std::size_t>(std::min<std::uint64_t>(cells, info->limits().max_patch_cells()));
}

void ForEachBand(int width, int height, std::size_t band_cells,
                 const std::function<bool(int y, int rows)>& band) {
  const std::size_t per_band = band_cells / static_cast<std::size_t>(std::max(1, width));
  const int rows_per_band = static_cast<int>(
      std::clamp<std::size_t>(per_band, 1, static_cast<std::size_t>(std::max(1, height))));
  for (int y = 0; y < height; y += rows_per_band) {
    if (!band(y, std::min(rows_per_band, height - y))) return;
  }
}

void FillOccupancy(std::span<const float> cells, v1::CellValues* out) {
  auto* values = out->mutable_occupancy()->mutable_values();
  values->Reserve(static_cast<int>(cells.size()));
  for (const float v : cells) {
    values->Add(OccupancyGrid::IsUnknown(v) ? -1.0F : v);
  }
}

OccupancyGrid LoadPatchFile(const std::string& path) {
  if (io::IsMapFile(path)) return io::LoadMap(path);
  io::MapYaml meta;
  meta.image = path;
  meta.resolution = 1.0;
  return io::LoadMapImage(meta);
}

}  // namespace fcmi::cli
