#include "fcmi/io/map_io.hpp"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <optional>
#include <stdexcept>
#include <string>
#include <system_error>
#include <utility>

#include "fcmi/io/npy.hpp"
#include "fcmi/number_text.hpp"
#include "files.hpp"

namespace fcmi::io {

namespace fs = std::filesystem;

namespace {

[[noreturn]] void Fail(const fs::path& path, const std::string& problem) {
  detail::FailMap(path, problem);
}

std::string LowerExtension(const fs::path& path) {
  std::string extension = path.extension().string();
  std::transform(extension.begin(), extension.end(), extension.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return extension;
}

}  // namespace

bool IsMapYaml(const fs::path& path) {
  const std::string extension = LowerExtension(path);
  return extension == ".yaml" || extension == ".yml";
}

bool IsMapFile(const fs::path& path) { return IsMapYaml(path) || LowerExtension(path) == ".npy"; }

namespace {

// NaN marks unknown cells; anything else must already be a probability. Checked in place, on
// the values as decoded to float.
std::vector<float> ToCells(const fs::path& path, NpyFloatArray array) {
  std::vector<float> cells = std::move(array.values);
  for (std::size_t i = 0; i < cells.size(); ++i) {
    const float value = cells[i];
    if (std::isnan(value)) {
      cells[i] = OccupancyGrid::kUnknown;
    } else if (!(value >= 0.0F && value <= 1.0F)) {
      const auto width = static_cast<std::size_t>(array.width);
      Fail(path, "element [" + std::to_string(i / width) + "][" + std::to_string(i % width) +
                     "] = " + NumberText(value) +
                     " is not an occupancy probability in [0, 1] (use NaN for unknown cells)");
    }
  }
  return cells;
}

}  // namespace

OccupancyGrid LoadMapYaml(const fs::path& yaml_path, const MapLoadOptions& options) {
  MapYaml meta = ReadMapYaml(yaml_path);
  if (options.resolution_override) {
    meta.resolution = *options.resolution_override;
  }
  if (options.origin_override) {
    meta.origin = *options.origin_override;
  }
  return LoadMapImage(meta);
}

OccupancyGrid LoadNpyGrid(const fs::path& path, double resolution, Origin origin) {
  GridGeometry geometry;
  geometry.resolution = resolution;
  geometry.origin = origin;
  // Dtype and size are checked from the header: a wrong file may be gigabytes.
  auto check_header = [&](const NpyInfo& info) {
    if (info.dtype != "<f4" && info.dtype != "<f8") {
      Fail(path, "dtype '" + info.dtype +
                     "' is not supported for an occupancy grid; use float32 ('<f4') or float64 "
                     "('<f8') probabilities");
    }
    detail::RequireMapCells(
        path, static_cast<std::uint64_t>(info.width) * static_cast<std::uint64_t>(info.height),
        "array shape (" + std::to_string(info.height) + ", " + std::to_string(info.width) + ")");
    geometry.width = info.width;
    geometry.height = info.height;
    try {
      ValidateGeometry(geometry);
    } catch (const std::invalid_argument& e) {
      Fail(path, e.what());
    }
  };
  try {
    std::vector<float> cells = ToCells(path, ReadNpyFloat(path, check_header));  // sets geometry
    return {geometry, std::move(cells)};
  } catch (const MapError&) {
    throw;
  } catch (const IoError& e) {
    throw MapError(e.what());
  }
}

OccupancyGrid LoadMap(const fs::path& path, const MapLoadOptions& options) {
  if (const std::optional<std::string> problem = detail::UnreadableFileProblem(path)) {
    Fail(path, *problem);
  }
  const std::string extension = LowerExtension(path);
  if (IsMapYaml(path)) {
    return LoadMapYaml(path, options);
  }
  if (extension == ".npy") {
    return LoadNpyGrid(path, options.resolution_override.value_or(1.0),
                       options.origin_override.value_or(Origin{}));
  }
  Fail(path, "unrecognised map format '" + extension +
                 "'; expected a map_server .yaml/.yml file or a .npy array");
}

}  // namespace fcmi::io
