// Load: many clients against the real fcmi-server binary for a fixed time, mixing updates,
// surfaces, viewpoints and watch streams across several maps. Reports p50, p99 and max latency
// per RPC, errors (none expected) and the server's peak memory; a subscriber that never reads
// must not grow the server's memory, and the map and cell limits must hold under load.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdio>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <thread>

#include "../io/test_util.hpp"
#include "server_process.hpp"

namespace fcmi::server {
namespace {

int EnvInt(const char* name, int fallback) {
  const char* value = std::getenv(name);
  return value != nullptr ? std::atoi(value) : fallback;
}

// kB of a process's VmRSS or VmHWM.
long StatusKb(pid_t pid, const std::string& field) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(status, line);) {
    if (line.rfind(field, 0) == 0) return std::atol(line.c_str() + field.size());
  }
  return 0;
}

v1::CreateMapRequest RandomMap(const std::string& id, int side, std::mt19937_64& rng) {
  v1::CreateMapRequest r;
  r.set_map_id(id);
  r.mutable_geometry()->set_width(side);
  r.mutable_geometry()->set_height(side);
  r.mutable_geometry()->set_resolution(0.05);
  std::uniform_real_distribution<float> unit(0.0F, 1.0F);
  auto* values = r.mutable_cells()->mutable_occupancy()->mutable_values();
  values->Reserve(side * side);
  for (int i = 0; i < side * side; ++i) values->Add(unit(rng) < 0.7F ? 0.05F : unit(rng));
  return r;
}

class LatencyLog {
 public:
  void Add(const std::string& rpc, double ms, bool ok) {
    const std::scoped_lock lock(mutex_);
    samples_[rpc].push_back(ms);
    errors_ += ok ? 0 : 1;
  }
  void Print() {
    const std::scoped_lock lock(mutex_);
    for (auto& [rpc, ms] : samples_) {
      std::sort(ms.begin(), ms.end());
      std::printf("[load] %-14s %7zu calls  p50 %8.2f ms  p99 %8.2f ms  max %8.2f ms\n",
                  rpc.c_str(), ms.size(), ms[ms.size() / 2],
                  ms[static_cast<std::size_t>(0.99 * (ms.size() - 1))], ms.back());
    }
  }
  [[nodiscard]] long errors() const { return errors_; }

 private:
  std::mutex mutex_;
  std::map<std::string, std::vector<double>> samples_;
  long errors_ = 0;
};

