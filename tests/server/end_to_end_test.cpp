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

// A map of width x height cells of `resolution` metres, with `cells` (row-major) or all
// unknown when empty.
v1::CreateMapRequest MapRequest(const std::string& id, int width, int height, double resolution,
                                int beams, const std::vector<float>& cells = {}) {
  v1::CreateMapRequest create;
  create.set_map_id(id);
  create.mutable_geometry()->set_width(width);
  create.mutable_geometry()->set_height(height);
  create.mutable_geometry()->set_resolution(resolution);
  for (const float v : cells) create.mutable_cells()->mutable_occupancy()->add_values(v);
  create.mutable_settings()->mutable_sensor()->set_beams(beams);
  return create;
}

grpc::Status Create(v1::Fcmi::Stub& stub, const v1::CreateMapRequest& request) {
  grpc::ClientContext context;
  v1::MapInfo info;
  return stub.CreateMap(&context, request, &info);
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
      ASSERT_TRUE(Create(server.stub(),
                         MapRequest(MapId(c), kWidth, kHeight, 0.1, 32, records[c].acknowledged))
                      .ok());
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
  fs::remove_all(dir);
}

// SIGTERM while calls are in flight: a slow field-of-view surface, an open watch and a stream
// of updates, with a long first surface being computed. The server stops computing at once,
// ends every call (finished, or cancelled/unavailable) well within its grace period (5 s),
// exits with status 0, and every acknowledged update is in the store at the next start.
TEST(EndToEnd, SigtermWithCallsInFlightExitsCleanlyAndKeepsAcknowledgedUpdates) {
  const fs::path dir = fs::temp_directory_path() / ("fcmi-term-" + std::to_string(getpid()));
  fs::remove_all(dir);
  const int port = testing::FreePort();
  ClientRecord record;
  const std::string id = MapId(0);
  {
    ServerProcess server(dir, port);
    ASSERT_TRUE(server.started());
    ASSERT_TRUE(
        Create(server.stub(), MapRequest(id, kWidth, kHeight, 0.1, 32, record.acknowledged)).ok());
    // Unknown cells and many beams: its surfaces take seconds.
    ASSERT_TRUE(Create(server.stub(), MapRequest("slow", 700, 700, 0.05, 1024)).ok());
    std::atomic<bool> stop{false};
    std::vector<std::thread> calls;
    calls.reserve(3);
    std::vector<grpc::Status> ended(3);
    // A best-heading surface of the slow map, behind its first surface: cut short.
    calls.emplace_back([&] {
      grpc::ClientContext context;
      v1::GetSurfaceRequest request;
      request.set_map_id("slow");
      request.mutable_field_of_view()->set_fov(1.0);
      auto reader = server.stub().GetSurface(&context, request);
      v1::SurfaceChunk chunk;
      while (reader->Read(&chunk)) {
      }
      ended[0] = reader->Finish();
    });
    calls.emplace_back([&] {
      grpc::ClientContext context;
      v1::WatchRequest request;
      request.mutable_viewpoints()->set_map_id(id);
      request.mutable_viewpoints()->set_k(2);
      auto reader = server.stub().Watch(&context, request);
      v1::WatchEvent event;
      while (reader->Read(&event)) {
      }
      ended[1] = reader->Finish();
    });
    calls.emplace_back([&] {
      std::mt19937_64 local(7);
      while (!stop) {
        record.in_flight = record.acknowledged;
        const v1::UpdateMapRequest update = RandomPatch(local, id, record.in_flight);
        grpc::ClientContext context;
        v1::UpdateMapResponse reply;
        ended[2] = server.stub().UpdateMap(&context, update, &reply);
        if (!ended[2].ok()) break;
        record.acknowledged = record.in_flight;
        record.version = reply.version();
      }
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(500));
    const auto signalled = std::chrono::steady_clock::now();
    const int status = server.Signal(SIGTERM);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - signalled).count();
    stop = true;
    for (auto& t : calls) t.join();
    std::printf("[term] exit after %.3f s; surface %d, watch %d, last update %d; %ju updates\n",
                seconds, ended[0].error_code(), ended[1].error_code(), ended[2].error_code(),
                static_cast<std::uintmax_t>(record.version));
    EXPECT_TRUE(WIFEXITED(status));
    EXPECT_EQ(WEXITSTATUS(status), 0);
    EXPECT_LT(seconds, 4.0);
    EXPECT_GT(record.version, 0U);
    for (const grpc::Status& s : ended) {
      EXPECT_TRUE(s.ok() || s.error_code() == grpc::StatusCode::CANCELLED ||
                  s.error_code() == grpc::StatusCode::UNAVAILABLE)
          << s.error_code() << " " << s.error_message();
    }
  }
  ServerProcess server(dir, port);
  ASSERT_TRUE(server.started());
  std::uint64_t version = 0;
  const std::vector<float> cells = StoredCells(server.stub(), id, &version);
  if (version == record.version) {
    EXPECT_EQ(cells, record.acknowledged);
  } else {
    // The last update was applied and stored, but its answer was lost in the shutdown.
    EXPECT_EQ(version, record.version + 1);
    EXPECT_EQ(cells, record.in_flight);
  }
  fs::remove_all(dir);
}

// A map whose surface cannot be computed ends a watch of it as it ends the other calls. The
// server runs out of memory for real: its address space is capped below what the map needs.
TEST(EndToEnd, AWatchEndsWhenTheMapsSurfaceCannotBeComputed) {
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
  GTEST_SKIP() << "sanitizers reserve more address space than the cap allows";
#endif
  const fs::path dir = fs::temp_directory_path() / ("fcmi-e2e-oom-" + std::to_string(getpid()));
  ServerProcess server(dir, testing::FreePort(), {"--in-memory"},
                       {"prlimit", "--as=1200000000", "--"});
  ASSERT_TRUE(server.started());
  v1::CreateMapRequest create;
  create.set_map_id("huge");
  create.mutable_geometry()->set_width(4096);
  create.mutable_geometry()->set_height(4096);
  create.mutable_geometry()->set_resolution(0.05);
  v1::MapInfo info;
  {
    grpc::ClientContext context;
    ASSERT_TRUE(server.stub().CreateMap(&context, create, &info).ok());
  }
  v1::WatchRequest request;
  request.mutable_viewpoints()->set_map_id("huge");
  request.mutable_viewpoints()->set_k(1);
  request.mutable_viewpoints()->set_any_cell(true);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(20));
  auto reader = server.stub().Watch(&context, request);
  v1::WatchEvent event;
  EXPECT_FALSE(reader->Read(&event));
  const grpc::Status status = reader->Finish();
  EXPECT_EQ(status.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << status.error_message();
  EXPECT_NE(status.error_message().find("ran out of memory"), std::string::npos)
      << status.error_message();
  fs::remove_all(dir);
}

}  // namespace
}  // namespace fcmi::server
