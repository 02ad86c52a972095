#include "upload.hpp"

#include <limits>

#include "fcmi/io/map_io.hpp"

namespace fcmi::cli {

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
