// The real fcmi-server binary: started, driven over gRPC, killed with SIGKILL in the middle of
// a stream of updates, restarted; every acknowledged update must survive.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "fcmi/v1/fcmi.grpc.pb.h"
#include "server_process.hpp"

namespace fcmi::server {
namespace {

namespace fs = std::filesystem;
using testing::ServerProcess;

constexpr int kWidth = 64;
constexpr int kHeight = 48;

v1::UpdateMapRequest RandomPatch(std::mt19937_64& rng, std::vector<float>& record) {
  v1::UpdateMapRequest request;
  request.set_map_id("survivor");
  v1::Patch* patch = request.add_patches();
  const int w = 1 + static_cast<int>(rng() % 8);
  const int h = 1 + static_cast<int>(rng() % 8);
  const int x = static_cast<int>(rng() % (kWidth - w + 1));
  const int y = static_cast<int>(rng() % (kHeight - h + 1));
  patch->set_x(x);
  patch->set_y(y);
  patch->set_width(w);
  patch->set_height(h);
  for (int r = 0; r < h; ++r) {
    for (int c = 0; c < w; ++c) {
      const float v = static_cast<float>(rng() % 101) / 100.0F;
      patch->mutable_cells()->mutable_occupancy()->add_values(v);
      record[static_cast<std::size_t>(y + r) * kWidth + (x + c)] = v;
    }
  }
  return request;
}

std::vector<float> StoredCells(v1::Fcmi::Stub& stub, std::uint64_t* version) {
  grpc::ClientContext context;
  v1::GetMapRequest request;
  request.set_map_id("survivor");
  request.set_include_cells(true);
  v1::GetMapResponse reply;
  EXPECT_TRUE(stub.GetMap(&context, request, &reply).ok());
  *version = reply.info().version();
  return {reply.cells().values().begin(), reply.cells().values().end()};
}

TEST(EndToEnd, AcknowledgedUpdatesSurviveSigkill) {
  const fs::path dir = fs::temp_directory_path() / ("fcmi-e2e-" + std::to_string(getpid()));
  fs::remove_all(dir);
  const int port = testing::FreePort();
  std::mt19937_64 rng(2024);
  std::vector<float> acknowledged(kWidth * kHeight, 0.5F);
  std::uint64_t acked_version = 0;
  {
    ServerProcess server(dir, port);
    ASSERT_TRUE(server.started());
    grpc::ClientContext context;
    v1::CreateMapRequest create;
    create.set_map_id("survivor");
    create.mutable_geometry()->set_width(kWidth);
    create.mutable_geometry()->set_height(kHeight);
    create.mutable_geometry()->set_resolution(0.1);
    for (const float v : acknowledged) create.mutable_cells()->mutable_occupancy()->add_values(v);
    create.mutable_settings()->mutable_sensor()->set_beams(32);
    v1::MapInfo info;
    ASSERT_TRUE(server.stub().CreateMap(&context, create, &info).ok());
  }
  for (int round = 0; round < 4; ++round) {
    ServerProcess server(dir, port);
    ASSERT_TRUE(server.started()) << "round " << round;
    std::uint64_t version = 0;
    const std::vector<float> cells = StoredCells(server.stub(), &version);
    // The update in flight at the kill may or may not have landed; nothing else may differ.
    ASSERT_GE(version, acked_version);
    ASSERT_LE(version, acked_version + 1);
    if (version == acked_version) {
      ASSERT_EQ(cells, acknowledged) << "round " << round;
    }
    acknowledged = cells;
    acked_version = version;
    // Updates from a second thread while this one kills the server at a random moment.
    std::atomic<bool> stop{false};
    std::vector<float> record = acknowledged;
    std::thread client([&] {
      std::mt19937_64 local(static_cast<std::uint64_t>(round) + 7);
      while (!stop) {
        std::vector<float> next = record;
        const v1::UpdateMapRequest update = RandomPatch(local, next);
        grpc::ClientContext context;
        v1::UpdateMapResponse reply;
        if (!server.stub().UpdateMap(&context, update, &reply).ok()) break;
        record = next;
        acked_version = reply.version();
      }
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(100 + rng() % 300));
    server.Signal(SIGKILL);
    stop = true;
    client.join();
    acknowledged = record;
    ASSERT_GT(acked_version, 0U);
  }
  {
    ServerProcess server(dir, port);
    ASSERT_TRUE(server.started());
    std::uint64_t version = 0;
    (void)StoredCells(server.stub(), &version);
    EXPECT_GE(version, acked_version);
    // SIGTERM stops it cleanly.
    const int status = server.Signal(SIGTERM);
    EXPECT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 0);
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace fcmi::server
