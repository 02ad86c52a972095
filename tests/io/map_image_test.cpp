// map_server pixel rules on small generated images, where every expected value is known.

#include <gtest/gtest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "fcmi/io/map_io.hpp"
#include "map_error_of.hpp"
#include "test_util.hpp"

namespace fcmi::io {
namespace {

namespace fs = std::filesystem;
using testing::TempDir;

constexpr float kUnknown = OccupancyGrid::kUnknown;

class MapImageTest : public ::testing::Test {
 protected:
  // A YAML file next to the image, with `extra` lines appended.
  fs::path Yaml(const std::string& image, const std::string& extra = "") {
    fs::path path = dir_ / "map.yaml";
    testing::WriteFile(path, "image: " + image + "\nresolution: 0.1\norigin: [0, 0, 0]\n" + extra);
    return path;
  }

  OccupancyGrid LoadGrey(int width, int height, const std::vector<std::uint8_t>& pixels,
                         const std::string& extra) {
    testing::WritePng8(dir_ / "map.png", width, height, 1, pixels);
    return LoadMapYaml(Yaml("map.png", extra));
  }

  TempDir dir_;
};

// Top image row [0 255 255], bottom row [255 255 0]: the black top-left pixel is cell (0, 1)
// and the black bottom-right pixel is cell (2, 0).
TEST_F(MapImageTest, TopImageRowIsTheLastGridRow) {
  const OccupancyGrid grid = LoadGrey(3, 2, {0, 255, 255, 255, 255, 0}, "");
  ASSERT_EQ(grid.width(), 3);
  ASSERT_EQ(grid.height(), 2);
  EXPECT_EQ(grid.at(0, 1), 1.0F);
  EXPECT_EQ(grid.at(1, 1), 0.0F);
  EXPECT_EQ(grid.at(2, 1), 0.0F);
  EXPECT_EQ(grid.at(0, 0), 0.0F);
  EXPECT_EQ(grid.at(2, 0), 1.0F);
  // Row-major with index y * width + x.
  EXPECT_EQ(grid.cells()[1 * 3 + 0], 1.0F);
  EXPECT_EQ(grid.cells()[0 * 3 + 2], 1.0F);
}

TEST_F(MapImageTest, NegateSwapsBlackAndWhite) {
  const OccupancyGrid grid = LoadGrey(2, 1, {0, 255}, "negate: 1\n");
  EXPECT_EQ(grid.at(0, 0), 0.0F);
  EXPECT_EQ(grid.at(1, 0), 1.0F);
}

// Default thresholds 0.65 / 0.196: p = (255 - v) / 255 is occupied above 0.65 (v <= 89) and
// free below 0.196 (v >= 206); 90 and 205 fall between and are unknown.
TEST_F(MapImageTest, TrinaryDefaultsAndStrictThresholds) {
  const OccupancyGrid grid = LoadGrey(6, 1, {0, 89, 90, 205, 206, 255}, "");
  const std::vector<float> expected = {1.0F, 1.0F, kUnknown, kUnknown, 0.0F, 0.0F};
  EXPECT_EQ(std::vector<float>(grid.cells().begin(), grid.cells().end()), expected);
}

TEST_F(MapImageTest, TrinaryWithExplicitThresholds) {
  const OccupancyGrid grid =
      LoadGrey(4, 1, {50, 52, 203, 205}, "mode: trinary\noccupied_thresh: 0.8\nfree_thresh: 0.2\n");
  // p = 205/255 = 0.804, 203/255 = 0.796, 52/255 = 0.204, 50/255 = 0.196.
  const std::vector<float> expected = {1.0F, kUnknown, kUnknown, 0.0F};
  EXPECT_EQ(std::vector<float>(grid.cells().begin(), grid.cells().end()), expected);
}

// Scale mode maps [free, occupied] linearly onto [0, 1]; outside it is trinary.
TEST_F(MapImageTest, ScaleBetweenThresholds) {
  const OccupancyGrid grid =
      LoadGrey(4, 1, {0, 128, 230, 255}, "mode: scale\noccupied_thresh: 0.8\nfree_thresh: 0.2\n");
  EXPECT_EQ(grid.at(0, 0), 1.0F);
  EXPECT_NEAR(grid.at(1, 0), (127.0 / 255.0 - 0.2) / 0.6, 1e-6);
  EXPECT_EQ(grid.at(2, 0), 0.0F);  // p = 25/255 < 0.2
  EXPECT_EQ(grid.at(3, 0), 0.0F);
}

TEST_F(MapImageTest, ScaleWithFullRangeKeepsTheProbability) {
  const OccupancyGrid grid =
      LoadGrey(3, 1, {0, 100, 255}, "mode: scale\noccupied_thresh: 1\nfree_thresh: 0\n");
  EXPECT_EQ(grid.at(0, 0), 1.0F);
  EXPECT_NEAR(grid.at(1, 0), 155.0 / 255.0, 1e-6);
  EXPECT_EQ(grid.at(2, 0), 0.0F);
}

TEST_F(MapImageTest, ScaleWithNegate) {
  const OccupancyGrid grid =
      LoadGrey(2, 1, {51, 255}, "mode: scale\nnegate: 1\noccupied_thresh: 1\nfree_thresh: 0\n");
  EXPECT_NEAR(grid.at(0, 0), 51.0 / 255.0, 1e-6);
  EXPECT_EQ(grid.at(1, 0), 1.0F);
}

// Raw: the pixel value is a percentage; above 100 is unknown; negate does not apply.
TEST_F(MapImageTest, RawPercentages) {
  const std::vector<std::uint8_t> pixels = {0, 37, 100, 101, 255};
  const std::vector<float> expected = {0.0F, 0.37F, 1.0F, kUnknown, kUnknown};
  for (const char* negate : {"0", "1"}) {
    SCOPED_TRACE(negate);
    const OccupancyGrid grid =
        LoadGrey(5, 1, pixels, std::string("mode: raw\nnegate: ") + negate + "\n");
    ASSERT_EQ(grid.cells().size(), expected.size());
    for (std::size_t i = 0; i < expected.size(); ++i) {
      EXPECT_FLOAT_EQ(grid.cells()[i], expected[i]) << i;
    }
  }
}

// 16-bit samples are read by their high byte: 0x12FF is 18 (rounding v / 257 would give 19)
// and 0x59FF is 89, on the occupied side of 0.65 (rounding would give 90, unknown).
TEST_F(MapImageTest, SixteenBitPngUsesTheHighByte) {
  testing::WritePng16(dir_ / "map16.png", 4, 1, {0x12FF, 0x59FF, 0x5A00, 0xFF01});
  const OccupancyGrid scale =
      LoadMapYaml(Yaml("map16.png", "mode: scale\noccupied_thresh: 1\nfree_thresh: 0\n"));
  EXPECT_NEAR(scale.at(0, 0), 237.0 / 255.0, 1e-6);
  const OccupancyGrid trinary = LoadMapYaml(Yaml("map16.png"));
  EXPECT_EQ(trinary.at(0, 0), 1.0F);
  EXPECT_EQ(trinary.at(1, 0), 1.0F);
  EXPECT_EQ(trinary.at(2, 0), kUnknown);
  EXPECT_EQ(trinary.at(3, 0), 0.0F);
}

TEST_F(MapImageTest, SixteenBitPgmUsesTheHighByte) {
  testing::WritePgm(dir_ / "map16.pgm", 2, 2, 65535, {0x0080, 0xFFFF, 0x64FF, 0x6500});
  const OccupancyGrid grid = LoadMapYaml(Yaml("map16.pgm", "mode: raw\n"));
  // Top row (0x0080, 0xFFFF) is grid row 1; bottom row (0x64FF, 0x6500) is grid row 0.
  EXPECT_FLOAT_EQ(grid.at(0, 1), 0.0F);
  EXPECT_EQ(grid.at(1, 1), kUnknown);
  EXPECT_FLOAT_EQ(grid.at(0, 0), 1.0F);  // 0x64 = 100
  EXPECT_EQ(grid.at(1, 0), kUnknown);    // 0x65 = 101
}

TEST_F(MapImageTest, EightBitPgm) {
  testing::WritePgm(dir_ / "map.pgm", 3, 1, 255, {0, 205, 254});
  const OccupancyGrid grid = LoadMapYaml(Yaml("map.pgm"));
  EXPECT_EQ(grid.at(0, 0), 1.0F);
  EXPECT_EQ(grid.at(1, 0), kUnknown);
  EXPECT_EQ(grid.at(2, 0), 0.0F);
}

// Samples are read relative to the white level: a PGM with maxval 100 (or 1023 in 16 bits)
// reads as the same map as one with maxval 255.
TEST_F(MapImageTest, PgmSamplesAreScaledToTheirMaxval) {
  testing::WritePgm(dir_ / "full.pgm", 3, 1, 255, {0, 205, 254});
  const OccupancyGrid full = LoadMapYaml(Yaml("full.pgm"));
  testing::WritePgm(dir_ / "m100.pgm", 3, 1, 100, {0, 80, 100});
  const OccupancyGrid m100 = LoadMapYaml(Yaml("m100.pgm"));
  testing::WritePgm(dir_ / "m1023.pgm", 3, 1, 1023, {0, 822, 1023});
  const OccupancyGrid m1023 = LoadMapYaml(Yaml("m1023.pgm"));
  for (int x = 0; x < 3; ++x) {
    EXPECT_EQ(m100.at(x, 0), full.at(x, 0)) << x;
    EXPECT_EQ(m1023.at(x, 0), full.at(x, 0)) << x;
  }
  EXPECT_EQ(m100.at(2, 0), 0.0F);  // white is free
}

// Comments of any length, ended by a line feed or a carriage return, change nothing: the
// maxval scaling and the 16-bit byte order still apply (they used to be skipped silently
// when the header did not fit the first 4 KB or a comment ended at '\r').
TEST_F(MapImageTest, PgmHeaderCommentsOfAnyKindChangeNothing) {
  const std::string samples8{0, 80, 100};
  const std::string samples16{0, 0, 3, 54, 3, static_cast<char>(0xFF)};  // 0, 822, 1023
  testing::WritePgm(dir_ / "plain.pgm", 3, 1, 100, {0, 80, 100});
  const OccupancyGrid plain = LoadMapYaml(Yaml("plain.pgm"));
  const std::string long_comment = "#" + std::string(5000, 'x') + "\n";
  const std::pair<const char*, std::string> files[] = {
      {"long.pgm", "P5\n" + long_comment + "3 1\n100\n" + samples8},
      {"cr.pgm", "P5\r# made on a robot\r3 1\r100\r" + samples8},
      {"long16.pgm", "P5\n" + long_comment + "3 1\n1023\n" + samples16},
  };
  for (const auto& [name, bytes] : files) {
    SCOPED_TRACE(name);
    testing::WriteFile(dir_ / name, bytes);
    const OccupancyGrid grid = LoadMapYaml(Yaml(name));
    ASSERT_EQ(grid.width(), 3);
    for (int x = 0; x < 3; ++x) EXPECT_EQ(grid.at(x, 0), plain.at(x, 0)) << x;
  }
  EXPECT_EQ(plain.at(2, 0), 0.0F);  // white is free
}

// A P5/P6 header this loader cannot read is refused, never decoded without its corrections.
TEST_F(MapImageTest, MalformedPgmHeadersAreRefused) {
  const std::pair<const char*, std::string> files[] = {
      {"digits.pgm", "P5\n99999999999 1\n255\n" + std::string(8, 'x')},
      {"nomaxval.pgm", "P5\n2 1\n# no maxval\n"},
      {"zero.pgm", "P5\n0 1\n255\n"},
      {"glued.pgm", "P5\n2 1\n255x" + std::string(2, 'x')},
  };
  for (const auto& [name, bytes] : files) {
    SCOPED_TRACE(name);
    testing::WriteFile(dir_ / name, bytes);
    const std::string message = testing::MapErrorOf([&] { return LoadMapYaml(Yaml(name)); });
    EXPECT_NE(message.find("not a valid PGM/PPM image"), std::string::npos) << message;
  }
}

// Other formats the image decoder knows (JPEG, BMP, GIF, ...) are refused, by their content.
TEST_F(MapImageTest, ImagesOtherThanPngAndPgmAreRefused) {
  testing::WriteFile(dir_ / "photo.pgm", std::string("\xFF\xD8\xFF\xE0") + std::string(64, 'x'));
  testing::WriteFile(dir_ / "map.bmp", "BM" + std::string(64, '\0'));
  for (const char* name : {"photo.pgm", "map.bmp"}) {
    SCOPED_TRACE(name);
    const std::string message = testing::MapErrorOf([&] { return LoadMapYaml(Yaml(name)); });
    EXPECT_NE(message.find("neither a PNG nor a binary PGM/PPM"), std::string::npos) << message;
  }
}

TEST_F(MapImageTest, PgmMaxvalZeroIsRejected) {
  testing::WritePgm(dir_ / "zero.pgm", 2, 1, 0, {0, 0});
  EXPECT_THROW((void)LoadMapYaml(Yaml("zero.pgm")), MapError);
}

// Alpha 0 means unknown whatever the colour; any other alpha leaves the colour in charge.
TEST_F(MapImageTest, GreyAlphaZeroIsUnknown) {
  testing::WritePng8(dir_ / "ga.png", 4, 1, 2, {0, 0, 0, 255, 0, 128, 255, 0});
  for (const char* mode : {"trinary", "scale", "raw"}) {
    SCOPED_TRACE(mode);
    const OccupancyGrid grid = LoadMapYaml(Yaml("ga.png", std::string("mode: ") + mode + "\n"));
    EXPECT_EQ(grid.at(0, 0), kUnknown);
    EXPECT_NE(grid.at(1, 0), kUnknown);
    EXPECT_NE(grid.at(2, 0), kUnknown);
    EXPECT_EQ(grid.at(3, 0), kUnknown);
  }
  const OccupancyGrid trinary = LoadMapYaml(Yaml("ga.png"));
  EXPECT_EQ(trinary.at(1, 0), 1.0F);
  EXPECT_EQ(trinary.at(2, 0), 1.0F);
}

// RGB channels are averaged: (30, 60, 90) -> 60 -> p = 195/255; alpha 0 is unknown.
TEST_F(MapImageTest, RgbAndRgbaAverageTheColourChannels) {
  testing::WritePng8(dir_ / "rgb.png", 2, 1, 3, {30, 60, 90, 250, 255, 254});
  const OccupancyGrid rgb = LoadMapYaml(Yaml("rgb.png",
                                             "mode: scale\noccupied_thresh: 1\n"
                                             "free_thresh: 0\n"));
  EXPECT_NEAR(rgb.at(0, 0), 195.0 / 255.0, 1e-6);
  EXPECT_NEAR(rgb.at(1, 0), 2.0 / 255.0, 1e-6);
  testing::WritePng8(dir_ / "rgba.png", 2, 1, 4, {0, 0, 0, 0, 0, 0, 0, 255});
  const OccupancyGrid rgba = LoadMapYaml(Yaml("rgba.png"));
  EXPECT_EQ(rgba.at(0, 0), kUnknown);
  EXPECT_EQ(rgba.at(1, 0), 1.0F);
}

TEST_F(MapImageTest, ImagePathIsRelativeToTheYamlDirectory) {
  fs::create_directories(dir_ / "maps" / "images");
  testing::WritePng8(dir_ / "maps" / "images" / "a.png", 1, 1, 1, {0});
  testing::WriteFile(dir_ / "maps" / "a.yaml",
                     "image: images/a.png\nresolution: 0.25\norigin: [1.5, -2.0, 0.3]\n");
  const OccupancyGrid grid = LoadMapYaml(dir_ / "maps" / "a.yaml");
  EXPECT_EQ(grid.at(0, 0), 1.0F);
  EXPECT_DOUBLE_EQ(grid.geometry().resolution, 0.25);
  EXPECT_DOUBLE_EQ(grid.geometry().origin.x, 1.5);
  EXPECT_DOUBLE_EQ(grid.geometry().origin.y, -2.0);
  EXPECT_DOUBLE_EQ(grid.geometry().origin.yaw, 0.3);
}

TEST_F(MapImageTest, AbsoluteImagePath) {
  testing::WritePng8(dir_ / "abs.png", 1, 1, 1, {255});
  fs::create_directories(dir_ / "elsewhere");
  testing::WriteFile(dir_ / "elsewhere" / "b.yml", "image: " + (dir_ / "abs.png").string() +
                                                       "\nresolution: 1\norigin: [0, 0, 0]\n");
  const OccupancyGrid grid = LoadMap(dir_ / "elsewhere" / "b.yml");
  EXPECT_EQ(grid.at(0, 0), 0.0F);
}

TEST_F(MapImageTest, NegateAcceptsBooleans) {
  EXPECT_EQ(LoadGrey(1, 1, {0}, "negate: true\n").at(0, 0), 0.0F);
  EXPECT_EQ(LoadGrey(1, 1, {0}, "negate: false\n").at(0, 0), 1.0F);
}

}  // namespace
}  // namespace fcmi::io
