// Every way a map file can be wrong gives a MapError with one line naming file and problem.

#include <gtest/gtest.h>

#include <string>

#include "fcmi/io/map_io.hpp"
#include "map_error_of.hpp"
#include "test_util.hpp"

namespace fcmi::io {
namespace {

namespace fs = std::filesystem;
using testing::MapErrorOf;
using testing::TempDir;

class MapErrorTest : public ::testing::Test {
 protected:
  void SetUp() override { testing::WritePng8(dir_ / "ok.png", 2, 2, 1, {0, 255, 255, 0}); }

  // The error from loading a YAML file with the given text; checks the common form.
  std::string YamlError(const std::string& text) {
    const fs::path path = dir_ / "bad.yaml";
    testing::WriteFile(path, text);
    std::string message = MapErrorOf([&] { return LoadMapYaml(path); });
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
    EXPECT_NE(message.find(path.string()), std::string::npos) << message;
    return message;
  }

  // The error from loading a YAML file and its image.
  std::string YamlImageError(const std::string& text) {
    const fs::path path = dir_ / "image.yaml";
    testing::WriteFile(path, text);
    return MapErrorOf([&] { return LoadMap(path); });
  }

  TempDir dir_;
};

constexpr const char* kGood = "image: ok.png\nresolution: 0.1\norigin: [0, 0, 0]\n";

TEST_F(MapErrorTest, GoodFileLoads) {
  testing::WriteFile(dir_ / "good.yaml", kGood);
  EXPECT_EQ(LoadMapYaml(dir_ / "good.yaml").width(), 2);
}

TEST_F(MapErrorTest, MissingFile) {
  const fs::path path = dir_ / "absent.yaml";
  const std::string message = MapErrorOf([&] { return LoadMapYaml(path); });
  EXPECT_NE(message.find(path.string()), std::string::npos);
  EXPECT_NE(message.find("not found"), std::string::npos);
  EXPECT_NE(MapErrorOf([&] { return LoadMap(path); }).find("not found"), std::string::npos);
}

TEST_F(MapErrorTest, DirectoryInsteadOfFile) {
  fs::create_directories(dir_ / "d.yaml");
  EXPECT_NE(MapErrorOf([&] { return LoadMapYaml(dir_ / "d.yaml"); }).find("is a directory"),
            std::string::npos);
  fs::create_directories(dir_ / "d.npy");
  EXPECT_NE(MapErrorOf([&] { return LoadMap(dir_ / "d.npy"); }).find("is a directory"),
            std::string::npos);
}

// The image key naming a directory, or a Netpbm variant the decoder does not read, says so.
TEST_F(MapErrorTest, ImageThatIsADirectoryOrAsciiPgm) {
  EXPECT_NE(YamlImageError("image: .\nresolution: 1\norigin: [0, 0, 0]\n")
                .find("map image is a directory"),
            std::string::npos);
  testing::WriteFile(dir_ / "ascii.pgm", "P2\n2 1\n255\n0 255\n");
  EXPECT_NE(YamlImageError("image: ascii.pgm\nresolution: 1\norigin: [0, 0, 0]\n")
                .find("ASCII (P2) PGM is not supported; convert it to binary PGM (P5)"),
            std::string::npos);
}

// A path that cannot be looked up gives the system's reason, not "not found".
TEST_F(MapErrorTest, UnreachablePathGivesTheReason) {
  const fs::path long_name = dir_ / (std::string(300, 'n') + ".yaml");
  EXPECT_NE(MapErrorOf([&] { return LoadMap(long_name); }).find("File name too long"),
            std::string::npos);
  testing::WriteFile(dir_ / "file", "x");
  EXPECT_NE(MapErrorOf([&] { return LoadMap(dir_ / "file" / "m.npy"); }).find("Not a directory"),
            std::string::npos);
}

TEST_F(MapErrorTest, InvalidYamlSyntax) {
  EXPECT_NE(YamlError("image: [ok.png\nresolution: 0.1\n").find("invalid YAML"), std::string::npos);
  EXPECT_NE(YamlError("image: ok.png\n  resolution: : 0.1\n\t- x").find("invalid YAML"),
            std::string::npos);
}

TEST_F(MapErrorTest, NotAMapping) {
  EXPECT_NE(YamlError("").find("not a map_server YAML"), std::string::npos);
  EXPECT_NE(YamlError("just some text\n").find("not a map_server YAML"), std::string::npos);
  EXPECT_NE(YamlError("- 1\n- 2\n").find("not a map_server YAML"), std::string::npos);
}

TEST_F(MapErrorTest, MissingKeys) {
  EXPECT_NE(YamlError("resolution: 0.1\norigin: [0, 0, 0]\n").find("missing key 'image'"),
            std::string::npos);
  EXPECT_NE(YamlError("image: ok.png\norigin: [0, 0, 0]\n").find("missing key 'resolution'"),
            std::string::npos);
  EXPECT_NE(YamlError("image: ok.png\nresolution: 0.1\n").find("missing key 'origin'"),
            std::string::npos);
  EXPECT_NE(YamlError("image:\nresolution: 0.1\norigin: [0, 0, 0]\n").find("'image'"),
            std::string::npos);
}

TEST_F(MapErrorTest, BadResolution) {
  for (const char* value : {"abc", "-1", "0", ".nan", ".inf", "[1]"}) {
    SCOPED_TRACE(value);
    const std::string message =
        YamlError(std::string("image: ok.png\norigin: [0, 0, 0]\nresolution: ") + value + "\n");
    EXPECT_NE(message.find("'resolution'"), std::string::npos) << message;
  }
}

TEST_F(MapErrorTest, BadOrigin) {
  for (const char* value : {"[0, 0]", "[0, 0, 0, 0]", "[a, 0, 0]", "5", "{x: 1}"}) {
    SCOPED_TRACE(value);
    const std::string message =
        YamlError(std::string("image: ok.png\nresolution: 0.1\norigin: ") + value + "\n");
    EXPECT_NE(message.find("origin"), std::string::npos) << message;
  }
}

TEST_F(MapErrorTest, BadMode) {
  const std::string message = YamlError(std::string(kGood) + "mode: fancy\n");
  EXPECT_NE(message.find("'mode' must be trinary, scale or raw"), std::string::npos) << message;
  EXPECT_NE(message.find("fancy"), std::string::npos) << message;
}

TEST_F(MapErrorTest, BadNegate) {
  EXPECT_NE(YamlError(std::string(kGood) + "negate: 2\n").find("'negate'"), std::string::npos);
  EXPECT_NE(YamlError(std::string(kGood) + "negate: maybe\n").find("'negate'"), std::string::npos);
}

TEST_F(MapErrorTest, BadThresholds) {
  EXPECT_NE(YamlError(std::string(kGood) + "occupied_thresh: 1.5\n").find("'occupied_thresh'"),
            std::string::npos);
  EXPECT_NE(YamlError(std::string(kGood) + "free_thresh: -0.1\n").find("'free_thresh'"),
            std::string::npos);
  EXPECT_NE(YamlError(std::string(kGood) + "free_thresh: high\n").find("'free_thresh'"),
            std::string::npos);
  EXPECT_NE(YamlError(std::string(kGood) + "occupied_thresh: 0.3\nfree_thresh: 0.4\n")
                .find("must not exceed"),
            std::string::npos);
}

TEST_F(MapErrorTest, ImageNotFound) {
  testing::WriteFile(dir_ / "m.yaml", "image: nowhere.png\nresolution: 0.1\norigin: [0, 0, 0]\n");
  const std::string message = MapErrorOf([&] { return LoadMapYaml(dir_ / "m.yaml"); });
  EXPECT_NE(message.find((dir_ / "nowhere.png").string()), std::string::npos) << message;
  EXPECT_NE(message.find("not found"), std::string::npos) << message;
}

TEST_F(MapErrorTest, CorruptAndTruncatedImages) {
  testing::WriteFile(dir_ / "garbage.png", "this is not an image at all");
  const std::string png = testing::ReadFile(dir_ / "ok.png");
  testing::WriteFile(dir_ / "truncated.png", png.substr(0, png.size() / 2));
  testing::WriteFile(dir_ / "empty.pgm", "");
  testing::WriteFile(dir_ / "short.pgm", "P5\n4 4\n255\nab");
  for (const char* image : {"garbage.png", "truncated.png", "empty.pgm", "short.pgm"}) {
    SCOPED_TRACE(image);
    testing::WriteFile(dir_ / "m.yaml",
                       std::string("image: ") + image + "\nresolution: 0.1\norigin: [0, 0, 0]\n");
    const std::string message = MapErrorOf([&] { return LoadMapYaml(dir_ / "m.yaml"); });
    EXPECT_NE(message.find("cannot decode"), std::string::npos) << message;
    EXPECT_NE(message.find(image), std::string::npos) << message;
    EXPECT_EQ(message.find('\n'), std::string::npos) << message;
  }
}

// A few header bytes must not make the decoder allocate gigabytes: a header with no whitespace
// after maxval (which the image decoder would accept), a short one, and dimensions past the
// loader's limit are refused before decoding.
TEST_F(MapErrorTest, HugeDeclaredImagesAreRefusedBeforeDecoding) {
  testing::WriteFile(dir_ / "sloppy.pgm", std::string("P5\n30000\n30000\n2\x1a"
                                                      "5\n2\x1a"));
  testing::WriteFile(dir_ / "short.pgm", "P5\n5000 5000\n255\nabc");
  testing::WriteFile(dir_ / "huge.pgm", "P5\n9000 9000\n255\n" + std::string(64, 'x'));
  for (const char* image : {"sloppy.pgm", "short.pgm", "huge.pgm"}) {
    SCOPED_TRACE(image);
    testing::WriteFile(dir_ / "m.yaml",
                       std::string("image: ") + image + "\nresolution: 0.1\norigin: [0, 0, 0]\n");
    const std::string message = MapErrorOf([&] { return LoadMapYaml(dir_ / "m.yaml"); });
    EXPECT_NE(message.find(image), std::string::npos) << message;
    EXPECT_TRUE(message.find("pixels") != std::string::npos ||
                message.find("truncated") != std::string::npos ||
                message.find("not a valid PGM/PPM image") != std::string::npos)
        << message;
  }
}

TEST_F(MapErrorTest, BadResolutionOverride) {
  testing::WriteFile(dir_ / "good.yaml", kGood);
  MapLoadOptions options;
  options.resolution_override = -1.0;
  EXPECT_NE(MapErrorOf([&] { return LoadMapYaml(dir_ / "good.yaml", options); }).find("resolution"),
            std::string::npos);
}

TEST_F(MapErrorTest, UnknownExtension) {
  testing::WriteFile(dir_ / "map.txt", kGood);
  const std::string message = MapErrorOf([&] { return LoadMap(dir_ / "map.txt"); });
  EXPECT_NE(message.find("unrecognised map format '.txt'"), std::string::npos) << message;
}

}  // namespace
}  // namespace fcmi::io
