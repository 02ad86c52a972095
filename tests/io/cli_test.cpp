// Runs the real fcmi binary on shipped and generated maps and checks exit codes and outputs.

#include <gtest/gtest.h>
#include <stb/stb_image.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "test_util.hpp"

namespace fcmi::io {
namespace {

namespace fs = std::filesystem;
using testing::JsonNumbers;
using testing::TempDir;

const fs::path kMaps = FCMI_MAPS_DIR;
const fs::path kFcmi = fs::path(FCMI_BIN_DIR) / "fcmi";

using RunResult = testing::CommandResult;

class CliTest : public ::testing::Test {
 protected:
  // Runs `fcmi <args>` with stdout and stderr captured in files.
  RunResult Fcmi(const std::vector<std::string>& args) {
    return testing::RunCommand(kFcmi, args, dir_.path());
  }

  // A failure: the expected status and exactly one "fcmi: error:" line on stderr.
  void ExpectError(const std::vector<std::string>& args, int status,
                   const std::string& fragment = "") {
    const RunResult run = Fcmi(args);
    std::string all;
    for (const std::string& arg : args) {
      all += arg + " ";
    }
    SCOPED_TRACE(all);
    EXPECT_EQ(run.status, status) << run.err;
    EXPECT_EQ(run.err.rfind("fcmi: error: ", 0), 0U) << run.err;
    EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
    EXPECT_EQ(run.err.back(), '\n');
    EXPECT_NE(run.err.find(fragment), std::string::npos) << run.err;
  }

  fs::path Npy(const std::string& name, const std::string& bytes) {
    testing::WriteFile(dir_ / name, bytes);
    return dir_ / name;
  }

