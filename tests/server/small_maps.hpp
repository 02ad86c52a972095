#pragma once

// Small random maps and patches for the tests of the registry, which run without the network.

#include <random>
#include <utility>
#include <vector>

#include "fcmi/grid.hpp"
#include "fcmi/map_state.hpp"
#include "map_registry.hpp"

namespace fcmi::server::testing {

inline MapConfig SmallConfig(int width, int height, int beams) {
  MapConfig config;
  config.geometry = GridGeometry{width, height, 0.05, {}};
  config.params.beams = beams;
  return config;
}

// Every cell uncertain, uniform in [0, 1].
inline OccupancyGrid RandomGrid(const GridGeometry& geometry, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> unit(0.0F, 1.0F);
  std::vector<float> cells(static_cast<std::size_t>(geometry.width) * geometry.height);
  for (float& cell : cells) cell = unit(rng);
  return {geometry, std::move(cells)};
}

// One patch of random values, its sides 1 to `max_side` cells, somewhere in the map.
inline MapUpdate RandomPatch(std::mt19937& rng, const GridGeometry& geometry, int max_side) {
  std::uniform_int_distribution<int> side(1, max_side);
  std::uniform_real_distribution<float> unit(0.0F, 1.0F);
  CellPatch patch;
  patch.width = side(rng);
  patch.height = side(rng);
  patch.x = std::uniform_int_distribution<int>(0, geometry.width - patch.width)(rng);
  patch.y = std::uniform_int_distribution<int>(0, geometry.height - patch.height)(rng);
  patch.values.resize(static_cast<std::size_t>(patch.width) * patch.height);
  for (float& value : patch.values) value = unit(rng);
  MapUpdate update;
  update.patches.push_back(std::move(patch));
  return update;
}

}  // namespace fcmi::server::testing
