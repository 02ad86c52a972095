// Every server subcommand of the real fcmi binary against the real fcmi-server on 127.0.0.1:
// structure of the output, error lines and exit statuses.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <stb/stb_image.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <numbers>
#include <string>
#include <vector>

#include "../io/test_util.hpp"
#include "fcmi/io/heatmap.hpp"
#include "server_process.hpp"

namespace fcmi::server {
namespace {

namespace fs = std::filesystem;
using io::testing::CommandResult;
using io::testing::JsonNumbers;

const fs::path kFcmi = fs::path(FCMI_BIN_DIR) / "fcmi";
const fs::path kMaps = FCMI_MAPS_DIR;

// A loopback port whose connections the kernel accepts and nothing ever reads: a host that
// drops packets, as a client sees it.
class SilentListener {
 public:
  SilentListener() {
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    socklen_t length = sizeof(address);
    ok_ = fd_ >= 0 && bind(fd_, reinterpret_cast<sockaddr*>(&address), length) == 0 &&
          listen(fd_, 8) == 0 &&
          getsockname(fd_, reinterpret_cast<sockaddr*>(&address), &length) == 0;
    port_ = ntohs(address.sin_port);
  }
  ~SilentListener() {
    if (fd_ >= 0) close(fd_);
  }
  SilentListener(const SilentListener&) = delete;
  SilentListener& operator=(const SilentListener&) = delete;
  [[nodiscard]] bool ok() const { return ok_; }
  [[nodiscard]] std::string address() const { return "127.0.0.1:" + std::to_string(port_); }

 private:
  int fd_ = -1;
  bool ok_ = false;
  int port_ = 0;
};

class ClientTest : public ::testing::Test {
 protected:
  void SetUp() override {
    port_ = testing::FreePort();
    server_ = std::make_unique<testing::ServerProcess>(dir_ / "data", port_);
    ASSERT_TRUE(server_->started());
  }
  CommandResult Fcmi(std::vector<std::string> args) {
    args.insert(args.begin() + 1, {"--server", "127.0.0.1:" + std::to_string(port_)});
    return io::testing::RunCommand(kFcmi, args, dir_.path());
  }
  void ExpectError(const std::vector<std::string>& args, int status, const std::string& fragment) {
    const CommandResult run = Fcmi(args);
    EXPECT_EQ(run.status, status) << run.err;
    EXPECT_EQ(run.err.rfind("fcmi: error: ", 0), 0U) << run.err;
    EXPECT_EQ(std::count(run.err.begin(), run.err.end(), '\n'), 1) << run.err;
    EXPECT_NE(run.err.find(fragment), std::string::npos) << run.err;
  }

