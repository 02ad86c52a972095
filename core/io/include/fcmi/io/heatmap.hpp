#pragma once

#include <cstdint>
#include <filesystem>
#include <span>
#include <string>
#include <vector>

#include "fcmi/grid.hpp"
#include "fcmi/io/error.hpp"
#include "fcmi/surface.hpp"
#include "fcmi/viewpoints.hpp"

namespace fcmi::io {

struct Rgb {
  std::uint8_t r = 0;
  std::uint8_t g = 0;
  std::uint8_t b = 0;
  friend bool operator==(const Rgb&, const Rgb&) = default;
};

// The viridis colormap (perceptually uniform, colour-blind safe); t is clamped to [0, 1].
[[nodiscard]] Rgb Viridis(double t);

struct HeatmapOptions {
  // Pixels per cell side; 0 picks the smallest integer scale that makes the map at least
  // min_map_width pixels wide.
  int scale = 0;
  int min_map_width = 600;
  // The title line reads "<title> max <M>", M being the top of the colour scale: the largest
  // MI over cells not drawn as occupied.
  std::string title = "MI";
  bool colorbar = true;
  // Cells at least this likely to be occupied are drawn black.
  float occupied_threshold = 0.65F;
};

// Where the parts of the picture lie, in pixels from the top-left corner.
struct HeatmapLayout {
  int scale = 1;       // pixels per cell side
  int text_scale = 1;  // pixels per font dot
  int width = 0;
  int height = 0;
  int map_x = 0;  // top-left corner of the map area, which is the grid's last row
  int map_y = 0;
  int map_width = 0;
  int map_height = 0;
  int bar_x = 0;  // the colorbar: maximum at the top, minimum at the bottom
  int bar_y = 0;
  int bar_width = 0;
  int bar_height = 0;

  // Top-left pixel of cell (x, y) of a grid `grid_height` rows high.
  [[nodiscard]] int CellLeft(int x) const { return map_x + x * scale; }
  [[nodiscard]] int CellTop(int y, int grid_height) const {
    return map_y + (grid_height - 1 - y) * scale;
  }
};

// Throws IoError if the picture would be unreasonably large.
[[nodiscard]] HeatmapLayout ComputeHeatmapLayout(const GridGeometry& geometry,
                                                 const HeatmapOptions& options);

// 8-bit RGB pixels, row-major from the top-left corner.
struct RgbImage {
  int width = 0;
  int height = 0;
  std::vector<std::uint8_t> pixels;  // 3 bytes per pixel

  [[nodiscard]] Rgb at(int x, int y) const {
    const std::size_t i = 3 * (static_cast<std::size_t>(y) * static_cast<std::size_t>(width) +
                               static_cast<std::size_t>(x));
    return {pixels[i], pixels[i + 1], pixels[i + 2]};
  }
};

// The MI surface in viridis over the map (occupied cells black, unknown cells dimmed), the
// viewpoints in `marks` ringed and numbered by rank, a title and a colorbar. The surface and
// the grid must have the same size; throws std::invalid_argument otherwise.
[[nodiscard]] RgbImage RenderHeatmap(const Surface<float>& surface, const OccupancyGrid& grid,
                                     std::span<const Viewpoint> marks,
                                     const HeatmapOptions& options = {});

// The bytes of an 8-bit RGB PNG. Throws IoError.
[[nodiscard]] std::string EncodePng(const RgbImage& image);

// Writes an 8-bit RGB PNG. Throws IoError.
void WritePng(const std::filesystem::path& path, const RgbImage& image);

// RenderHeatmap followed by WritePng.
void WriteHeatmapPng(const std::filesystem::path& path, const Surface<float>& surface,
                     const OccupancyGrid& grid, std::span<const Viewpoint> marks,
                     const HeatmapOptions& options = {});

}  // namespace fcmi::io
