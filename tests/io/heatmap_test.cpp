// Heatmap pictures: colours against the published viridis table, layout, flip and marks.

#include "fcmi/io/heatmap.hpp"

#include <gtest/gtest.h>
#include <stb/stb_image.h>

#include <cstdlib>
#include <memory>
#include <vector>

#include "test_util.hpp"

namespace fcmi::io {
namespace {

using testing::TempDir;

// matplotlib's viridis: entries 0, 128 and 255 of its 256-entry table, in 8 bits.
constexpr Rgb kViridis0{68, 1, 84};
constexpr Rgb kViridis128{33, 145, 140};
constexpr Rgb kViridis255{253, 231, 37};
constexpr Rgb kBlack{0, 0, 0};
constexpr Rgb kMarkRed{255, 48, 48};

bool Near(Rgb a, Rgb b, int tolerance) {
  return std::abs(a.r - b.r) <= tolerance && std::abs(a.g - b.g) <= tolerance &&
         std::abs(a.b - b.b) <= tolerance;
}

GridGeometry Geometry(int width, int height) {
  GridGeometry g;
  g.width = width;
  g.height = height;
  g.resolution = 0.5;
  return g;
}

// A 4 x 3 grid: cell (0, 0) occupied, (3, 2) unknown, the rest free. MI is 10 y + x, except
// that the occupied cell holds a huge value, which must not stretch the colour scale, and the
// unknown cell shares the maximum, 22.
struct Scene {
  OccupancyGrid grid;
  Surface<float> surface;
};

Scene MakeScene() {
  std::vector<float> cells(12, 0.0F);
  cells[0] = 1.0F;
  cells[2 * 4 + 3] = OccupancyGrid::kUnknown;
  Scene scene{OccupancyGrid(Geometry(4, 3), cells), Surface<float>{Geometry(4, 3), {}}};
  for (int y = 0; y < 3; ++y) {
    for (int x = 0; x < 4; ++x) {
      scene.surface.mi.push_back(static_cast<float>(10 * y + x));
    }
  }
  scene.surface.mi[0] = 1e6F;
  scene.surface.mi[2 * 4 + 3] = 22.0F;
  return scene;
}

// The pixel at the centre of cell (x, y).
Rgb CellPixel(const RgbImage& image, const HeatmapLayout& layout, int x, int y, int height) {
  return image.at(layout.CellLeft(x) + layout.scale / 2,
                  layout.CellTop(y, height) + layout.scale / 2);
}

TEST(Viridis, MatchesThePublishedTable) {
  EXPECT_EQ(Viridis(0.0), kViridis0);
  EXPECT_EQ(Viridis(1.0), kViridis255);
  EXPECT_TRUE(Near(Viridis(128.0 / 255.0), kViridis128, 2));
  EXPECT_EQ(Viridis(-3.0), kViridis0);  // clamped
  EXPECT_EQ(Viridis(7.0), kViridis255);
}

TEST(HeatmapLayout, SmallMapsAreScaledUpToAtLeast600Pixels) {
  const HeatmapLayout layout = ComputeHeatmapLayout(Geometry(70, 90), {});
  EXPECT_EQ(layout.scale, 9);  // ceil(600 / 70)
  EXPECT_EQ(layout.map_width, 630);
  EXPECT_EQ(layout.map_height, 810);
  EXPECT_GT(layout.width, layout.map_x + layout.map_width);  // room for the colorbar
  EXPECT_GE(layout.height, layout.map_y + layout.map_height);
  EXPECT_GT(layout.bar_x, layout.map_x + layout.map_width);
}

TEST(HeatmapLayout, LargeMapsAreNotScaledAndExplicitScaleWins) {
  EXPECT_EQ(ComputeHeatmapLayout(Geometry(1000, 10), {}).scale, 1);
  HeatmapOptions options;
  options.scale = 3;
  EXPECT_EQ(ComputeHeatmapLayout(Geometry(1000, 10), options).map_width, 3000);
  options.scale = 100;
  EXPECT_THROW(static_cast<void>(ComputeHeatmapLayout(Geometry(1000, 10), options)), IoError);
  options.scale = -1;
  EXPECT_THROW(static_cast<void>(ComputeHeatmapLayout(Geometry(10, 10), options)),
               std::invalid_argument);
}

TEST(RenderHeatmap, ColoursFlipAndScale) {
  const Scene scene = MakeScene();
  const HeatmapLayout layout = ComputeHeatmapLayout(scene.grid.geometry(), {});
  const RgbImage image = RenderHeatmap(scene.surface, scene.grid, {});
  ASSERT_EQ(image.width, layout.width);
  ASSERT_EQ(image.height, layout.height);
  ASSERT_EQ(image.pixels.size(), 3U * image.width * image.height);
  EXPECT_EQ(layout.scale, 150);
  // Occupied (0, 0) is black and sits in the bottom-left corner of the map area.
  EXPECT_EQ(image.at(layout.map_x + 5, layout.map_y + layout.map_height - 5), kBlack);
  EXPECT_EQ(CellPixel(image, layout, 0, 0, 3), kBlack);
  // The free range is 1..22: cell (1, 0) has the minimum and (2, 2) the maximum.
  EXPECT_EQ(CellPixel(image, layout, 1, 0, 3), kViridis0);
  EXPECT_EQ(CellPixel(image, layout, 2, 2, 3), kViridis255);
  // The top row of the map area is the grid's last row.
  EXPECT_EQ(image.at(layout.map_x + 2 * layout.scale + 5, layout.map_y + 5), kViridis255);
  // Unknown (3, 2) would be brightest yellow; dimmed, it is darker and greyer.
  const Rgb unknown = CellPixel(image, layout, 3, 2, 3);
  EXPECT_LT(unknown.r, kViridis255.r);
  EXPECT_LT(unknown.g, kViridis255.g);
  EXPECT_GT(unknown.b, kViridis255.b);
}

TEST(RenderHeatmap, ColorbarRunsFromMaximumAtTopToMinimumAtBottom) {
  const Scene scene = MakeScene();
  const HeatmapLayout layout = ComputeHeatmapLayout(scene.grid.geometry(), {});
  const RgbImage image = RenderHeatmap(scene.surface, scene.grid, {});
  const int x = layout.bar_x + layout.bar_width / 2;
  EXPECT_EQ(image.at(x, layout.bar_y), kViridis255);
  EXPECT_EQ(image.at(x, layout.bar_y + layout.bar_height - 1), kViridis0);
  EXPECT_TRUE(Near(image.at(x, layout.bar_y + layout.bar_height / 2), kViridis128, 6));
}

TEST(RenderHeatmap, TitleAndTickLabelsAreDrawn) {
  const Scene scene = MakeScene();
  const HeatmapLayout layout = ComputeHeatmapLayout(scene.grid.geometry(), {});
  const RgbImage image = RenderHeatmap(scene.surface, scene.grid, {});
  int title_dots = 0;
  for (int y = 0; y < layout.map_y - 2; ++y) {
    for (int x = 0; x < image.width; ++x) {
      title_dots += image.at(x, y) == kBlack ? 1 : 0;
    }
  }
  EXPECT_GT(title_dots, 100);
  int label_dots = 0;
  for (int y = layout.bar_y; y < layout.bar_y + 20; ++y) {
    for (int x = layout.bar_x + layout.bar_width + 4; x < image.width; ++x) {
      label_dots += image.at(x, y) == kBlack ? 1 : 0;
    }
  }
  EXPECT_GT(label_dots, 10);
}

TEST(RenderHeatmap, MarksAreRingedInRed) {
  const Scene scene = MakeScene();
  const HeatmapLayout layout = ComputeHeatmapLayout(scene.grid.geometry(), {});
  Viewpoint mark;
  mark.cell_x = 2;
  mark.cell_y = 1;
  const std::vector<Viewpoint> marks = {mark};
  const RgbImage plain = RenderHeatmap(scene.surface, scene.grid, {});
  const RgbImage marked = RenderHeatmap(scene.surface, scene.grid, marks);
  int red = 0;
  int changed = 0;
  // The ring may reach beyond the cell, so look within one cell width of its centre.
  const int left = layout.CellLeft(2) - layout.scale / 2;
  const int top = layout.CellTop(1, 3) - layout.scale / 2;
  for (int y = top; y < top + 2 * layout.scale; ++y) {
    for (int x = left; x < left + 2 * layout.scale; ++x) {
      red += marked.at(x, y) == kMarkRed ? 1 : 0;
      changed += marked.at(x, y) == plain.at(x, y) ? 0 : 1;
    }
  }
  EXPECT_GT(red, 200);
  EXPECT_GT(changed, 400);
  // Far from the mark nothing changes.
  EXPECT_EQ(marked.at(layout.CellLeft(0) + 5, layout.CellTop(2, 3) + 5),
            plain.at(layout.CellLeft(0) + 5, layout.CellTop(2, 3) + 5));
}

TEST(RenderHeatmap, SizeMismatchIsRejected) {
  Scene scene = MakeScene();
  scene.surface.mi.pop_back();
  EXPECT_THROW(static_cast<void>(RenderHeatmap(scene.surface, scene.grid, {})),
               std::invalid_argument);
}

TEST(WriteHeatmapPng, WritesTheRenderedPicture) {
  const TempDir dir;
  const Scene scene = MakeScene();
  const auto path = dir / "h.png";
  WriteHeatmapPng(path, scene.surface, scene.grid, {});
  const RgbImage expected = RenderHeatmap(scene.surface, scene.grid, {});
  int width = 0;
  int height = 0;
  int channels = 0;
  const std::unique_ptr<unsigned char, decltype(&stbi_image_free)> pixels(
      stbi_load(path.c_str(), &width, &height, &channels, 3), &stbi_image_free);
  ASSERT_NE(pixels, nullptr);
  EXPECT_EQ(width, expected.width);
  EXPECT_EQ(height, expected.height);
  EXPECT_EQ(channels, 3);
  EXPECT_TRUE(std::equal(expected.pixels.begin(), expected.pixels.end(), pixels.get()));
  EXPECT_FALSE(std::filesystem::exists(dir / "h.png.tmp"));
}

TEST(WriteHeatmapPng, UnwritablePathIsAnIoError) {
  const TempDir dir;
  const Scene scene = MakeScene();
  EXPECT_THROW(WriteHeatmapPng(dir / "missing" / "h.png", scene.surface, scene.grid, {}), IoError);
}

}  // namespace
}  // namespace fcmi::io