  io::testing::TempDir dir_;
  int port_ = 0;
  std::unique_ptr<testing::ServerProcess> server_;
};

TEST_F(ClientTest, EveryCommandHasHelp) {
  for (const char* command : {"health", "info", "list", "get", "delete", "create", "update",
                              "surface", "viewpoints", "eval", "watch"}) {
    const CommandResult run = io::testing::RunCommand(kFcmi, {command, "--help"}, dir_.path());
    EXPECT_EQ(run.status, 0) << command;
    EXPECT_NE(run.out.find("--server"), std::string::npos) << command;
    EXPECT_NE(run.out.find("--json"), std::string::npos) << command;
  }
}

TEST_F(ClientTest, AMapFromCreationToDeletion) {
  const CommandResult health = Fcmi({"health", "--json"});
  ASSERT_EQ(health.status, 0) << health.err;
  EXPECT_NE(health.out.find("\"status\": \"SERVING\""), std::string::npos);

  const std::string map = (kMaps / "classroom_incomplete_small.yaml").string();
  const CommandResult created = Fcmi({"create", "room", map, "--beams", "100", "--json"});
  ASSERT_EQ(created.status, 0) << created.err;
  EXPECT_NE(created.out.find("\"width\": 90"), std::string::npos) << created.out;
  EXPECT_NE(created.out.find("\"beams\": 100"), std::string::npos);
  ExpectError({"create", "room", map}, 1, "already exists");
  ExpectError({"create", "../bad", map}, 1, "map_id");

  const CommandResult list = Fcmi({"list"});
  ASSERT_EQ(list.status, 0);
  EXPECT_NE(list.out.find("room"), std::string::npos);
  EXPECT_NE(list.out.find("90 x 90"), std::string::npos) << list.out;

  const CommandResult updated =
      Fcmi({"update", "room", "--cell", "3,4,1", "--cell", "5,5,-1", "--json"});
  ASSERT_EQ(updated.status, 0) << updated.err;
  EXPECT_EQ(JsonNumbers(updated.out, "version"), std::vector<double>{1});
  ExpectError({"update", "room", "--cell", "3,4,1", "--expected-version", "0"}, 1, "version");
  ExpectError({"update", "room", "--cell", "300,4,1"}, 1, "outside");
  ExpectError({"update", "room", "--cell", "3,x,1"}, 2, "--cell");
  ExpectError({"update", "room", "--cell", "3,4,1,"}, 2, "'' is not a number");
  ExpectError({"list", "--tls-key", "client.key"}, 2, "give the certificate too");
  // Only -1 means unknown; other values outside [0, 1] (a ROS percentage) are usage errors.
  for (const char* bad : {"3,4,-0.5", "3,4,-2", "3,4,100"}) {
    ExpectError({"update", "room", "--cell", bad}, 2, "a probability in [0, 1], or -1");
  }
  // Indices past what the protocol carries are refused, never wrapped onto another cell.
  for (const char* far : {"4294967296,0,1", "4294967297,0,0.7", "1e20,3,0.9", "3,2.5,1"}) {
    ExpectError({"update", "room", "--cell", far}, 2, "whole numbers");
  }
  ExpectError({"update", "room"}, 2, "--patch");

  const CommandResult got = Fcmi({"get", "room", "--json"});
  ASSERT_EQ(got.status, 0);
  EXPECT_EQ(JsonNumbers(got.out, "version"), std::vector<double>{1});

  EXPECT_EQ(Fcmi({"delete", "room"}).status, 0);
  ExpectError({"get", "room"}, 1, "no map room");
  ExpectError({"delete", "room"}, 1, "no map room");
}

TEST_F(ClientTest, PatchesFromFilesAtCellAndWorldOffsets) {
  ASSERT_EQ(Fcmi({"create", "m", (kMaps / "bucket.yaml").string()}).status, 0);
  // A 2 x 3 patch of occupied cells as a float32 .npy, row-major [y][x].
  const std::vector<float> ones(6, 1.0F);
  const fs::path patch = dir_ / "patch.npy";
  io::testing::WriteFile(
      patch,
      io::testing::NpyBytes(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (3, 2), }\n",
                            io::testing::FloatBytes(ones)));
  const CommandResult at = Fcmi({"update", "m", "--patch", patch.string(), "--at", "10,20"});
  ASSERT_EQ(at.status, 0) << at.err;
  EXPECT_NE(at.out.find("version 1"), std::string::npos);
  const CommandResult world = Fcmi({"update", "m", "--patch", patch.string(), "--patch",
                                    patch.string(), "--stream", "--at-world", "2.0,3.0", "--json"});
  ASSERT_EQ(world.status, 0) << world.err;
  EXPECT_EQ(JsonNumbers(world.out, "version"), std::vector<double>{3});
  ExpectError({"update", "m", "--patch", (dir_ / "missing.npy").string()}, 1, "missing.npy");
  // Extensions in any case, as for every other map file.
  const fs::path upper = dir_ / "PATCH.NPY";
  fs::copy_file(patch, upper);
  const CommandResult upper_case = Fcmi({"update", "m", "--patch", upper.string(), "--json"});
  ASSERT_EQ(upper_case.status, 0) << upper_case.err;
  EXPECT_EQ(JsonNumbers(upper_case.out, "version"), std::vector<double>{4});
  ExpectError({"update", "m", "--patch", patch.string(), "--at", "2.7,3.9"}, 2, "whole numbers");
  ExpectError({"update", "m", "--patch", patch.string(), "--at-world", "1e300,0"}, 2,
              "outside the map");
  // A stream checks the version too, before its first update.
  ExpectError({"update", "m", "--patch", patch.string(), "--stream", "--expected-version", "999"},
              1, "version");
  const CommandResult checked = Fcmi(
      {"update", "m", "--patch", patch.string(), "--stream", "--expected-version", "4", "--json"});
  ASSERT_EQ(checked.status, 0) << checked.err;
  EXPECT_EQ(JsonNumbers(checked.out, "version"), std::vector<double>{5});
  // A token with a line end (read from a file, say) is refused, not sent.
  ExpectError({"list", "--token", "secret\r"}, 2, "visible ASCII");
  ExpectError({"list", "--timeout", "9.3e15"}, 2, "--timeout");
}

// The map's cells as the server holds them, row-major, -1 for unknown.
std::vector<float> CellsOf(v1::Fcmi::Stub& stub, const std::string& id) {
  grpc::ClientContext context;
  v1::GetMapRequest request;
  request.set_map_id(id);
  request.set_include_cells(true);
  v1::GetMapResponse reply;
  EXPECT_TRUE(stub.GetMap(&context, request, &reply).ok());
  const auto& values = reply.cells().values();
  return {values.begin(), values.end()};
}

// A 2 x 2 map_server patch of occupied cells with the given resolution and origin.
fs::path WriteYamlPatch(const fs::path& dir, const std::string& name, double resolution,
                        const std::string& origin) {
  io::testing::WritePgm(dir / (name + ".pgm"), 2, 2, 255, {0, 0, 0, 0});
  const fs::path yaml = dir / (name + ".yaml");
  io::testing::WriteFile(
      yaml, "image: " + name + ".pgm\nresolution: " + std::to_string(resolution) +
                "\norigin: " + origin + "\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n");
  return yaml;
}

TEST_F(ClientTest, PatchesLandWhereTheirWorldCoordinatesSay) {
  constexpr int kSide = 10;
  const fs::path map = dir_ / "free.npy";
  io::testing::WriteFile(
      map,
      io::testing::NpyBytes(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (10, 10), }\n",
                            io::testing::FloatBytes(std::vector<float>(kSide * kSide, 0.0F))));
  ASSERT_EQ(Fcmi({"create", "m", map.string(), "--resolution", "0.1", "--beams", "8"}).status, 0);
  const fs::path one = dir_ / "one.npy";
  io::testing::WriteFile(
      one, io::testing::NpyBytes(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (1, 1), }\n",
                                 io::testing::FloatBytes({1.0F})));
  // 0.3 / 0.1 rounds to 2.9999999999999996: a corner on a grid line is that line's cell.
  const CommandResult at_world =
      Fcmi({"update", "m", "--patch", one.string(), "--at-world", "0.3,0.7"});
  ASSERT_EQ(at_world.status, 0) << at_world.err;
  std::vector<float> expected(kSide * kSide, 0.0F);
  expected[7 * kSide + 3] = 1.0F;
  EXPECT_EQ(CellsOf(server_->stub(), "m"), expected);
  // A map_server patch goes where its origin says, unless --at or --at-world place it.
  const fs::path placed = WriteYamlPatch(dir_.path(), "placed", 0.1, "[0.5, 0.3, 0]");
  const CommandResult by_origin = Fcmi({"update", "m", "--patch", placed.string()});
  ASSERT_EQ(by_origin.status, 0) << by_origin.err;
  for (const int cell : {3 * kSide + 5, 3 * kSide + 6, 4 * kSide + 5, 4 * kSide + 6}) {
    expected[static_cast<std::size_t>(cell)] = 1.0F;
  }
  EXPECT_EQ(CellsOf(server_->stub(), "m"), expected);
  ASSERT_EQ(Fcmi({"update", "m", "--patch", placed.string(), "--at", "0,0"}).status, 0);
  for (const int cell : {0, 1, kSide, kSide + 1}) expected[static_cast<std::size_t>(cell)] = 1.0F;
  EXPECT_EQ(CellsOf(server_->stub(), "m"), expected);
  struct BadPatch {
    const char* name;
    double resolution;
    const char* origin;
    const char* fragment;
  };
  for (const BadPatch& bad :
       {BadPatch{"fine", 0.05, "[0.5, 0.3, 0]", "resolution 0.05 m/cell is not the map's 0.1"},
        BadPatch{"off", 0.1, "[0.55, 0.3, 0]", "not on a cell corner"},
        BadPatch{"out", 0.1, "[-0.5, 0.3, 0]", "outside"},
        BadPatch{"turned", 0.1, "[0.5, 0.3, 1.0]", "yaw"}}) {
    const fs::path patch = WriteYamlPatch(dir_.path(), bad.name, bad.resolution, bad.origin);
    ExpectError({"update", "m", "--patch", patch.string()}, 1, bad.fragment);
  }
  EXPECT_EQ(CellsOf(server_->stub(), "m"), expected);
}

