#include "bench_maps.hpp"

#include <chrono>
#include <map>
#include <random>

#include "fcmi/io/map_io.hpp"
#include "fcmi/surface.hpp"

namespace fcmi::bench {

const OccupancyGrid& RandomGrid(int side) {
  static std::map<int, OccupancyGrid> cache;
  auto it = cache.find(side);
  if (it == cache.end()) {
    std::mt19937_64 rng(static_cast<std::uint64_t>(side));
    std::uniform_real_distribution<float> unit(0.0F, 1.0F);
    std::vector<float> cells(static_cast<std::size_t>(side) * side);
    for (float& c : cells) c = unit(rng);
    it = cache.emplace(side, OccupancyGrid({side, side, 1.0, {}}, std::move(cells))).first;
  }
  return it->second;
}

const OccupancyGrid& ShippedGrid(const std::string& name) {
  static std::map<std::string, OccupancyGrid> cache;
  auto it = cache.find(name);
  if (it == cache.end()) {
    it = cache.emplace(name, io::LoadMapYaml(std::string(FCMI_MAPS_DIR) + "/" + name + ".yaml"))
             .first;
  }
  return it->second;
}

double FullSurfaceSeconds(int side) {
  static std::map<int, double> cache;
  auto it = cache.find(side);
  if (it == cache.end()) {
    const auto start = std::chrono::steady_clock::now();
    const Surface<float> surface = ComputeSurface(RandomGrid(side), MiParams{.beams = kBeams});
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    it = cache.emplace(side, seconds).first;
  }
  return it->second;
}

}  // namespace fcmi::bench