  TempDir dir_;
};

std::string Dict(const std::string& descr, const std::string& shape, bool fortran = false) {
  return "{'descr': '" + descr + "', 'fortran_order': " + (fortran ? "True" : "False") +
         ", 'shape': " + shape + ", }\n";
}

void ExpectValidSurface(const fs::path& path, std::size_t height, std::size_t width) {
  const testing::SimpleNpy npy = testing::ParseNpyFloat32(testing::ReadFile(path));
  ASSERT_EQ(npy.shape, (std::vector<std::size_t>{height, width}));
  ASSERT_EQ(npy.values.size(), height * width);
  float max = 0.0F;
  for (const float v : npy.values) {
    ASSERT_TRUE(std::isfinite(v));
    ASSERT_GE(v, 0.0F);
    max = std::max(max, v);
  }
  EXPECT_GT(max, 0.0F);
}

testing::ImageSize DecodedPngSize(const fs::path& path) {
  int width = 0;
  int height = 0;
  int channels = 0;
  EXPECT_EQ(stbi_info(path.c_str(), &width, &height, &channels), 1) << path;
  return {width, height};
}

TEST_F(CliTest, HelpDocumentsEveryOption) {
  const RunResult top = Fcmi({"--help"});
  EXPECT_EQ(top.status, 0);
  EXPECT_NE(top.out.find("compute"), std::string::npos);
  const RunResult help = Fcmi({"compute", "--help"});
  EXPECT_EQ(help.status, 0);
  EXPECT_TRUE(help.err.empty()) << help.err;
  for (const char* text : {"--beams",
                           "--ln-lambda",
                           "--unknown-prior",
                           "--semantics",
                           "--threads",
                           "--precision",
                           "--rays-per-cell",
                           "--resolution",
                           "--out",
                           "--png",
                           "--top",
                           "--min-separation",
                           "--clearance",
                           "--candidates",
                           "--conditioned",
                           "--fov",
                           "--heading",
                           "--heading-step",
                           "--best-heading-out",
                           "--json",
                           "=200",
                           "=0.5",
                           "=f32",
                           "=cell",
                           "=2",
                           "=5",
                           "69.31"}) {
    EXPECT_NE(help.out.find(text), std::string::npos) << text;
  }
}

TEST_F(CliTest, VersionAndNoCommand) {
  EXPECT_EQ(Fcmi({"--version"}).status, 0);
  ExpectError({}, 2);
}

TEST_F(CliTest, ComputeShippedMapWritesSurfaceAndHeatmap) {
  const fs::path out = dir_ / "s.npy";
  const fs::path png = dir_ / "h.png";
  const RunResult run =
      Fcmi({"compute", (kMaps / "classroom_incomplete_small.yaml").string(), "--beams", "32",
            "--threads", "2", "--out", out.string(), "--png", png.string(), "--top", "3"});
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_TRUE(run.err.empty()) << run.err;  // stderr is not a terminal: no progress bar
  ExpectValidSurface(out, 90, 90);
  const testing::ImageSize header = testing::PngHeaderSize(png);
  const testing::ImageSize decoded = DecodedPngSize(png);
  EXPECT_EQ(header.width, decoded.width);
  EXPECT_EQ(header.height, decoded.height);
  // 90 cells scaled by 7 to reach 600 pixels, plus margins, title and colorbar.
  EXPECT_GT(decoded.width, 90 * 7);
  EXPECT_GT(decoded.height, 90 * 7);
  EXPECT_LT(decoded.width, 90 * 7 + 400);
  EXPECT_LT(decoded.height, 90 * 7 + 200);
  EXPECT_NE(run.out.find("90 x 90"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("32 beams"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("SIMD"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("max"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("\n   3 "), std::string::npos) << run.out;  // third table row
  EXPECT_EQ(run.out.find("\n   4 "), std::string::npos) << run.out;
}

TEST_F(CliTest, ComputeEveryShippedMap) {
  for (const char* map : {"bucket.yaml", "classroom_incomplete.yaml", "cubicles.yaml", "depot.yaml",
                          "tb3_sandbox.yaml"}) {
    SCOPED_TRACE(map);
    const fs::path out = dir_ / "s.npy";
    const RunResult run = Fcmi(
        {"compute", (kMaps / map).string(), "--beams", "16", "--out", out.string(), "--top", "0"});
    ASSERT_EQ(run.status, 0) << run.err;
    const testing::SimpleNpy npy = testing::ParseNpyFloat32(testing::ReadFile(out));
    ASSERT_EQ(npy.shape.size(), 2U);
    EXPECT_EQ(npy.values.size(), npy.shape[0] * npy.shape[1]);
  }
}

TEST_F(CliTest, JsonSummary) {
  const RunResult run =
      Fcmi({"compute", (kMaps / "bucket.yaml").string(), "--beams", "16", "--json", "--top", "2",
            "--precision", "f64", "--semantics", "metre"});
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_EQ(run.out.front(), '{');
  for (const char* key : {"\"width\": 70", "\"height\": 90", "\"resolution\": 0.5", "\"beams\": 16",
                          "\"precision\": \"f64\"", "\"semantics\": \"metre\"",
                          "\"max_mi\": ", "\"simd\": ", "\"top\": [", "\"rank\": 2"}) {
    EXPECT_NE(run.out.find(key), std::string::npos) << key << "\n" << run.out;
  }
  EXPECT_EQ(run.out.find("\"rank\": 3"), std::string::npos);
}

// JSON is UTF-8: a file name's bytes that are not become U+FFFD, valid UTF-8 passes through.
TEST_F(CliTest, JsonSummaryOfNamesInAnyEncoding) {
  for (const auto& [name, expected] :
       {std::pair<std::string, std::string>{"caf\xe9.npy", "caf\\ufffd.npy"},
        {"caf\xc3\xa9_\xe2\x82\xac.npy", "caf\xc3\xa9_\xe2\x82\xac.npy"},
        {"bad\xed\xa0\x80.npy", "bad\\ufffd\\ufffd\\ufffd.npy"}}) {
    const fs::path map = Npy(
        name,
        testing::NpyBytes(1, Dict("<f4", "(2, 2)"), testing::FloatBytes({0.5F, 0.5F, 0.5F, 0.5F})));
    const RunResult run = Fcmi({"compute", map.string(), "--beams", "8", "--json"});
    ASSERT_EQ(run.status, 0) << run.err;
    EXPECT_NE(run.out.find(expected), std::string::npos) << run.out;
  }
}

TEST_F(CliTest, FieldOfViewBestHeadingAndItsPicture) {
  const fs::path surface = dir_ / "s.npy";
  const fs::path headings = dir_ / "h.npy";
  const fs::path png = dir_ / "fov.png";
  const RunResult run = Fcmi({"compute", (kMaps / "classroom_incomplete_small.yaml").string(),
                              "--fov", "90", "--best-heading-out", headings.string(), "--out",
                              surface.string(), "--png", png.string(), "--top", "3", "--json"});
  ASSERT_EQ(run.status, 0) << run.err;
  ExpectValidSurface(surface, 90, 90);
  const testing::SimpleNpy h = testing::ParseNpyFloat32(testing::ReadFile(headings));
  ASSERT_EQ(h.shape, (std::vector<std::size_t>{90, 90}));
  for (const float v : h.values) {
    ASSERT_GE(v, -3.1416F);
    ASSERT_LE(v, 3.1416F);
  }
  EXPECT_EQ(DecodedPngSize(png).width > 90, true);
  EXPECT_NE(run.out.find("\"fov_deg\": 90"), std::string::npos) << run.out;
  EXPECT_NE(run.out.find("\"heading_deg\": null"), std::string::npos) << run.out;
  const std::vector<double> top_headings = JsonNumbers(run.out, "heading");
  ASSERT_EQ(top_headings.size(), 3U) << run.out;
  // Each viewpoint's heading is its cell's entry in the heading array.
  const std::vector<double> xs = JsonNumbers(run.out, "cell_x");
  const std::vector<double> ys = JsonNumbers(run.out, "cell_y");
  for (std::size_t i = 0; i < 3; ++i) {
    const auto index = static_cast<std::size_t>(ys[i]) * 90 + static_cast<std::size_t>(xs[i]);
    EXPECT_NEAR(top_headings[i], h.values[index], 1e-5);
  }
}

TEST_F(CliTest, FixedHeadingIsRoundedToTheBeamSpacing) {
  const RunResult run = Fcmi({"compute", (kMaps / "bucket.yaml").string(), "--fov", "120",
                              "--heading", "44", "--top", "2", "--json"});
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.out.find("\"heading_deg\": 44"), std::string::npos) << run.out;
  // 200 beams: headings every 1.8 degrees, so 44 becomes 43.2.
  for (const double heading : JsonNumbers(run.out, "heading")) {
    EXPECT_NEAR(heading, 43.2 * std::acos(-1.0) / 180, 1e-9);
  }
}

TEST_F(CliTest, ConditionedViewpointsForAFleet) {
  const std::string map = (kMaps / "classroom_incomplete_small.yaml").string();
  const RunResult plain = Fcmi({"compute", map, "--top", "4", "--json"});
  const RunResult fleet = Fcmi({"compute", map, "--top", "4", "--conditioned", "--json"});
  ASSERT_EQ(plain.status, 0) << plain.err;
  ASSERT_EQ(fleet.status, 0) << fleet.err;
  EXPECT_NE(fleet.out.find("\"conditioned\": true"), std::string::npos);
  const std::vector<double> plain_mi = JsonNumbers(plain.out, "mi");
  const std::vector<double> fleet_mi = JsonNumbers(fleet.out, "mi");
  ASSERT_EQ(plain_mi.size(), 4U);
  ASSERT_EQ(fleet_mi.size(), 4U);
  // The first pick is the same; later ones are worth less once the first has looked.
  EXPECT_NEAR(fleet_mi[0], plain_mi[0], 1e-3 * plain_mi[0]);
  EXPECT_LT(fleet_mi[1], plain_mi[1]);
  const RunResult table = Fcmi({"compute", map, "--top", "2", "--conditioned", "--fov", "180"});
  ASSERT_EQ(table.status, 0) << table.err;
  EXPECT_NE(table.out.find("heading (deg)"), std::string::npos) << table.out;
  EXPECT_NE(table.out.find("conditioned"), std::string::npos) << table.out;
}

TEST_F(CliTest, ClearanceKeepsViewpointsAwayFromObstacles) {
  const std::string map = (kMaps / "depot.yaml").string();
  const RunResult none = Fcmi({"compute", map, "--top", "3", "--clearance", "1000", "--json"});
  ASSERT_EQ(none.status, 0) << none.err;
  EXPECT_NE(none.out.find("\"top\": []"), std::string::npos) << none.out;
}

TEST_F(CliTest, NpyInputWithResolution) {
  std::vector<float> cells(std::size_t{20} * 30, 0.0F);
  for (int x = 0; x < 30; ++x) {
    cells[x] = 1.0F;  // a wall along row 0
  }
  cells[5 * 30 + 7] = std::nanf("");  // one unknown cell
  const fs::path in =
      Npy("in.npy", testing::NpyBytes(1, Dict("<f4", "(20, 30)"), testing::FloatBytes(cells)));
  const fs::path out = dir_ / "s.npy";
  const RunResult run = Fcmi({"compute", in.string(), "--resolution", "0.5", "--beams", "16",
                              "--out", out.string(), "--json"});
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.out.find("\"resolution\": 0.5"), std::string::npos) << run.out;
  ExpectValidSurface(out, 20, 30);
}

TEST_F(CliTest, BadInputFilesFailWithOneLine) {
  ExpectError({"compute", (dir_ / "missing.yaml").string()}, 1, "not found");
  testing::WriteFile(dir_ / "corrupt.yaml", "image: [unclosed\nresolution: :\n");
  ExpectError({"compute", (dir_ / "corrupt.yaml").string()}, 1, "invalid YAML");
  testing::WriteFile(dir_ / "noimage.yaml", "image: none.png\nresolution: 1\norigin: [0, 0, 0]\n");
  ExpectError({"compute", (dir_ / "noimage.yaml").string()}, 1, "not found");
  const std::string header = Dict("<f4", "(2, 2)");
  ExpectError(
      {"compute", Npy("short.npy", testing::NpyBytes(1, header, std::string(4, '\0'))).string()}, 1,
      "truncated");
  ExpectError({"compute", Npy("f.npy", testing::NpyBytes(1, Dict("<f4", "(2, 2)", true),
                                                         testing::FloatBytes({0, 0, 0, 0})))
                              .string()},
              1, "Fortran");
  ExpectError(
      {"compute",
       Npy("i.npy", testing::NpyBytes(1, Dict("<i8", "(1, 1)"), std::string(8, '\0'))).string()},
      1, "'<i8'");
  ExpectError(
      {"compute",
       Npy("r.npy", testing::NpyBytes(1, header, testing::FloatBytes({0, 0, 2.5F, 0}))).string()},
      1, "[0, 1]");
  testing::WriteFile(dir_ / "map.bmp", "x");
  ExpectError({"compute", (dir_ / "map.bmp").string()}, 1, "unrecognised map format");
}

// A map too wide to draw is refused before anything is computed or written.
TEST_F(CliTest, HeatmapTooLargeFailsBeforeAnyOutput) {
  const std::vector<float> row(40000, 0.5F);
  const fs::path map =
      Npy("wide.npy", testing::NpyBytes(1, Dict("<f4", "(1, 40000)"), testing::FloatBytes(row)));
  const fs::path out = dir_ / "wide_mi.npy";
  ExpectError({"compute", map.string(), "--beams", "8", "--out", out.string(), "--png",
               (dir_ / "wide.png").string()},
              1, "too large");
  EXPECT_FALSE(fs::exists(out));
  EXPECT_FALSE(fs::exists(dir_ / "wide.png"));
}

TEST_F(CliTest, UnwritableOutputFailsWithOneLine) {
  ExpectError({"compute", (kMaps / "bucket.yaml").string(), "--beams", "8", "--out",
               (dir_ / "no" / "dir" / "s.npy").string()},
              1, "No such file or directory");
}

// An output through a link replaces the link's target and keeps the link; a device is written
// in place, never replaced by a file.
TEST_F(CliTest, OutputsFollowLinksAndWriteDevicesInPlace) {
  const fs::path target = dir_ / "real.npy";
  testing::WriteFile(target, "old");
  const fs::path link = dir_ / "link.npy";
  fs::create_symlink(target, link);
  const std::string map = (kMaps / "bucket.yaml").string();
  const RunResult run =
      Fcmi({"compute", map, "--beams", "8", "--out", link.string(), "--png", "/dev/null"});
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_TRUE(fs::is_symlink(link));
  EXPECT_GT(fs::file_size(target), 100U);
  EXPECT_TRUE(fs::is_character_file("/dev/null"));
  EXPECT_FALSE(fs::exists(dir_ / "link.npy.tmp"));
  EXPECT_FALSE(fs::exists(dir_ / "real.npy.tmp"));
}

TEST_F(CliTest, BadOptionValuesAreUsageErrors) {
  const std::string map = (kMaps / "bucket.yaml").string();
  const std::vector<std::vector<std::string>> cases = {
      {"--beams", "0"},
      {"--beams", "100001"},
      {"--beams", "abc"},
      {"--threads", "-1"},
      {"--unknown-prior", "1.5"},
      {"--unknown-prior", "nan"},
      {"--ln-lambda", "0"},
      {"--ln-lambda", "700.5"},
      {"--ln-lambda", "-3"},
      {"--top", "-1"},
      {"--semantics", "furlong"},
      {"--precision", "f16"},
      {"--rays-per-cell", "0"},
      {"--resolution", "0"},
      {"--resolution", "-2"},
      {"--min-separation", "-1"},
      {"--frobnicate"},
      {"--beams"},
      {"--fov", "0"},
      {"--fov", "361"},
      {"--fov", "nan"},
      {"--clearance", "-1"},
      {"--candidates", "walls"},
      {"--heading-step", "0"},
      {"--heading", "400"},
  };
  for (const std::vector<std::string>& options : cases) {
    std::vector<std::string> args = {"compute", map};
    args.insert(args.end(), options.begin(), options.end());
    ExpectError(args, 2);
  }
  // Options that parse but do not fit together.
  ExpectError({"compute", map, "--heading", "10"}, 2, "--fov");
  ExpectError({"compute", map, "--fov", "90", "--heading", "10", "--conditioned"}, 2,
              "--conditioned");
  ExpectError({"compute", map, "--best-heading-out", (dir_ / "h.npy").string()}, 2, "--fov");
  ExpectError({"compute", map, "--fov", "90", "--precision", "f64"}, 2, "f64");
  ExpectError({"compute", map, "--beams", "16", "--heading-step", "17"}, 2, "--heading-step");
  ExpectError({"compute"}, 2, "input");
  ExpectError({"explode"}, 2);
  // Infinite distances and scales are refused up front, naming the option.
  for (const char* option : {"--resolution", "--clearance", "--min-separation"}) {
    ExpectError({"compute", map, option, "inf"}, 2, std::string(option) + ": value inf is outside");
    ExpectError({"compute", map, option, "1e999"}, 2, option);
  }
  // A number too small for a normal double is still that number, not "not a number".
  ExpectError({"compute", map, "--ln-lambda", "-1e-320"}, 2, "value -1e-320 is outside");
}

}  // namespace
}  // namespace fcmi::io