TEST_F(ClientTest, AWorldCornerOnARotatedMapsEdgeIsInside) {
  // 40 x 20 cells of 0.1 m turned a quarter: cell (0, 3)'s corner is at (0.7, 2.0), where
  // cos(pi / 2) = 6e-17 would put it a hair outside.
  io::testing::WritePgm(dir_ / "turned.pgm", 40, 20, 255, std::vector<std::uint16_t>(800, 254));
  io::testing::WriteFile(
      dir_ / "turned.yaml",
      "image: turned.pgm\nresolution: 0.1\norigin: [1.0, 2.0, 1.5707963267948966]"
      "\nnegate: 0\noccupied_thresh: 0.65\nfree_thresh: 0.196\n");
  ASSERT_EQ(Fcmi({"create", "r", (dir_ / "turned.yaml").string(), "--beams", "8"}).status, 0);
  const fs::path one = dir_ / "one.npy";
  io::testing::WriteFile(
      one, io::testing::NpyBytes(1, "{'descr': '<f4', 'fortran_order': False, 'shape': (1, 1), }\n",
                                 io::testing::FloatBytes({1.0F})));
  const CommandResult run = Fcmi({"update", "r", "--patch", one.string(), "--at-world", "0.7,2.0"});
  ASSERT_EQ(run.status, 0) << run.err;
  const std::vector<float> cells = CellsOf(server_->stub(), "r");
  ASSERT_EQ(cells.size(), 800U);
  EXPECT_EQ(cells[3 * 40 + 0], 1.0F);
  EXPECT_EQ(std::count(cells.begin(), cells.end(), 1.0F), 1);
}

