// Runs the real fcmi binary on shipped and generated maps and checks exit codes and outputs.

#include <gtest/gtest.h>
#include <stb/stb_image.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <csignal>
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

  // Names in the scratch directory that an interrupted or failed write would leave.
  std::vector<std::string> Leftovers() const { return testing::OutputTemporaries(dir_.path()); }

  // A small .npy map in the scratch directory.
  fs::path SmallMap(const std::string& name = "in.npy") {
    const std::vector<float> cells(std::size_t{10} * 12, 0.1F);
    testing::WriteFile(dir_ / name, testing::NpyBytes(1,
                                                      "{'descr': '<f4', 'fortran_order': "
                                                      "False, 'shape': (10, 12), }\n",
                                                      testing::FloatBytes(cells)));
    return dir_ / name;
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
  // 200 beams: headings every 1.8 degrees, so 44 becomes 43.2, the heading reported.
  const std::vector<double> used = JsonNumbers(run.out, "heading_deg");
  ASSERT_EQ(used.size(), 1U) << run.out;
  EXPECT_NEAR(used[0], 43.2, 1e-9);
  EXPECT_NE(run.out.find("\"requested_heading_deg\": 44"), std::string::npos) << run.out;
  // The viewpoints' headings are in radians.
  for (const double heading : JsonNumbers(run.out, "heading")) {
    EXPECT_NEAR(heading, 43.2 * std::acos(-1.0) / 180, 1e-9);
  }
}

// The summary names the beam the surface was computed for, and the heading asked for.
TEST_F(CliTest, FixedHeadingSummaryNamesTheBeamUsed) {
  const RunResult run = Fcmi({"compute", (kMaps / "bucket.yaml").string(), "--fov", "90", "--beams",
                              "72", "--heading", "2.6", "--top", "1"});
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_NE(run.out.find("heading 5 deg (the beam nearest the requested 2.6 deg)"),
            std::string::npos)
      << run.out;
  EXPECT_NE(run.out.find("           5.0\n"), std::string::npos) << run.out;  // the table
  const RunResult exact = Fcmi({"compute", (kMaps / "bucket.yaml").string(), "--fov", "90",
                                "--beams", "72", "--heading", "5", "--top", "1"});
  ASSERT_EQ(exact.status, 0) << exact.err;
  EXPECT_NE(exact.out.find("heading 5 deg\n"), std::string::npos) << exact.out;
}

