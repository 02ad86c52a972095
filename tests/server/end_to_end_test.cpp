// The real fcmi-server binary: started, driven over gRPC, killed with SIGKILL in the middle of
// a stream of updates, restarted; every acknowledged update must survive.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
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
constexpr int kClients = 3;
constexpr int kKills = 20;

std::string MapId(int client) { return "survivor-" + std::to_string(client); }

v1::UpdateMapRequest RandomPatch(std::mt19937_64& rng, const std::string& id,
                                 std::vector<float>& cells) {
  v1::UpdateMapRequest request;
  request.set_map_id(id);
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
      cells[static_cast<std::size_t>(y + r) * kWidth + (x + c)] = v;
    }
  }
  return request;
}

std::vector<float> StoredCells(v1::Fcmi::Stub& stub, const std::string& id,
                               std::uint64_t* version) {
  grpc::ClientContext context;
  v1::GetMapRequest request;
  request.set_map_id(id);
  request.set_include_cells(true);
  v1::GetMapResponse reply;
  EXPECT_TRUE(stub.GetMap(&context, request, &reply).ok()) << id;
  *version = reply.info().version();
  return {reply.cells().values().begin(), reply.cells().values().end()};
}

// What one client knows of its map: the state after its last acknowledged update, and the
// state the update in flight would give.
struct ClientRecord {
  std::vector<float> acknowledged = std::vector<float>(kWidth * kHeight, 0.5F);
  std::uint64_t version = 0;
  std::vector<float> in_flight;
};

std::uintmax_t StoreBytes(const fs::path& dir) {
  std::uintmax_t bytes = 0;
  for (const char* name : {"fcmi.sqlite3", "fcmi.sqlite3-wal"}) {
    std::error_code error;
    const auto size = fs::file_size(dir / name, error);
    if (!error) bytes += size;
  }
  return bytes;
}

// Seeded: several clients stream updates to their own maps; the server is killed with SIGKILL
// at random moments and restarted. After every restart each map holds exactly its client's
// acknowledged updates (plus, at most, the one in flight, whole), and the server starts in
// bounded time.
TEST(EndToEnd, AcknowledgedUpdatesSurviveRepeatedSigkill) {
  const fs::path dir = fs::temp_directory_path() / ("fcmi-e2e-" + std::to_string(getpid()));
  fs::remove_all(dir);
  const int port = testing::FreePort();
  std::mt19937_64 rng(2024);
  std::vector<ClientRecord> records(kClients);
  {
    ServerProcess server(dir, port);
    ASSERT_TRUE(server.started());
    for (int c = 0; c < kClients; ++c) {
      grpc::ClientContext context;
      v1::CreateMapRequest create;
      create.set_map_id(MapId(c));
      create.mutable_geometry()->set_width(kWidth);
      create.mutable_geometry()->set_height(kHeight);
      create.mutable_geometry()->set_resolution(0.1);
      for (const float v : records[c].acknowledged) {
        create.mutable_cells()->mutable_occupancy()->add_values(v);
      }
      create.mutable_settings()->mutable_sensor()->set_beams(32);
      v1::MapInfo info;
      ASSERT_TRUE(server.stub().CreateMap(&context, create, &info).ok());
    }
  }
  std::uint64_t checked = 0;
  double slowest_start = 0.0;
  for (int kill = 0; kill <= kKills; ++kill) {
    const auto start = std::chrono::steady_clock::now();
    const std::uintmax_t bytes = StoreBytes(dir);
    ServerProcess server(dir, port);
    ASSERT_TRUE(server.started()) << "restart " << kill;
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    slowest_start = std::max(slowest_start, seconds);
    std::printf("[crash] restart %2d: store %8ju bytes, serving after %.3f s\n", kill, bytes,
                seconds);
    for (int c = 0; c < kClients; ++c) {
      ClientRecord& record = records[static_cast<std::size_t>(c)];
      std::uint64_t version = 0;
      const std::vector<float> cells = StoredCells(server.stub(), MapId(c), &version);
      if (version == record.version) {
        ASSERT_EQ(cells, record.acknowledged) << "restart " << kill << " map " << c;
      } else {
        // The update in flight when the server died landed whole.
        ASSERT_EQ(version, record.version + 1) << "restart " << kill << " map " << c;
        ASSERT_EQ(cells, record.in_flight) << "restart " << kill << " map " << c;
        record.acknowledged = cells;
        record.version = version;
      }
      checked += record.version;
    }
    if (kill == kKills) break;
    std::atomic<bool> stop{false};
    std::vector<std::thread> clients;
    for (int c = 0; c < kClients; ++c) {
      clients.emplace_back([&, c] {
        ClientRecord& record = records[static_cast<std::size_t>(c)];
        std::mt19937_64 local(static_cast<std::uint64_t>(kill * kClients + c));
        while (!stop) {
          record.in_flight = record.acknowledged;
          const v1::UpdateMapRequest update = RandomPatch(local, MapId(c), record.in_flight);
          grpc::ClientContext context;
          v1::UpdateMapResponse reply;
          if (!server.stub().UpdateMap(&context, update, &reply).ok()) break;
          record.acknowledged = record.in_flight;
          record.version = reply.version();
        }
      });
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50 + rng() % 300));
    server.Signal(SIGKILL);
    stop = true;
    for (auto& t : clients) t.join();
  }
  std::printf(
      "[crash] %d kills survived; %ju acknowledged map versions checked; slowest start "
      "%.3f s\n",
      kKills, static_cast<std::uintmax_t>(checked), slowest_start);
  EXPECT_LT(slowest_start, 10.0);
  {
    ServerProcess server(dir, port);
    ASSERT_TRUE(server.started());
    // SIGTERM stops it cleanly.
    const int status = server.Signal(SIGTERM);
    EXPECT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 0);
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace fcmi::server