TEST_F(ClientTest, SurfaceToNpyAndAPictureWithTheVersion) {
  ASSERT_EQ(Fcmi({"create", "m", (kMaps / "classroom_incomplete_small.yaml").string()}).status, 0);
  const fs::path npy = dir_ / "s.npy";
  const fs::path png = dir_ / "s.png";
  const CommandResult run = Fcmi({"surface", "m", "--out", npy.string(), "--png", png.string(),
                                  "--roi", "10,5,40,30", "--encoding", "uint16", "--json"});
  ASSERT_EQ(run.status, 0) << run.err;
  const io::testing::SimpleNpy surface = io::testing::ParseNpyFloat32(io::testing::ReadFile(npy));
  EXPECT_EQ(surface.shape, (std::vector<std::size_t>{30, 40}));
  EXPECT_GT(*std::max_element(surface.values.begin(), surface.values.end()), 0.0F);
  int w = 0;
  int h = 0;
  int c = 0;
  ASSERT_EQ(stbi_info(png.c_str(), &w, &h, &c), 1);
  EXPECT_GT(w, 40);
  EXPECT_NE(run.out.find("\"region\": [10, 5, 40, 30]"), std::string::npos) << run.out;
  const CommandResult best = Fcmi({"surface", "m", "--fov", "90", "--best-heading"});
  ASSERT_EQ(best.status, 0) << best.err;
  ExpectError({"surface", "m", "--roi", "80,80,40,40"}, 1, "region");
  ExpectError({"surface", "m", "--heading", "10", "--best-heading"}, 2, "excludes");
  // A fixed heading needs a limited field of view: the map's sees all around.
  ExpectError({"surface", "m", "--heading", "10"}, 2, "give --fov");
  ExpectError({"surface", "m", "--heading", "10", "--fov", "360"}, 2, "lower --fov");
  EXPECT_EQ(Fcmi({"surface", "m", "--heading", "10", "--fov", "90"}).status, 0);
  // Outputs are checked before the fetch and written all or none; one on standard output
  // sends the summary to standard error.
  ExpectError({"surface", "m", "--out", npy.string(), "--png", npy.string()}, 2, "same file");
  const fs::path lone_png = dir_ / "lone.png";
  ExpectError({"surface", "m", "--png", lone_png.string(), "--out", (dir_ / "no/s.npy").string()},
              1, "no");
  EXPECT_FALSE(fs::exists(lone_png));
  const CommandResult piped = Fcmi({"surface", "m", "--out", "-"});
  ASSERT_EQ(piped.status, 0) << piped.err;
  EXPECT_EQ(piped.out.rfind("\x93NUMPY", 0), 0U);
  EXPECT_NE(piped.err.find("version"), std::string::npos) << piped.err;
}