TEST(Load, ManyClientsMixedCallsNoErrorsBoundedMemory) {
  const int clients = EnvInt("FCMI_LOAD_CLIENTS", 32);
  const int seconds = EnvInt("FCMI_LOAD_SECONDS", 60);
  const int side = EnvInt("FCMI_LOAD_SIDE", 1000);
  constexpr int kMaps = 3;
  io::testing::TempDir dir;
  const int port = testing::FreePort();
  // Room for the load's maps and a few small ones: the limits are reached during the load.
  constexpr int kMaxMaps = kMaps + 4;
  const long total_cells = static_cast<long>(kMaps) * side * side + 4L * 64 * 64;
  testing::ServerProcess server(
      dir / "data", port,
      {"--max-maps", std::to_string(kMaxMaps), "--max-total-cells", std::to_string(total_cells)});
  ASSERT_TRUE(server.started());
  std::mt19937_64 rng(5);
  for (int m = 0; m < kMaps; ++m) {
    grpc::ClientContext context;
    v1::MapInfo info;
    ASSERT_TRUE(server.stub()
                    .CreateMap(&context, RandomMap("load-" + std::to_string(m), side, rng), &info)
                    .ok());
  }
  // A subscriber that asks for whole surfaces and never reads them.
  grpc::ClientContext stalled_context;
  v1::WatchRequest stalled_request;
  stalled_request.mutable_surface()->set_map_id("load-0");
  auto stalled = server.stub().Watch(&stalled_context, stalled_request);
  std::this_thread::sleep_for(std::chrono::seconds(2));
  const long rss_before = StatusKb(server.pid(), "VmRSS:");

  LatencyLog log;
  std::atomic<bool> stop{false};
  std::vector<std::thread> threads;
  for (int c = 0; c < clients; ++c) {
    threads.emplace_back([&, c] {
      std::mt19937_64 local(static_cast<std::uint64_t>(c));
      const std::string id = "load-" + std::to_string(c % kMaps);
      for (int i = 0; !stop; ++i) {
        grpc::ClientContext context;
        context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
        const auto start = std::chrono::steady_clock::now();
        grpc::Status status;
        std::string rpc;
        switch (i % 4) {
          case 0: {
            rpc = "UpdateMap";
            v1::UpdateMapRequest r;
            r.set_map_id(id);
            v1::Patch* p = r.add_patches();
            p->set_x(static_cast<std::uint32_t>(local() % (side - 32)));
            p->set_y(static_cast<std::uint32_t>(local() % (side - 32)));
            p->set_width(32);
            p->set_height(32);
            for (int k = 0; k < 32 * 32; ++k)
              p->mutable_cells()->mutable_occupancy()->add_values(0.3F);
            v1::UpdateMapResponse reply;
            status = server.stub().UpdateMap(&context, r, &reply);
            break;
          }
          case 1: {
            rpc = "GetViewpoints";
            v1::GetViewpointsRequest r;
            r.set_map_id(id);
            r.set_k(4);
            r.set_min_separation_m(2.0);
            v1::GetViewpointsResponse reply;
            status = server.stub().GetViewpoints(&context, r, &reply);
            break;
          }
          case 2: {
            rpc = "GetSurface";
            v1::GetSurfaceRequest r;
            r.set_map_id(id);
            r.mutable_region()->set_width(128);
            r.mutable_region()->set_height(128);
            auto reader = server.stub().GetSurface(&context, r);
            v1::SurfaceChunk chunk;
            while (reader->Read(&chunk)) {
            }
            status = reader->Finish();
            break;
          }
          default: {
            rpc = "Watch";
            v1::WatchRequest r;
            r.mutable_viewpoints()->set_map_id(id);
            r.mutable_viewpoints()->set_k(2);
            auto reader = server.stub().Watch(&context, r);
            v1::WatchEvent event;
            const bool got = reader->Read(&event);
            context.TryCancel();
            while (reader->Read(&event)) {
            }
            status = got ? grpc::Status::OK : reader->Finish();
          }
        }
        const double ms =
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                .count();
        if (!stop || status.ok()) log.Add(rpc, ms, status.ok());
      }
    });
  }
  // While the clients run, a prober fills the map count and asks for more cells than remain:
  // each is refused with RESOURCE_EXHAUSTED, and nothing else is disturbed.
  std::atomic<int> limit_refusals{0};
  std::atomic<int> limit_surprises{0};
  threads.emplace_back([&] {
    for (int m = 0; !stop; ++m) {
      const int cells_side = m % 2 == 0 ? 64 : 1024;  // the second never fits the budget
      grpc::ClientContext context;
      v1::CreateMapRequest r;
      r.set_map_id("extra-" + std::to_string(m));
      r.mutable_geometry()->set_width(cells_side);
      r.mutable_geometry()->set_height(cells_side);
      r.mutable_geometry()->set_resolution(1);
      v1::MapInfo info;
      const grpc::Status s = server.stub().CreateMap(&context, r, &info);
      const bool may_fit = cells_side == 64 && m / 2 < kMaxMaps - kMaps;
      if (s.error_code() == grpc::StatusCode::RESOURCE_EXHAUSTED) {
        ++limit_refusals;
      } else if (!(s.ok() && may_fit)) {
        ++limit_surprises;
        std::printf("[load] limit probe %d: %d %s\n", m, s.error_code(), s.error_message().c_str());
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(200));
    }
  });
  // Memory is compared from a third of the way in, once every client has its working set.
  std::this_thread::sleep_for(std::chrono::seconds(seconds / 3));
  const long rss_warm = StatusKb(server.pid(), "VmRSS:");
  std::this_thread::sleep_for(std::chrono::seconds(seconds - seconds / 3));
  stop = true;
  for (auto& t : threads) t.join();
  const long rss_after = StatusKb(server.pid(), "VmRSS:");
  const long peak = StatusKb(server.pid(), "VmHWM:");
  log.Print();
  std::printf(
      "[load] %d clients, %d s, %d maps of %d x %d: %ld errors; server RSS %ld MB before, %ld MB "
      "warm, %ld MB after, peak %ld MB\n",
      clients, seconds, kMaps, side, side, log.errors(), rss_before / 1024, rss_warm / 1024,
      rss_after / 1024, peak / 1024);
  EXPECT_EQ(log.errors(), 0);
  // The stalled subscriber holds at most a few surfaces in flight, not one per version: once
  // warm, the server's memory stays put.
  EXPECT_LT(rss_after - rss_warm, 200L * 1024);

  std::printf("[load] limits: %d creates refused during the load, %d unexpected answers\n",
              limit_refusals.load(), limit_surprises.load());
  EXPECT_GT(limit_refusals, 2 * seconds);
  EXPECT_EQ(limit_surprises, 0);
  stalled_context.TryCancel();
  grpc::ClientContext context;
  v1::GetMapRequest get;
  get.set_map_id("load-1");
  v1::GetMapResponse reply;
  EXPECT_TRUE(server.stub().GetMap(&context, get, &reply).ok());
}

}  // namespace
}  // namespace fcmi::server
