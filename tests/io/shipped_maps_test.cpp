// Loads every map shipped in data/maps and checks it against facts read from the files
// themselves: sizes from the image headers, metadata as written in the YAML, and the pixel
// histograms of the images (counted once with an image viewer's pixel statistics).

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <string>

#include "fcmi/io/map_io.hpp"
#include "test_util.hpp"

namespace fcmi::io {
namespace {

namespace fs = std::filesystem;
using testing::ImageSize;

const fs::path kMaps = FCMI_MAPS_DIR;

struct ShippedMap {
  const char* yaml;
  const char* image;
  double resolution;
  Origin origin;
};

const ShippedMap kShipped[] = {
    {"bucket.yaml", "bucket.png", 0.5, {0, 0, 0}},
    {"classroom_incomplete.yaml", "classroom_incomplete.png", 0.03, {0, 0, 0}},
    {"classroom_incomplete_small.yaml", "classroom_incomplete_small.png", 1.0, {0, 0, 0}},
    {"cubicles.yaml", "cubicles.png", 0.01, {0, 0, 0}},
    {"depot.yaml", "depot.pgm", 0.05, {0, 0, 0}},
    {"tb3_sandbox.yaml", "tb3_sandbox.pgm", 0.05, {-10, -10, 0}},
};

ImageSize HeaderSize(const fs::path& image) {
  return image.extension() == ".pgm" ? testing::PgmHeaderSize(image)
                                     : testing::PngHeaderSize(image);
}

// Cell values rounded to 1/10000, so that probabilities like 136/255 can be keys.
std::map<long, int> Histogram(const OccupancyGrid& grid) {
  std::map<long, int> histogram;
  for (const float v : grid.cells()) {
    ++histogram[OccupancyGrid::IsUnknown(v) ? -1 : std::lround(v * 10000.0)];
  }
  return histogram;
}

long Key(double p) { return std::lround(p * 10000.0); }

TEST(ShippedMaps, SizeResolutionAndOriginMatchTheFiles) {
  for (const ShippedMap& map : kShipped) {
    SCOPED_TRACE(map.yaml);
    const OccupancyGrid grid = LoadMapYaml(kMaps / map.yaml);
    const ImageSize size = HeaderSize(kMaps / map.image);
    EXPECT_EQ(grid.width(), size.width);
    EXPECT_EQ(grid.height(), size.height);
    EXPECT_DOUBLE_EQ(grid.geometry().resolution, map.resolution);
    EXPECT_DOUBLE_EQ(grid.geometry().origin.x, map.origin.x);
    EXPECT_DOUBLE_EQ(grid.geometry().origin.y, map.origin.y);
    EXPECT_DOUBLE_EQ(grid.geometry().origin.yaw, map.origin.yaw);
  }
}

TEST(ShippedMaps, LoadMapDispatchesYaml) {
  const OccupancyGrid grid = LoadMap(kMaps / "depot.yaml");
  EXPECT_EQ(grid.width(), 604);
  EXPECT_EQ(grid.height(), 307);
}

TEST(ShippedMaps, ReadMapYamlResolvesTheImageAndReadsEveryField) {
  const MapYaml depot = ReadMapYaml(kMaps / "depot.yaml");
  EXPECT_EQ(depot.image, kMaps / "depot.pgm");
  EXPECT_EQ(depot.mode, MapMode::kTrinary);
  EXPECT_DOUBLE_EQ(depot.occupied_thresh, 0.65);
  EXPECT_DOUBLE_EQ(depot.free_thresh, 0.25);
  EXPECT_FALSE(depot.negate);
  const MapYaml tb3 = ReadMapYaml(kMaps / "tb3_sandbox.yaml");
  EXPECT_EQ(tb3.mode, MapMode::kTrinary);  // no mode key: the default
  EXPECT_DOUBLE_EQ(tb3.free_thresh, 0.196);
  const MapYaml cubicles = ReadMapYaml(kMaps / "cubicles.yaml");
  EXPECT_EQ(cubicles.mode, MapMode::kScale);
  EXPECT_DOUBLE_EQ(cubicles.occupied_thresh, 1.0);
  EXPECT_DOUBLE_EQ(cubicles.free_thresh, 0.0);
}

// depot.pgm holds 0 (5947 px), 205 (8894 px) and 254 (170587 px); free_thresh is 0.25, so
// 205 -> p = 50/255 = 0.196 is free, and 0 -> p = 1 is occupied.
TEST(ShippedMaps, DepotTrinary) {
  const auto histogram = Histogram(LoadMapYaml(kMaps / "depot.yaml"));
  const std::map<long, int> expected = {{Key(1.0), 5947}, {Key(0.0), 8894 + 170587}};
  EXPECT_EQ(histogram, expected);
}

// tb3_sandbox.pgm holds 0 (870 px), 205 (138683 px) and 254 (7903 px). With free_thresh
// 0.196, p = 50/255 = 0.19608 is not below it: 205 is unknown, as in map_server.
TEST(ShippedMaps, Tb3SandboxTrinaryThresholdIsStrict) {
  const auto histogram = Histogram(LoadMapYaml(kMaps / "tb3_sandbox.yaml"));
  const std::map<long, int> expected = {{-1, 138683}, {Key(1.0), 870}, {Key(0.0), 7903}};
  EXPECT_EQ(histogram, expected);
}

// bucket.png is 16-bit grey whose high bytes are 0 (140 px), 119 (2800 px), 255 (3360 px);
// its low bytes differ from the high bytes, so reading anything but the high byte shows.
// Scale mode with thresholds 1 and 0 keeps p = (255 - v) / 255.
TEST(ShippedMaps, BucketSixteenBitScale) {
  const auto histogram = Histogram(LoadMapYaml(kMaps / "bucket.yaml"));
  const std::map<long, int> expected = {
      {Key(1.0), 140}, {Key(136.0 / 255.0), 2800}, {Key(0.0), 3360}};
  EXPECT_EQ(histogram, expected);
}

// cubicles.png is 16-bit grey + alpha, fully opaque: high bytes 0 (11320 px), 121 (43352),
// 254 (869) and 255 (34459); no cell may be unknown.
TEST(ShippedMaps, CubiclesGreyAlphaOpaqueHasNoUnknownCells) {
  const auto histogram = Histogram(LoadMapYaml(kMaps / "cubicles.yaml"));
  const std::map<long, int> expected = {
      {Key(1.0), 11320}, {Key(134.0 / 255.0), 43352}, {Key(1.0 / 255.0), 869}, {Key(0.0), 34459}};
  EXPECT_EQ(histogram, expected);
}

// classroom_incomplete.png's top-left pixel is 238 and its bottom-left pixel 127: the top
// image row is the last grid row.
TEST(ShippedMaps, ClassroomIsFlippedVertically) {
  const OccupancyGrid grid = LoadMapYaml(kMaps / "classroom_incomplete.yaml");
  EXPECT_NEAR(grid.at(0, grid.height() - 1), 17.0 / 255.0, 1e-6);
  EXPECT_NEAR(grid.at(0, 0), 128.0 / 255.0, 1e-6);
}

TEST(ShippedMaps, ResolutionOverrideReplacesTheYamlValue) {
  MapLoadOptions options;
  options.resolution_override = 1.0;
  options.origin_override = Origin{2.0, 3.0, 0.5};
  const OccupancyGrid grid = LoadMapYaml(kMaps / "cubicles.yaml", options);
  EXPECT_DOUBLE_EQ(grid.geometry().resolution, 1.0);
  EXPECT_DOUBLE_EQ(grid.geometry().origin.x, 2.0);
  EXPECT_DOUBLE_EQ(grid.geometry().origin.y, 3.0);
  EXPECT_DOUBLE_EQ(grid.geometry().origin.yaw, 0.5);
}

}  // namespace
}  // namespace fcmi::io