TEST_F(ClientTest, ViewpointsEvalAndWatch) {
  ASSERT_EQ(Fcmi({"create", "m", (kMaps / "classroom_incomplete_small.yaml").string()}).status, 0);
  const CommandResult table = Fcmi({"viewpoints", "m", "-k", "3", "--min-separation", "2"});
  ASSERT_EQ(table.status, 0) << table.err;
  EXPECT_NE(table.out.find("rank"), std::string::npos);
  EXPECT_EQ(std::count(table.out.begin(), table.out.end(), '\n'), 5) << table.out;
  const CommandResult fleet =
      Fcmi({"viewpoints", "m", "-k", "3", "--conditioned", "--claimed", "40,40", "--json"});
  ASSERT_EQ(fleet.status, 0) << fleet.err;
  const std::vector<double> xs = JsonNumbers(fleet.out, "x");
  const std::vector<double> ys = JsonNumbers(fleet.out, "y");
  ASSERT_EQ(xs.size(), 3U);
  const CommandResult limited = Fcmi({"viewpoints", "m", "-k", "2", "--fov", "90", "--json"});
  ASSERT_EQ(limited.status, 0) << limited.err;
  EXPECT_EQ(JsonNumbers(limited.out, "heading").size(), 2U);

  const CommandResult eval =
      Fcmi({"eval", "m", "--pose", std::to_string(xs[0]) + "," + std::to_string(ys[0]), "--pose",
            "1000,1000", "--json"});
  ASSERT_EQ(eval.status, 0) << eval.err;
  const std::vector<double> mi = JsonNumbers(eval.out, "mi");
  ASSERT_EQ(mi.size(), 2U);
  EXPECT_GT(mi[0], 0.0);
  EXPECT_EQ(mi[1], 0.0);
  ExpectError({"eval", "m", "--pose", "1,1", "--fov", "90"}, 1, "heading");
  // Two headings at one point are told apart in the output.
  const CommandResult headed =
      Fcmi({"eval", "m", "--pose", "1,1,0", "--pose", "1,1,90", "--fov", "90", "--json"});
  ASSERT_EQ(headed.status, 0) << headed.err;
  const std::vector<double> headings = JsonNumbers(headed.out, "heading");
  ASSERT_EQ(headings.size(), 2U) << headed.out;
  EXPECT_NEAR(headings[0], 0.0, 1e-9);
  EXPECT_NEAR(headings[1], std::numbers::pi / 2, 1e-9);  // JSON keeps 10 digits
  const CommandResult eval_table = Fcmi({"eval", "m", "--pose", "1,1,90", "--fov", "90"});
  ASSERT_EQ(eval_table.status, 0) << eval_table.err;
  EXPECT_NE(eval_table.out.find("heading (deg)"), std::string::npos) << eval_table.out;
  EXPECT_NE(eval_table.out.find(" 90.0 "), std::string::npos) << eval_table.out;

  // A picture directory that cannot be made is refused before the watch prints anything.
  const fs::path not_a_directory = dir_ / "plain-file";
  std::ofstream(not_a_directory) << "x";
  const CommandResult refused =
      Fcmi({"watch", "m", "--count", "1", "--png-dir", (not_a_directory / "pictures").string()});
  EXPECT_EQ(refused.status, 1);
  EXPECT_NE(refused.err.find("Not a directory"), std::string::npos) << refused.err;
  EXPECT_EQ(refused.out, "");

  const fs::path pictures = dir_ / "versions";
  const CommandResult watch =
      Fcmi({"watch", "m", "-k", "2", "--count", "1", "--json", "--png-dir", pictures.string()});
  ASSERT_EQ(watch.status, 0) << watch.err;
  EXPECT_EQ(std::count(watch.out.begin(), watch.out.end(), '\n'), 1) << watch.out;
  ASSERT_TRUE(fs::exists(pictures / "m-v0.png"));
  // The picture has the map's layout, and the best viewpoint is ringed in red where it is.
  int w = 0;
  int h = 0;
  int channels = 0;
  unsigned char* pixels = stbi_load((pictures / "m-v0.png").c_str(), &w, &h, &channels, 3);
  ASSERT_NE(pixels, nullptr);
  const io::HeatmapLayout layout =
      io::ComputeHeatmapLayout(GridGeometry{90, 90, 1.0, {}}, io::HeatmapOptions{});
  EXPECT_EQ(w, layout.width);
  EXPECT_EQ(h, layout.height);
  const std::vector<double> cx = JsonNumbers(watch.out, "cell_x");
  const std::vector<double> cy = JsonNumbers(watch.out, "cell_y");
  ASSERT_EQ(cx.size(), 2U);
  auto red_near = [&](int cell_x, int cell_y) {
    int red = 0;
    const int left = layout.CellLeft(cell_x) - layout.scale;
    const int top = layout.CellTop(cell_y, 90) - layout.scale;
    for (int y = std::max(0, top); y < std::min(h, top + 3 * layout.scale); ++y) {
      for (int x = std::max(0, left); x < std::min(w, left + 3 * layout.scale); ++x) {
        const unsigned char* p = pixels + 3 * (static_cast<std::size_t>(y) * w + x);
        red += p[0] == 255 && p[1] == 48 && p[2] == 48 ? 1 : 0;
      }
    }
    return red;
  };
  EXPECT_GT(red_near(static_cast<int>(cx[0]), static_cast<int>(cy[0])), 20);
  // Far from both viewpoints there is no ring.
  const int far_x = cx[0] < 45 ? 85 : 4;
  const int far_y = cy[0] < 45 ? 85 : 4;
  if (std::abs(far_x - cx[1]) > 10 || std::abs(far_y - cy[1]) > 10) {
    EXPECT_EQ(red_near(far_x, far_y), 0);
  }
  stbi_image_free(pixels);
  ExpectError({"watch", "nope", "--count", "1"}, 1, "no map nope");
}

// Pixels that differ between two PNG files of one size (-1 if they cannot be compared).
int DifferingPixels(const fs::path& a, const fs::path& b) {
  int w[2] = {0, 0};
  int h[2] = {0, 0};
  int channels = 0;
  unsigned char* pa = stbi_load(a.c_str(), &w[0], &h[0], &channels, 3);
  unsigned char* pb = stbi_load(b.c_str(), &w[1], &h[1], &channels, 3);
  int differing = -1;
  if (pa != nullptr && pb != nullptr && w[0] == w[1] && h[0] == h[1]) {
    differing = 0;
    for (std::size_t i = 0; i < static_cast<std::size_t>(w[0]) * h[0]; ++i) {
      differing += std::equal(pa + 3 * i, pa + 3 * i + 3, pb + 3 * i) ? 0 : 1;
    }
  }
  stbi_image_free(pa);
  stbi_image_free(pb);
  return differing;
}

