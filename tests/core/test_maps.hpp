#pragma once

#include <random>
#include <string>

#include "fcmi/grid.hpp"
#include "fcmi/io/map_io.hpp"

namespace fcmi::testing {

inline OccupancyGrid ShippedMap(const std::string& name) {
  return io::LoadMapYaml(std::string(FCMI_MAPS_DIR) + "/" + name + ".yaml");
}

// Every cell uncertain: occupancy uniform in [0, 1].
inline OccupancyGrid RandomMap(int width, int height, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> unit(0.0F, 1.0F);
  std::vector<float> cells(static_cast<std::size_t>(width) * height);
  for (float& c : cells) c = unit(rng);
  return {GridGeometry{width, height, 1.0, {}}, std::move(cells)};
}

// Rooms of free space with walls, doorways and unknown patches: structure like a real map.
inline OccupancyGrid RandomRooms(int width, int height, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_int_distribution<int> coin(0, 99);
  std::vector<float> cells(static_cast<std::size_t>(width) * height, 0.0F);
  auto at = [&](int x, int y) -> float& { return cells[static_cast<std::size_t>(y) * width + x]; };
  for (int x = 0; x < width; x += 17) {
    for (int y = 0; y < height; ++y) at(x, y) = (y % 23 < 3) ? 0.0F : 1.0F;
  }
  for (int y = 0; y < height; y += 19) {
    for (int x = 0; x < width; ++x) at(x, y) = (x % 29 < 3) ? 0.0F : 1.0F;
  }
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      if (coin(rng) < 30 && at(x, y) == 0.0F) at(x, y) = OccupancyGrid::kUnknown;
    }
  }
  return {GridGeometry{width, height, 0.05, {}}, std::move(cells)};
}

}  // namespace fcmi::testing
