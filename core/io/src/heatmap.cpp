#include "fcmi/io/heatmap.hpp"

#include <png.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <limits>
#include <stdexcept>
#include <string>

#include "fcmi/io/error.hpp"
#include "files.hpp"
#include "raster.hpp"

namespace fcmi::io {

namespace {

using detail::DrawOutlinedText;
using detail::DrawRing;
using detail::DrawText;
using detail::FillRect;
using detail::StrokeRect;
using detail::TextHeight;
using detail::TextWidth;

// Entries 0, 15, 30, ..., 255 of matplotlib's 256-entry viridis table.
constexpr std::array<std::array<float, 3>, 18> kViridis = {{
    {0.267004F, 0.004874F, 0.329415F},
    {0.281924F, 0.089666F, 0.412415F},
    {0.280255F, 0.165693F, 0.476498F},
    {0.263663F, 0.237631F, 0.518762F},
    {0.237441F, 0.305202F, 0.541921F},
    {0.208623F, 0.367752F, 0.552675F},
    {0.182256F, 0.426184F, 0.557120F},
    {0.159194F, 0.482237F, 0.558073F},
    {0.137770F, 0.537492F, 0.554906F},
    {0.121148F, 0.592739F, 0.544641F},
    {0.128087F, 0.647749F, 0.523491F},
    {0.180653F, 0.701402F, 0.488189F},
    {0.274149F, 0.751988F, 0.436601F},
    {0.395174F, 0.797475F, 0.367757F},
    {0.535621F, 0.835785F, 0.281908F},
    {0.688944F, 0.865448F, 0.182725F},
    {0.845561F, 0.887322F, 0.099702F},
    {0.993248F, 0.906157F, 0.143936F},
}};

constexpr Rgb kWhite{255, 255, 255};
constexpr Rgb kBlack{0, 0, 0};
constexpr Rgb kGrey{128, 128, 128};
constexpr Rgb kMarkColour{255, 48, 48};  // red does not occur in viridis
constexpr int kMaxSide = 32768;          // pixels; keeps PNG encoders and viewers happy
constexpr int kMinBarHeight = 120;
constexpr int kLabelChars = 10;  // widest tick label, e.g. "-1.234E+05"

std::uint8_t ToByte(double unit) {
  return static_cast<std::uint8_t>(std::lround(std::clamp(unit, 0.0, 1.0) * 255.0));
}

// Half way towards grey: still readable, clearly not observed.
Rgb Dim(Rgb c) {
  const auto half = [](std::uint8_t v) { return static_cast<std::uint8_t>((v + kGrey.r) / 2); };
  return {half(c.r), half(c.g), half(c.b)};
}

struct ValueRange {
  double lo = 0.0;
  double hi = 0.0;
  [[nodiscard]] double Normalise(double v) const { return hi > lo ? (v - lo) / (hi - lo) : 0.0; }
};

// The range over cells that are not drawn black, so walls do not stretch the scale.
ValueRange FindRange(const Surface<float>& surface, const OccupancyGrid& grid,
                     float occupied_threshold) {
  double lo = std::numeric_limits<double>::infinity();
  double hi = -lo;
  for (std::size_t i = 0; i < surface.mi.size(); ++i) {
    const double v = surface.mi[i];
    if (std::isfinite(v) && grid.cells()[i] < occupied_threshold) {
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  }
  return lo <= hi ? ValueRange{lo, hi} : ValueRange{};
}

std::string FormatNumber(const char* format, double value) {
  std::array<char, 32> buffer{};
  std::snprintf(buffer.data(), buffer.size(), format, value);
  return buffer.data();
}

std::string TickLabel(double value) { return FormatNumber("%.4g", value); }

std::string TitleText(const HeatmapOptions& options, double max_value) {
  const bool plain = std::abs(max_value) >= 1.0 && std::abs(max_value) < 1e7;
  return options.title + " max " + FormatNumber(plain ? "%.1f" : "%.4g", max_value);
}

// The smallest integer scale that makes the map min_map_width wide, within the size limit.
int AutoScale(const GridGeometry& geometry, int min_map_width) {
  const int wanted = (std::max(min_map_width, 1) + geometry.width - 1) / geometry.width;
  const int longest = std::max(geometry.width, geometry.height);
  return std::clamp(wanted, 1, std::max(1, kMaxSide / (2 * longest)));
}

Rgb CellColour(float mi, float occupancy, const ValueRange& range, float occupied_threshold) {
  if (occupancy >= occupied_threshold) {
    return kBlack;
  }
  const Rgb colour = std::isfinite(mi) ? Viridis(range.Normalise(mi)) : kGrey;
  return OccupancyGrid::IsUnknown(occupancy) ? Dim(colour) : colour;
}

void DrawMap(RgbImage& image, const HeatmapLayout& layout, const Surface<float>& surface,
             const OccupancyGrid& grid, const ValueRange& range, float occupied_threshold) {
  for (int y = 0; y < grid.height(); ++y) {
    for (int x = 0; x < grid.width(); ++x) {
      const Rgb colour = CellColour(surface.at(x, y), grid.at(x, y), range, occupied_threshold);
      FillRect(image, layout.CellLeft(x), layout.CellTop(y, grid.height()), layout.scale,
               layout.scale, colour);
    }
  }
}

void DrawTick(RgbImage& image, const HeatmapLayout& layout, int y, double value) {
  const int ts = layout.text_scale;
  const int right = layout.bar_x + layout.bar_width;
  FillRect(image, right, y, 2 * ts, std::max(1, ts / 2), kBlack);
  DrawText(image, right + 3 * ts, y - TextHeight(ts) / 2, TickLabel(value), ts, kBlack);
}

void DrawColorbar(RgbImage& image, const HeatmapLayout& layout, const ValueRange& range) {
  const int rows = layout.bar_height;
  for (int j = 0; j < rows; ++j) {
    const double t = rows > 1 ? 1.0 - static_cast<double>(j) / (rows - 1) : 1.0;
    FillRect(image, layout.bar_x, layout.bar_y + j, layout.bar_width, 1, Viridis(t));
  }
  StrokeRect(image, layout.bar_x - 1, layout.bar_y - 1, layout.bar_width + 2, rows + 2, kBlack);
  DrawTick(image, layout, layout.bar_y, range.hi);
  DrawTick(image, layout, layout.bar_y + (rows - 1) / 2, 0.5 * (range.lo + range.hi));
  DrawTick(image, layout, layout.bar_y + rows - 1, range.lo);
}

// A red ring with a black rim, a centre cross and the rank in white on black.
void DrawMark(RgbImage& image, const HeatmapLayout& layout, int grid_height, const Viewpoint& v,
              int rank) {
  const int ts = layout.text_scale;
  const double cx = layout.CellLeft(v.cell_x) + 0.5 * layout.scale;
  const double cy = layout.CellTop(v.cell_y, grid_height) + 0.5 * layout.scale;
  const double radius = std::max(4.0 * ts, 0.6 * layout.scale);
  DrawRing(image, cx, cy, radius, ts + 0.5, kBlack);
  DrawRing(image, cx, cy, radius, 0.5 * ts + 0.25, kMarkColour);
  const int arm = 2 * ts;
  FillRect(image, static_cast<int>(cx) - arm, static_cast<int>(cy) - ts / 2, 2 * arm + 1,
           std::max(1, ts / 2) + 1, kMarkColour);
  FillRect(image, static_cast<int>(cx) - ts / 2, static_cast<int>(cy) - arm,
           std::max(1, ts / 2) + 1, 2 * arm + 1, kMarkColour);
  const int label_x = static_cast<int>(cx + 0.75 * radius) + ts;
  const int label_y = static_cast<int>(cy - 0.75 * radius) - TextHeight(ts);
  DrawOutlinedText(image, label_x, label_y, std::to_string(rank), ts, kWhite, kBlack);
}

void DrawMarks(RgbImage& image, const HeatmapLayout& layout, const OccupancyGrid& grid,
               std::span<const Viewpoint> marks) {
  for (std::size_t i = 0; i < marks.size(); ++i) {
    if (grid.geometry().Contains(marks[i].cell_x, marks[i].cell_y)) {
      DrawMark(image, layout, grid.height(), marks[i], static_cast<int>(i) + 1);
    }
  }
}

void CheckSizes(const Surface<float>& surface, const OccupancyGrid& grid) {
  const GridGeometry& g = surface.geometry;
  if (g.width != grid.width() || g.height != grid.height() ||
      surface.mi.size() != grid.cells().size()) {
    throw std::invalid_argument(
        "heatmap: the surface is " + std::to_string(g.width) + " x " + std::to_string(g.height) +
        " but the grid is " + std::to_string(grid.width()) + " x " + std::to_string(grid.height()));
  }
}

}  // namespace

Rgb Viridis(double t) {
  const double clamped = std::isnan(t) ? 0.0 : std::clamp(t, 0.0, 1.0);
  const double position = clamped * static_cast<double>(kViridis.size() - 1);
  const auto i = std::min(static_cast<std::size_t>(position), kViridis.size() - 2);
  const double f = position - static_cast<double>(i);
  const auto mix = [&](int c) { return (1.0 - f) * kViridis[i][c] + f * kViridis[i + 1][c]; };
  return {ToByte(mix(0)), ToByte(mix(1)), ToByte(mix(2))};
}

HeatmapLayout ComputeHeatmapLayout(const GridGeometry& geometry, const HeatmapOptions& options) {
  ValidateGeometry(geometry);
  if (options.scale < 0) {
    throw std::invalid_argument("heatmap scale must be >= 0, got " + std::to_string(options.scale));
  }
  HeatmapLayout layout;
  layout.scale = options.scale > 0 ? options.scale : AutoScale(geometry, options.min_map_width);
  const auto map_width = static_cast<long long>(geometry.width) * layout.scale;
  const auto map_height = static_cast<long long>(geometry.height) * layout.scale;
  if (map_width > kMaxSide || map_height > kMaxSide) {
    throw IoError("heatmap of " + std::to_string(map_width) + " x " + std::to_string(map_height) +
                  " pixels is too large (limit " + std::to_string(kMaxSide) + " per side)");
  }
  layout.map_width = static_cast<int>(map_width);
  layout.map_height = static_cast<int>(map_height);
  const int ts = std::clamp(layout.map_width / 300, 2, 4);
  const int margin = 6 * ts;
  layout.text_scale = ts;
  layout.map_x = margin;
  layout.map_y = TextHeight(ts) + 2 * margin;
  int right = layout.map_x + layout.map_width + margin;
  if (options.colorbar) {
    layout.bar_x = right + margin;
    layout.bar_y = layout.map_y;
    layout.bar_width = 8 * ts;
    layout.bar_height = std::max(layout.map_height, kMinBarHeight);
    right = layout.bar_x + layout.bar_width + 3 * ts +
            TextWidth(std::string(kLabelChars, '0'), ts) + margin;
  }
  const int title_right = 2 * margin + TextWidth(options.title + " max 0000000.0", ts);
  layout.width = std::max(right, title_right);
  layout.height =
      layout.map_y + std::max(layout.map_height, layout.bar_height) + margin + TextHeight(ts) / 2;
  return layout;
}

RgbImage RenderHeatmap(const Surface<float>& surface, const OccupancyGrid& grid,
                       std::span<const Viewpoint> marks, const HeatmapOptions& options) {
  CheckSizes(surface, grid);
  const HeatmapLayout layout = ComputeHeatmapLayout(grid.geometry(), options);
  const ValueRange range = FindRange(surface, grid, options.occupied_threshold);
  RgbImage image = detail::BlankImage(layout.width, layout.height, kWhite);
  const int margin = layout.map_x;
  DrawText(image, margin, margin, TitleText(options, range.hi), layout.text_scale, kBlack);
  DrawMap(image, layout, surface, grid, range, options.occupied_threshold);
  StrokeRect(image, layout.map_x - 1, layout.map_y - 1, layout.map_width + 2, layout.map_height + 2,
             kBlack);
  if (options.colorbar) {
    DrawColorbar(image, layout, range);
  }
  DrawMarks(image, layout, grid, marks);
  return image;
}

std::string EncodePng(const RgbImage& image) {
  png_image png{};
  png.version = PNG_IMAGE_VERSION;
  png.width = static_cast<png_uint_32>(image.width);
  png.height = static_cast<png_uint_32>(image.height);
  png.format = PNG_FORMAT_RGB;
  // Called first without a buffer to measure, then to encode.
  const auto encode = [&](void* buffer, png_alloc_size_t& size) {
    if (png_image_write_to_memory(&png, buffer, &size, 0, image.pixels.data(), 0, nullptr) == 0) {
      const std::string message = png.message;
      png_image_free(&png);
      throw IoError("cannot encode PNG: " + message);
    }
  };
  png_alloc_size_t size = 0;
  encode(nullptr, size);
  std::string bytes(size, '\0');
  encode(bytes.data(), size);
  bytes.resize(size);
  return bytes;
}

void WritePng(const std::filesystem::path& path, const RgbImage& image) {
  std::string bytes;
  try {
    bytes = EncodePng(image);
  } catch (const IoError& e) {
    throw IoError(detail::Message(path, e.what()));
  }
  detail::WriteFileAtomically(path, bytes);
}

void WriteHeatmapPng(const std::filesystem::path& path, const Surface<float>& surface,
                     const OccupancyGrid& grid, std::span<const Viewpoint> marks,
                     const HeatmapOptions& options) {
  WritePng(path, RenderHeatmap(surface, grid, marks, options));
}

}  // namespace fcmi::io