TEST_F(ClientTest, PicturesAndHeadingsFollowTheFieldOfView) {
  ASSERT_EQ(
      Fcmi({"create", "m", (kMaps / "classroom_incomplete_small.yaml").string(), "--beams", "36"})
          .status,
      0);
  const fs::path mi = dir_ / "mi.npy";
  const fs::path headings = dir_ / "headings.npy";
  const CommandResult best = Fcmi({"surface", "m", "--fov", "90", "--out", mi.string(),
                                   "--best-heading-out", headings.string()});
  ASSERT_EQ(best.status, 0) << best.err;
  const io::testing::SimpleNpy read = io::testing::ParseNpyFloat32(io::testing::ReadFile(headings));
  EXPECT_EQ(read.shape, (std::vector<std::size_t>{90, 90}));
  for (const float heading : read.values) {
    ASSERT_LE(std::abs(heading), 3.1416F);
  }
  const fs::path unused = dir_ / "unused.npy";
  ExpectError({"surface", "m", "--best-heading-out", unused.string()}, 2, "360 degree");
  EXPECT_FALSE(fs::exists(unused));
  ExpectError({"surface", "m", "--roi", "1.7,2,5,3"}, 2, "whole numbers");
  ExpectError({"surface", "m", "--roi", "0,0,5e9,3"}, 2, "whole numbers");

  // A watch's picture shows the surface its viewpoints were picked on: here the best heading's.
  const fs::path pictures = dir_ / "pictures";
  const CommandResult watch = Fcmi(
      {"watch", "m", "-k", "2", "--fov", "90", "--count", "1", "--png-dir", pictures.string()});
  ASSERT_EQ(watch.status, 0) << watch.err;
  const fs::path narrow = dir_ / "narrow.png";
  const fs::path full = dir_ / "full.png";
  ASSERT_EQ(Fcmi({"surface", "m", "--fov", "90", "--png", narrow.string()}).status, 0);
  ASSERT_EQ(Fcmi({"surface", "m", "--png", full.string()}).status, 0);
  const int from_narrow = DifferingPixels(pictures / "m-v0.png", narrow);
  const int from_full = DifferingPixels(pictures / "m-v0.png", full);
  ASSERT_GE(from_narrow, 0);
  EXPECT_LT(10 * from_narrow, from_full) << from_narrow << " " << from_full;
  // A watch that fails makes no directory.
  ExpectError({"watch", "nope", "--count", "1", "--png-dir", (dir_ / "made").string()}, 1,
              "no map nope");
  EXPECT_FALSE(fs::exists(dir_ / "made"));
}

// A large map goes up in bands after its creation: when a band is refused, the map it was
// filling is deleted, so that nothing half-made stays behind under its ID.
TEST(ClientCreate, AFailedUploadLeavesNoMapBehind) {
  io::testing::TempDir dir;
  const int port = testing::FreePort();
  // Below one row of the map: its bands are sized to the limit, but never below a row.
  testing::ServerProcess server(dir / "data", port, {"--max-patch-cells", "500"});
  ASSERT_TRUE(server.started());
  const fs::path map = dir / "big.npy";
  io::testing::WriteFile(
      map, io::testing::NpyBytes(
               1, "{'descr': '<f4', 'fortran_order': False, 'shape': (1100, 1000), }\n",
               io::testing::FloatBytes(std::vector<float>(1100 * 1000, 0.0F))));
  const std::string address = "127.0.0.1:" + std::to_string(port);
  const CommandResult run = io::testing::RunCommand(
      kFcmi, {"create", "big", map.string(), "--beams", "8", "--server", address}, dir.path());
  EXPECT_EQ(run.status, 1) << run.err;
  EXPECT_NE(run.err.find("patch limit"), std::string::npos) << run.err;
  EXPECT_NE(run.err.find("the partly uploaded map was deleted"), std::string::npos) << run.err;
  const CommandResult list =
      io::testing::RunCommand(kFcmi, {"list", "--server", address}, dir.path());
  EXPECT_EQ(list.status, 0);
  EXPECT_EQ(list.out.find("big"), std::string::npos) << list.out;
}

