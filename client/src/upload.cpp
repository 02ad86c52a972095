#include "upload.hpp"

#include <algorithm>
#include <limits>

#include "fcmi/io/map_io.hpp"

namespace fcmi::cli {

void ForEachBand(int width, int height, const std::function<bool(int y, int rows)>& band) {
  const auto per_band =
      static_cast<int>(kCellsPerMessage / static_cast<std::size_t>(std::max(1, width)));
  const int rows_per_band = std::max(1, per_band);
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