TEST_F(CliTest, ConditionedViewpointsForAFleet) {
  const std::string map = (kMaps / "classroom_incomplete_small.yaml").string();
  const RunResult plain = Fcmi({"compute", map, "--top", "4", "--json"});
  const RunResult fleet = Fcmi({"compute", map, "--top", "4", "--conditioned", "--json"});
  ASSERT_EQ(plain.status, 0) << plain.err;
  ASSERT_EQ(fleet.status, 0) << fleet.err;
  EXPECT_NE(fleet.out.find("\"conditioned\": true"), std::string::npos);
  // The 360 degree selection keeps its surface in double, and says so.
  EXPECT_NE(fleet.out.find("\"precision\": \"f64\""), std::string::npos) << fleet.out;
  EXPECT_NE(plain.out.find("\"precision\": \"f32\""), std::string::npos) << plain.out;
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
  // The text summary says that none qualified, and why, rather than nothing.
  const RunResult text = Fcmi({"compute", map, "--top", "3", "--clearance", "1000"});
  ASSERT_EQ(text.status, 0) << text.err;
  EXPECT_NE(text.out.find("no viewpoint: no known free cell"), std::string::npos) << text.out;
  EXPECT_NE(text.out.find("1000 m (--clearance)"), std::string::npos) << text.out;
  // Fewer than asked for: the separation left no other cell.
  const RunResult few = Fcmi({"compute", (kMaps / "bucket.yaml").string(), "--beams", "8", "--top",
                              "50", "--min-separation", "20"});
  ASSERT_EQ(few.status, 0) << few.err;
  EXPECT_NE(few.out.find(" of 50 viewpoints: no other"), std::string::npos) << few.out;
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
  EXPECT_EQ(Leftovers(), std::vector<std::string>{});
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

// The temporary an output is written to is a fresh name, created exclusively: a link planted
// under a predictable name is never followed, a user's own file beside the output is never
// touched, and an output name of the longest length a directory allows still works.
TEST_F(CliTest, OutputsAreStagedUnderFreshTemporaryNames) {
  const fs::path map = SmallMap();
  const fs::path victim = dir_ / "victim.txt";
  testing::WriteFile(victim, "precious");
  fs::create_symlink(victim, dir_ / "p.npy.tmp");
  const RunResult planted = Fcmi(
      {"compute", map.string(), "--beams", "8", "--out", (dir_ / "p.npy").string(), "--top", "0"});
  ASSERT_EQ(planted.status, 0) << planted.err;
  EXPECT_EQ(testing::ReadFile(victim), "precious");
  EXPECT_TRUE(fs::is_symlink(dir_ / "p.npy.tmp"));
  ExpectValidSurface(dir_ / "p.npy", 10, 12);

  testing::WriteFile(dir_ / "k.npy.tmp", "mine");
  const RunResult beside = Fcmi(
      {"compute", map.string(), "--beams", "8", "--out", (dir_ / "k.npy").string(), "--top", "0"});
  ASSERT_EQ(beside.status, 0) << beside.err;
  EXPECT_EQ(testing::ReadFile(dir_ / "k.npy.tmp"), "mine");
  ExpectValidSurface(dir_ / "k.npy", 10, 12);

  const std::string longest = std::string(251, 'n') + ".npy";  // 255 bytes
  const RunResult named = Fcmi(
      {"compute", map.string(), "--beams", "8", "--out", (dir_ / longest).string(), "--top", "0"});
  ASSERT_EQ(named.status, 0) << named.err;
  ExpectValidSurface(dir_ / longest, 10, 12);
  fs::remove(dir_ / "p.npy.tmp");
  fs::remove(dir_ / "k.npy.tmp");
  EXPECT_EQ(Leftovers(), std::vector<std::string>{});
}

// Standard output as an output is the descriptor already open: a log appended to keeps what it
// held, and the summary goes to stderr instead of after the array.
TEST_F(CliTest, StandardOutputIsWrittenThroughItsDescriptor) {
  const fs::path map = SmallMap();
  for (const char* name : {"/dev/stdout", "-", "/dev/fd/1", "/proc/self/fd/1"}) {
    SCOPED_TRACE(name);
    const fs::path log = dir_ / "log.txt";
    testing::WriteFile(log, "earlier line\n");
    const RunResult run = testing::RunCommandInto(
        kFcmi, {"compute", map.string(), "--beams", "8", "--out", name, "--top", "2"}, log,
        /*append=*/true, dir_.path());
    ASSERT_EQ(run.status, 0) << run.err;
    const std::string bytes = testing::ReadFile(log);
    ASSERT_EQ(bytes.rfind("earlier line\n", 0), 0U) << bytes.substr(0, 40);
    const testing::SimpleNpy npy = testing::ParseNpyFloat32(bytes.substr(13));
    EXPECT_EQ(npy.shape, (std::vector<std::size_t>{10, 12}));
    EXPECT_EQ(bytes.size(), 13 + 128 + 10 * 12 * 4U);  // nothing after the array
    EXPECT_NE(run.err.find("MI        max"), std::string::npos) << run.err;
  }
  const fs::path out = dir_ / "out.bin";
  const RunResult json = testing::RunCommandInto(
      kFcmi, {"compute", map.string(), "--beams", "8", "--png", "-", "--json"}, out,
      /*append=*/false, dir_.path());
  ASSERT_EQ(json.status, 0) << json.err;
  EXPECT_EQ(testing::ReadFile(out).substr(1, 3), "PNG");
  EXPECT_EQ(json.err.front(), '{') << json.err;
  // Both outputs on standard output would be one stream: refused.
  ExpectError({"compute", map.string(), "--out", "-", "--png", "/dev/stdout"}, 2, "same file");
}

// A run that fails writes nothing: every output is checked before the computation, and all
// are renamed into place only once each has been written.
TEST_F(CliTest, FailedRunLeavesNoOutput) {
  const fs::path map = SmallMap();
  const fs::path kept = dir_ / "a.npy";
  testing::WriteFile(kept, "old");
  ExpectError({"compute", map.string(), "--beams", "8", "--out", kept.string(), "--png",
               (dir_ / "missing" / "x.png").string()},
              1, "No such file or directory");
  EXPECT_EQ(testing::ReadFile(kept), "old");
  ExpectError({"compute", map.string(), "--beams", "8", "--out", (dir_ / "new.npy").string(),
               "--png", (dir_ / "missing" / "x.png").string()},
              1, "missing");
  EXPECT_FALSE(fs::exists(dir_ / "new.npy"));
  // An output directory that is a file.
  ExpectError({"compute", map.string(), "--beams", "8", "--out", (dir_ / "new.npy").string(),
               "--png", (kept / "x.png").string()},
              1, "Not a directory");
  EXPECT_FALSE(fs::exists(dir_ / "new.npy"));
  EXPECT_EQ(Leftovers(), std::vector<std::string>{});
}

// A device is written before any file is renamed into place, so a device that fails (/dev/full
// takes nothing) leaves every file as it was.
TEST_F(CliTest, FailingDeviceReplacesNoFile) {
  const fs::path map = SmallMap();
  const fs::path out = dir_ / "a.npy";
  ExpectError(
      {"compute", map.string(), "--beams", "8", "--out", out.string(), "--png", "/dev/full"}, 1,
      "/dev/full");
  EXPECT_FALSE(fs::exists(out));
  testing::WriteFile(out, "old");
  ExpectError(
      {"compute", map.string(), "--beams", "8", "--out", out.string(), "--png", "/dev/full"}, 1,
      "No space left on device");
  EXPECT_EQ(testing::ReadFile(out), "old");
  EXPECT_EQ(Leftovers(), std::vector<std::string>{});
}

// A write-protected file is not replaced, as cp or numpy.save would not write it.
TEST_F(CliTest, ReadOnlyOutputIsRefused) {
  const fs::path map = SmallMap();
  const fs::path locked = dir_ / "locked.npy";
  testing::WriteFile(locked, "keep");
  fs::permissions(locked, fs::perms::owner_read | fs::perms::group_read | fs::perms::others_read);
  ExpectError({"compute", map.string(), "--beams", "8", "--out", locked.string()}, 1,
              "Permission denied");
  EXPECT_EQ(testing::ReadFile(locked), "keep");
  EXPECT_EQ(Leftovers(), std::vector<std::string>{});
  // A writable one is replaced and keeps its permissions.
  const fs::path open = dir_ / "open.npy";
  testing::WriteFile(open, "old");
  fs::permissions(open, fs::perms::owner_read | fs::perms::owner_write);
  const RunResult run = Fcmi({"compute", map.string(), "--beams", "8", "--out", open.string()});
  ASSERT_EQ(run.status, 0) << run.err;
  ExpectValidSurface(open, 10, 12);
  EXPECT_EQ(fs::status(open).permissions(), fs::perms::owner_read | fs::perms::owner_write);
}

// A link whose target does not exist yet creates the target, relative to the link's
// directory, and stays a link.
TEST_F(CliTest, DanglingLinkOutputCreatesItsTarget) {
  const fs::path map = SmallMap();
  fs::create_directory(dir_ / "r");
  fs::create_symlink(dir_ / "r" / "new.npy", dir_ / "d.npy");
  fs::create_symlink("r/rel.npy", dir_ / "rel.npy");  // relative to dir_, not the working dir
  const RunResult run =
      Fcmi({"compute", map.string(), "--beams", "8", "--out", (dir_ / "d.npy").string(),
            "--best-heading-out", (dir_ / "h.npy").string(), "--fov", "90"});
  ASSERT_EQ(run.status, 0) << run.err;
  EXPECT_TRUE(fs::is_symlink(dir_ / "d.npy"));
  ExpectValidSurface(dir_ / "r" / "new.npy", 10, 12);
  const RunResult relative =
      Fcmi({"compute", map.string(), "--beams", "8", "--out", (dir_ / "rel.npy").string()});
  ASSERT_EQ(relative.status, 0) << relative.err;
  EXPECT_TRUE(fs::is_symlink(dir_ / "rel.npy"));
  ExpectValidSurface(dir_ / "r" / "rel.npy", 10, 12);
}

// Two outputs that are one file, or an output that is an input, are usage errors.
TEST_F(CliTest, ClashingOutputsAreUsageErrors) {
  const fs::path map = SmallMap();
  const std::string same = (dir_ / "same").string();
  ExpectError({"compute", map.string(), "--out", same, "--png", same}, 2,
              "--out and --png name the same file");
  EXPECT_FALSE(fs::exists(same));
  ExpectError({"compute", map.string(), "--out", same, "--png", (dir_ / "." / "same").string()}, 2,
              "same file");
  const std::string before = testing::ReadFile(map);
  ExpectError({"compute", map.string(), "--out", map.string()}, 2,
              "--out would overwrite the input map");
  fs::create_symlink(map, dir_ / "alias.npy");
  ExpectError({"compute", map.string(), "--out", (dir_ / "alias.npy").string()}, 2, "input map");
  EXPECT_EQ(testing::ReadFile(map), before);
  testing::WritePgm(dir_ / "map.pgm", 4, 3, 255, std::vector<std::uint16_t>(12, 254));
  testing::WriteFile(dir_ / "map.yaml", "image: map.pgm\nresolution: 0.5\norigin: [0, 0, 0]\n");
  const std::string image = testing::ReadFile(dir_ / "map.pgm");
  ExpectError({"compute", (dir_ / "map.yaml").string(), "--png", (dir_ / "map.pgm").string()}, 2,
              "--png would overwrite the map image");
  EXPECT_EQ(testing::ReadFile(dir_ / "map.pgm"), image);
  // Writing one device twice is no clash.
  const RunResult devices =
      Fcmi({"compute", map.string(), "--beams", "8", "--out", "/dev/null", "--png", "/dev/null"});
  EXPECT_EQ(devices.status, 0) << devices.err;
}

// An input that cannot be reached says why, not that it is missing.
TEST_F(CliTest, InputErrorsNameTheRealCause) {
  ExpectError({"compute", (dir_ / (std::string(300, 'n') + ".npy")).string()}, 1,
              "File name too long");
  fs::create_directory(dir_ / "closed");
  const fs::path hidden = SmallMap("closed/in.npy");
  fs::permissions(dir_ / "closed", fs::perms::none);
  if (::geteuid() != 0) {  // the superuser searches any directory
    ExpectError({"compute", hidden.string()}, 1, "Permission denied");
  }
  fs::permissions(dir_ / "closed", fs::perms::owner_all);
  testing::WriteFile(dir_ / "dir.yaml", "image: .\nresolution: 1\norigin: [0, 0, 0]\n");
  ExpectError({"compute", (dir_ / "dir.yaml").string()}, 1, "map image is a directory");
  testing::WriteFile(dir_ / "ascii.pgm", "P2\n2 1\n255\n0 255\n");
  testing::WriteFile(dir_ / "ascii.yaml", "image: ascii.pgm\nresolution: 1\norigin: [0, 0, 0]\n");
  ExpectError({"compute", (dir_ / "ascii.yaml").string()}, 1,
              "ASCII (P2) PGM is not supported; convert it to binary PGM (P5)");
}

// A shell command line run in `dir` with fcmi as "$FCMI"; its exit status (128 + signal if the
// shell was killed). SIGPIPE is restored to its default first, as a terminal's shell has it: a
// harness that ignores it would pass that on and hide what the pipe tests look for.
int Shell(const fs::path& dir, const std::string& line) {
  // Restored after: the rest of this process keeps the disposition it had.
  const auto previous = std::signal(SIGPIPE, SIG_DFL);
  const std::string command =
      "cd '" + dir.string() + "' && FCMI='" + kFcmi.string() + "' && " + line;
  const int status = std::system(command.c_str());
  std::signal(SIGPIPE, previous);
  return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
}

// A reader that goes away makes the write fail, not the process die: the staged PNG's
// temporary is removed, and the failure is one line and a non-zero status.
TEST_F(CliTest, AClosedPipeLeavesNoTemporaryBehind) {
  // 360 kB of surface: more than a pipe holds, so the write meets the closed pipe.
  const std::vector<float> cells(std::size_t{300} * 300, 0.1F);
  Npy("m.npy", testing::NpyBytes(1, Dict("<f4", "(300, 300)"), testing::FloatBytes(cells)));
  ASSERT_EQ(Shell(dir_.path(),
                  "{ \"$FCMI\" compute m.npy --beams 8 --out - --png h.png "
                  "2>err.txt; echo $? >status.txt; } | head -c1 >/dev/null"),
            0);
  EXPECT_EQ(testing::ReadFile(dir_ / "status.txt"), "1\n");
  EXPECT_EQ(testing::ReadFile(dir_ / "err.txt"), "fcmi: error: -: write failed: Broken pipe\n");
  EXPECT_EQ(Leftovers(), std::vector<std::string>{});
  EXPECT_FALSE(fs::exists(dir_ / "h.png"));
}

// A summary lost on a full standard output is a failure.
TEST_F(CliTest, ALostSummaryIsAFailure) {
  const fs::path map = SmallMap();
  for (const char* format : {"--top 1", "--json"}) {
    SCOPED_TRACE(format);
    const std::string line = "\"$FCMI\" compute '" + map.string() + "' --beams 8 " + format;
    EXPECT_EQ(Shell(dir_.path(), line + " >/dev/full 2>err.txt"), 1);
    EXPECT_EQ(testing::ReadFile(dir_ / "err.txt"),
              "fcmi: error: writing standard output failed: No space left on device\n");
  }
}

// The summary goes to whichever of standard output and standard error no output is written
// to, whatever name the output was given, and nowhere when both are taken.
TEST_F(CliTest, TheSummaryAvoidsStreamsAnOutputWritesTo) {
  const fs::path map = SmallMap();
  const std::string compute = "\"$FCMI\" compute '" + map.string() + "' --beams 8 ";
  // Both streams taken: stdout by the surface, stderr by the picture.
  ASSERT_EQ(Shell(dir_.path(), compute + "--out - --png /dev/stderr >out.npy 2>err.png"), 0);
  EXPECT_EQ(testing::ReadFile(dir_ / "out.npy").size(), 128 + 10 * 12 * 4U);
  const std::string png = testing::ReadFile(dir_ / "err.png");
  ASSERT_GE(png.size(), 12U);
  EXPECT_EQ(png.substr(png.size() - 8, 4), "IEND") << "the PNG is followed by more bytes";
  // Descriptor 3 is standard output under another name: the summary goes to stderr.
  ASSERT_EQ(Shell(dir_.path(), compute + "--out /dev/fd/3 >out2.npy 3>&1 2>err.txt"), 0);
  EXPECT_EQ(testing::ReadFile(dir_ / "out2.npy").size(), 128 + 10 * 12 * 4U);
  EXPECT_NE(testing::ReadFile(dir_ / "err.txt").find("MI        max"), std::string::npos);
  // Standard error as the output leaves the summary on standard output.
  ASSERT_EQ(Shell(dir_.path(), compute + "--png /dev/fd/2 >out.txt 2>err2.png"), 0);
  EXPECT_NE(testing::ReadFile(dir_ / "out.txt").find("MI        max"), std::string::npos);
  EXPECT_EQ(testing::ReadFile(dir_ / "err2.png").substr(1, 3), "PNG");
}

// --origin places a .npy grid, or replaces a YAML's origin: the listed viewpoints move with it.
TEST_F(CliTest, OriginMovesTheViewpoints) {
  // tb3_sandbox.yaml puts cell (0, 0) at (-10, -10).
  const fs::path yaml = kMaps / "tb3_sandbox.yaml";
  const std::vector<std::string> args = {"compute", yaml.string(), "--beams", "16",
                                         "--top",   "3",           "--json"};
  const RunResult plain = Fcmi(args);
  ASSERT_EQ(plain.status, 0) << plain.err;
  std::vector<std::string> moved_args = args;
  moved_args.insert(moved_args.end(), {"--origin", "10.5,-20.25,0"});
  const RunResult moved = Fcmi(moved_args);
  ASSERT_EQ(moved.status, 0) << moved.err;
  // The world positions of a run's viewpoints.
  struct Positions {
    explicit Positions(const std::string& json)
        : x(JsonNumbers(json, "x")), y(JsonNumbers(json, "y")) {}
    std::vector<double> x;
    std::vector<double> y;
  };
  const Positions p0(plain.out);
  const Positions p1(moved.out);
  ASSERT_EQ(p0.x.size(), 3U) << plain.out;
  ASSERT_EQ(p1.x.size(), 3U) << moved.out;
  for (std::size_t i = 0; i < 3; ++i) {
    EXPECT_NEAR(p1.x[i] - p0.x[i], 10.5 - -10.0, 1e-6);
    EXPECT_NEAR(p1.y[i] - p0.y[i], -20.25 - -10.0, 1e-6);
  }
  // A quarter turn about the origin takes the grid's (x, y) to (-y, x).
  const fs::path npy = SmallMap();
  const RunResult unturned =
      Fcmi({"compute", npy.string(), "--beams", "8", "--top", "1", "--json"});
  const RunResult turned = Fcmi({"compute", npy.string(), "--beams", "8", "--top", "1", "--json",
                                 "--origin", "1,2,1.5707963267948966"});
  ASSERT_EQ(turned.status, 0) << turned.err;
  const Positions before(unturned.out);
  const Positions after(turned.out);
  ASSERT_EQ(before.x.size(), 1U) << unturned.out;
  ASSERT_EQ(after.x.size(), 1U) << turned.out;
  EXPECT_NEAR(after.x[0], 1.0 - before.y[0], 1e-6);
  EXPECT_NEAR(after.y[0], 2.0 + before.x[0], 1e-6);
  ExpectError({"compute", npy.string(), "--origin", "1,2"}, 2, "3 comma-separated numbers");
  ExpectError({"compute", npy.string(), "--origin", "1,inf,0"}, 2, "not a number");
  EXPECT_NE(Fcmi({"create", "--help"}).out.find("--origin"), std::string::npos);
}

}  // namespace
}  // namespace fcmi::io