TEST(ClientTokens, TokenFlagAndEnvironment) {
  io::testing::TempDir dir;
  std::ofstream(dir / "tokens") << "reader-token read\n";
  const int port = testing::FreePort();
  testing::ServerProcess server(dir / "data", port, {"--tokens", (dir / "tokens").string()});
  ASSERT_TRUE(server.started());
  const std::string address = "127.0.0.1:" + std::to_string(port);
  const CommandResult without =
      io::testing::RunCommand(kFcmi, {"list", "--server", address}, dir.path());
  EXPECT_EQ(without.status, 1);
  EXPECT_NE(without.err.find("bearer token"), std::string::npos) << without.err;
  const CommandResult with = io::testing::RunCommand(
      kFcmi, {"list", "--server", address, "--token", "reader-token"}, dir.path());
  EXPECT_EQ(with.status, 0) << with.err;
  const CommandResult writes =
      io::testing::RunCommand("env",
                              {"FCMI_TOKEN=reader-token", kFcmi.string(), "create", "m",
                               (kMaps / "bucket.yaml").string(), "--server", address},
                              dir.path());
  EXPECT_EQ(writes.status, 1);
  EXPECT_NE(writes.err.find("only read"), std::string::npos) << writes.err;
  EXPECT_EQ(io::testing::RunCommand(kFcmi, {"health", "--server", address}, dir.path()).status, 0);
}

TEST_F(ClientTest, AnUnreachableServerIsExitStatusThree) {
  const CommandResult run = io::testing::RunCommand(
      kFcmi, {"list", "--server", "127.0.0.1:1", "--timeout", "2"}, dir_.path());
  EXPECT_EQ(run.status, 3) << run.err;
  EXPECT_NE(run.err.find("cannot reach the server at 127.0.0.1:1"), std::string::npos) << run.err;
}

// A peer that takes the connection and never answers (as a host that drops packets, the call
// waits for a connection until its deadline) is unreachable too, not a failed call.
TEST_F(ClientTest, AServerThatNeverAnswersIsExitStatusThree) {
  const SilentListener listener;
  ASSERT_TRUE(listener.ok());
  const std::string server = listener.address();
  const CommandResult run =
      io::testing::RunCommand(kFcmi, {"list", "--server", server, "--timeout", "1.5"}, dir_.path());
  EXPECT_EQ(run.status, 3) << run.err;
  EXPECT_NE(run.err.find("cannot reach the server at " + server + ": no connection within 1.5 s"),
            std::string::npos)
      << run.err;
}

// A TLS file that is empty, a directory or not PEM is refused with its reason, never taken as
// "no CA given", which would trust the system's roots instead.
TEST_F(ClientTest, BadTlsFilesAreRefused) {
  const fs::path empty = dir_ / "empty.pem";
  io::testing::WriteFile(empty, "");
  const fs::path garbage = dir_ / "garbage.pem";
  io::testing::WriteFile(garbage, "not a certificate\n");
  const fs::path folder = dir_ / "folder";
  fs::create_directory(folder);
  for (const char* option : {"--tls-ca", "--tls-cert"}) {
    SCOPED_TRACE(option);
    ExpectError({"list", option, empty.string()}, 1,
                std::string(option) + " " + empty.string() + ": the file is empty");
    ExpectError({"list", option, folder.string()}, 1, "a directory, not a file");
    ExpectError({"list", option, garbage.string()}, 1, "-----BEGIN");
    ExpectError({"list", option, (dir_ / "missing.pem").string()}, 1, "No such file");
  }
  const fs::path cert = dir_ / "cert.pem";
  io::testing::WriteFile(cert, "-----BEGIN CERTIFICATE-----\n-----END CERTIFICATE-----\n");
  ExpectError({"list", "--tls-cert", cert.string(), "--tls-key", empty.string()}, 1,
              "--tls-key " + empty.string() + ": the file is empty");
}

// A watch has no deadline, but waits for its connection no longer than --timeout.
TEST_F(ClientTest, AWatchGivesUpConnectingAfterTheTimeout) {
  const SilentListener listener;
  ASSERT_TRUE(listener.ok());
  const std::string server = listener.address();
  // `timeout` ends a watch that would wait on: status 124, not the 3 expected.
  const CommandResult run = io::testing::RunCommand(
      "timeout", {"10", kFcmi.string(), "watch", "m", "--server", server, "--timeout", "1"},
      dir_.path());
  EXPECT_EQ(run.status, 3) << run.err;
  EXPECT_NE(run.err.find("cannot reach the server at " + server +
                         ": no connection within 1 s (--timeout)"),
            std::string::npos)
      << run.err;
}

// A map whose cells do not fit one reply of the server's (here 5 MiB) is drawn from bands of
// rows: the walls of the last band are where the map has them.
// A 1200 x 1250 map (6 MB of cells), free but for a 20-cell square of wall at (600, 1200).
constexpr int kWalledWidth = 1200;
constexpr int kWalledHeight = 1250;

bool InWalledSquare(int x, int y) { return x >= 600 && x < 620 && y >= 1200 && y < 1220; }

