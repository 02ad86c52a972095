#pragma once

#include <cstdint>
#include <filesystem>
#include <optional>

#include "fcmi/grid.hpp"
#include "fcmi/io/error.hpp"

namespace fcmi::io {

// The most cells a map file may have (8192 x 8192), image or .npy: the loaders allocate the whole
// grid from a few header bytes, which could otherwise ask for gigabytes.
inline constexpr std::uint64_t kMaxMapCells = std::uint64_t{1} << 26;

// How map_server turns a pixel into occupancy.
enum class MapMode {
  kTrinary,  // occupied, free or unknown
  kScale,    // occupied, free, or a probability scaled between the thresholds
  kRaw,      // the pixel value is a percentage 0..100; larger values are unknown. `negate` is
             // ignored, as by ROS 2 nav2's map_server (ROS 1's applies it first)
};

// The fields of a map_server YAML file.
struct MapYaml {
  std::filesystem::path image;  // resolved against the YAML file's directory
  std::filesystem::path yaml;   // the file that named the image; empty for an image read alone
  double resolution = 0.0;      // metres per cell
  Origin origin;
  bool negate = false;
  double occupied_thresh = 0.65;
  double free_thresh = 0.196;
  MapMode mode = MapMode::kTrinary;
};

struct MapLoadOptions {
  // Metres per cell. For YAML maps it replaces the file's value; for .npy it defaults to 1.
  std::optional<double> resolution_override;
  // World pose of cell (0, 0)'s corner; replaces the YAML value, defaults to 0 for .npy.
  std::optional<Origin> origin_override;
};

// Parses and checks a map_server YAML file. Throws MapError.
[[nodiscard]] MapYaml ReadMapYaml(const std::filesystem::path& yaml_path);

// Decodes the image named by `meta` (binary PGM/PPM or PNG, 8/16-bit, grey or RGB, with or
// without alpha) with the map_server rules, except that alpha only marks fully transparent
// pixels unknown. The image's top row becomes the grid's last row. Throws MapError.
[[nodiscard]] OccupancyGrid LoadMapImage(const MapYaml& meta);

// ReadMapYaml followed by LoadMapImage. Throws MapError.
[[nodiscard]] OccupancyGrid LoadMapYaml(const std::filesystem::path& yaml_path,
                                        const MapLoadOptions& options = {});

// A 2-D '<f4' or '<f8' .npy array of occupancy probabilities, element [y][x] for cell (x, y)
// (no flip). NaN means unknown; other values must lie in [0, 1]. Throws MapError.
[[nodiscard]] OccupancyGrid LoadNpyGrid(const std::filesystem::path& path, double resolution = 1.0,
                                        Origin origin = {});

// Whether LoadMap reads `path` as a map_server YAML (extension .yaml or .yml, any case).
[[nodiscard]] bool IsMapYaml(const std::filesystem::path& path);
// Whether LoadMap reads `path` at all: a map_server YAML or a .npy grid (any case).
[[nodiscard]] bool IsMapFile(const std::filesystem::path& path);

// Chooses the loader by extension: .yaml/.yml or .npy. Throws MapError.
[[nodiscard]] OccupancyGrid LoadMap(const std::filesystem::path& path,
                                    const MapLoadOptions& options = {});

}  // namespace fcmi::io