fs::path WriteWalledMap(const io::testing::TempDir& dir) {
  std::vector<float> cells(static_cast<std::size_t>(kWalledWidth) * kWalledHeight, 0.0F);
  for (int y = 0; y < kWalledHeight; ++y) {
    for (int x = 0; x < kWalledWidth; ++x) {
      if (InWalledSquare(x, y)) cells[static_cast<std::size_t>(y) * kWalledWidth + x] = 1.0F;
    }
  }
  const fs::path map = dir / "big.npy";
  io::testing::WriteFile(
      map, io::testing::NpyBytes(
               1, "{'descr': '<f4', 'fortran_order': False, 'shape': (1250, 1200), }\n",
               io::testing::FloatBytes(cells)));
  return map;
}

// The heatmap shows the square's wall black, and nothing else.
void ExpectWalledSquareDrawn(const fs::path& png) {
  int w = 0;
  int h = 0;
  int channels = 0;
  unsigned char* pixels = stbi_load(png.c_str(), &w, &h, &channels, 3);
  ASSERT_NE(pixels, nullptr);
  const io::HeatmapLayout layout = io::ComputeHeatmapLayout(
      GridGeometry{kWalledWidth, kWalledHeight, 1.0, {}}, io::HeatmapOptions{});
  auto black = [&](int x, int y) {
    const int px = layout.CellLeft(x);
    const int py = layout.CellTop(y, kWalledHeight);
    const unsigned char* p = pixels + 3 * (static_cast<std::size_t>(py) * w + px);
    return p[0] == 0 && p[1] == 0 && p[2] == 0;
  };
  EXPECT_TRUE(black(610, 1210));
  EXPECT_FALSE(black(610, 1190));
  EXPECT_FALSE(black(100, 100));
  stbi_image_free(pixels);
}

TEST(ClientPictures, ARegionLargerThanOneReplyIsFetchedInBands) {
  io::testing::TempDir dir;
  const int port = testing::FreePort();
  testing::ServerProcess server(dir / "data", port, {"--max-message-bytes", "5242880"});
  ASSERT_TRUE(server.started());
  const fs::path map = WriteWalledMap(dir);
  const std::string address = "127.0.0.1:" + std::to_string(port);
  const CommandResult created = io::testing::RunCommand(
      kFcmi, {"create", "big", map.string(), "--beams", "8", "--server", address}, dir.path());
  ASSERT_EQ(created.status, 0) << created.err;
  const fs::path png = dir / "big.png";
  const CommandResult drawn = io::testing::RunCommand(
      kFcmi, {"surface", "big", "--png", png.string(), "--server", address}, dir.path());
  ASSERT_EQ(drawn.status, 0) << drawn.err;
  ExpectWalledSquareDrawn(png);
}

TEST(ClientLimits, BandsFitTheLimitsTheServerReports) {
  io::testing::TempDir dir;
  const int port = testing::FreePort();
  constexpr int kMessageBytes = 1 << 20;  // a quarter of the client's own largest band
  constexpr int kPatchCells = 100000;
  testing::ServerProcess server(dir / "data", port,
                                {"--max-message-bytes", std::to_string(kMessageBytes),
                                 "--max-patch-cells", std::to_string(kPatchCells)});
  ASSERT_TRUE(server.started());
  const std::string address = "127.0.0.1:" + std::to_string(port);
  auto fcmi = [&](std::vector<std::string> args) {
    args.insert(args.end(), {"--server", address});
    return io::testing::RunCommand(kFcmi, args, dir.path());
  };
  const CommandResult info = fcmi({"info", "--json"});
  ASSERT_EQ(info.status, 0) << info.err;
  EXPECT_NE(info.out.find("\"max_message_bytes\": " + std::to_string(kMessageBytes)),
            std::string::npos)
      << info.out;
  EXPECT_NE(info.out.find("\"max_patch_cells\": " + std::to_string(kPatchCells)), std::string::npos)
      << info.out;
  const CommandResult text = fcmi({"info"});
  ASSERT_EQ(text.status, 0) << text.err;
  EXPECT_EQ(text.out.rfind("fcmi-server ", 0), 0U) << text.out;
  const CommandResult created =
      fcmi({"create", "big", WriteWalledMap(dir).string(), "--beams", "8"});
  ASSERT_EQ(created.status, 0) << created.err;
  // Each band is one update of whole rows within the patch limit.
  constexpr int kRowsPerBand = kPatchCells / kWalledWidth;
  const CommandResult got = fcmi({"get", "big", "--json"});
  ASSERT_EQ(got.status, 0) << got.err;
  EXPECT_NE(got.out.find("\"version\": " +
                         std::to_string((kWalledHeight + kRowsPerBand - 1) / kRowsPerBand)),
            std::string::npos)
      << got.out;
  const fs::path png = dir / "big.png";
  const CommandResult drawn = fcmi({"surface", "big", "--png", png.string()});
  ASSERT_EQ(drawn.status, 0) << drawn.err;
  ExpectWalledSquareDrawn(png);
}

}  // namespace
}  // namespace fcmi::server
