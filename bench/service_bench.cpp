// The service over gRPC on 127.0.0.1: latency from an update to the new top-k on a watch
// stream, and throughput of concurrent clients mixing updates and reads.
#include <benchmark/benchmark.h>
#include <grpcpp/grpcpp.h>

#include <array>
#include <atomic>
#include <chrono>
#include <random>
#include <thread>

#include "bench_maps.hpp"
#include "fcmi/v1/fcmi.grpc.pb.h"
#include "fcmi_server.hpp"

namespace fcmi {
namespace {

struct Service {
  std::unique_ptr<server::FcmiServer> server;
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Fcmi::Stub> fcmi;  // the generated client
};

Service Start() {
  server::ServerOptions options;
  options.listen_address = "127.0.0.1:0";
  options.in_memory = true;
  Service s;
  s.server = std::make_unique<server::FcmiServer>(options);
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  args.SetMaxSendMessageSize(64 << 20);
  s.channel = grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(s.server->port()),
                                        grpc::InsecureChannelCredentials(), args);
  s.fcmi = v1::Fcmi::NewStub(s.channel);
  return s;
}

void CreateRandomMap(v1::Fcmi::Stub& fcmi, const std::string& id, int side) {
  const OccupancyGrid& grid = bench::RandomGrid(side);
  v1::CreateMapRequest request;
  request.set_map_id(id);
  request.mutable_geometry()->set_width(side);
  request.mutable_geometry()->set_height(side);
  request.mutable_geometry()->set_resolution(1.0);
  auto* values = request.mutable_cells()->mutable_occupancy()->mutable_values();
  values->Add(grid.cells().begin(), grid.cells().end());
  grpc::ClientContext context;
  v1::MapInfo info;
  const grpc::Status status = fcmi.CreateMap(&context, request, &info);
  if (!status.ok()) throw std::runtime_error(status.error_message());
}

v1::UpdateMapRequest Patch(const std::string& id, int side, int size, std::mt19937_64& rng) {
  v1::UpdateMapRequest request;
  request.set_map_id(id);
  v1::Patch* patch = request.add_patches();
  patch->set_x(static_cast<std::uint32_t>(rng() % (side - size)));
  patch->set_y(static_cast<std::uint32_t>(rng() % (side - size)));
  patch->set_width(size);
  patch->set_height(size);
  std::uniform_real_distribution<float> unit(0.0F, 1.0F);
  for (int i = 0; i < size * size; ++i)
    patch->mutable_cells()->mutable_occupancy()->add_values(unit(rng));
  return request;
}

// Args: side. Each iteration: a 64 x 64 patch, then wait for the top-4 of its version.
void BM_UpdateToViewpoints(benchmark::State& state) {
  const int side = static_cast<int>(state.range(0));
  Service s = Start();
  CreateRandomMap(*s.fcmi, "m", side);
  grpc::ClientContext watch_context;
  v1::WatchRequest watch;
  watch.mutable_viewpoints()->set_map_id("m");
  watch.mutable_viewpoints()->set_k(4);
  auto events = s.fcmi->Watch(&watch_context, watch);
  v1::WatchEvent event;
  events->Read(&event);  // the first surface
  std::mt19937_64 rng(1);
  for (auto _ : state) {
    grpc::ClientContext context;
    v1::UpdateMapResponse reply;
    s.fcmi->UpdateMap(&context, Patch("m", side, 64, rng), &reply);
    while (event.version() < reply.version() && events->Read(&event)) {
    }
  }
  watch_context.TryCancel();
  while (events->Read(&event)) {
  }
  events->Finish();
}

// Args: side, clients. Each client mixes small updates, top-k, a surface region and metadata.
void BM_MixedClients(benchmark::State& state) {
  const int side = static_cast<int>(state.range(0));
  const int clients = static_cast<int>(state.range(1));
  Service s = Start();
  for (int m = 0; m < 2; ++m) CreateRandomMap(*s.fcmi, "m" + std::to_string(m), side);
  std::atomic<long> calls{0};
  std::atomic<long> errors{0};
  std::array<std::atomic<long>, 4> micros{};
  for (auto _ : state) {
    std::atomic<bool> stop{false};
    std::vector<std::thread> threads;
    for (int c = 0; c < clients; ++c) {
      threads.emplace_back([&, c] {
        std::mt19937_64 rng(static_cast<std::uint64_t>(c));
        const std::string id = "m" + std::to_string(c % 2);
        for (int i = 0; !stop; ++i) {
          grpc::ClientContext context;
          grpc::Status status;
          const auto start = std::chrono::steady_clock::now();
          switch (i % 4) {
            case 0: {
              v1::UpdateMapResponse reply;
              status = s.fcmi->UpdateMap(&context, Patch(id, side, 16, rng), &reply);
              break;
            }
            case 1: {
              v1::GetViewpointsRequest request;
              request.set_map_id(id);
              request.set_k(4);
              v1::GetViewpointsResponse reply;
              status = s.fcmi->GetViewpoints(&context, request, &reply);
              break;
            }
            case 2: {
              v1::GetSurfaceRequest request;
              request.set_map_id(id);
              request.mutable_region()->set_width(64);
              request.mutable_region()->set_height(64);
              auto reader = s.fcmi->GetSurface(&context, request);
              v1::SurfaceChunk chunk;
              while (reader->Read(&chunk)) {
              }
              status = reader->Finish();
              break;
            }
            default: {
              v1::GetMapRequest request;
              request.set_map_id(id);
              v1::GetMapResponse reply;
              status = s.fcmi->GetMap(&context, request, &reply);
            }
          }
          micros[static_cast<std::size_t>(i % 4)] +=
              std::chrono::duration_cast<std::chrono::microseconds>(
                  std::chrono::steady_clock::now() - start)
                  .count();
          calls++;
          if (!status.ok()) errors++;
        }
      });
    }
    std::this_thread::sleep_for(std::chrono::seconds(2));
    stop = true;
    for (auto& t : threads) t.join();
  }
  state.counters["calls_per_s"] =
      benchmark::Counter(static_cast<double>(calls), benchmark::Counter::kIsRate);
  state.counters["errors"] = static_cast<double>(errors);
  // Mean latency per kind of call, in milliseconds (each kind is a quarter of the calls).
  const double per_kind = std::max(1.0, static_cast<double>(calls) / 4.0);
  state.counters["update_ms"] = static_cast<double>(micros[0]) / per_kind / 1e3;
  state.counters["viewpoints_ms"] = static_cast<double>(micros[1]) / per_kind / 1e3;
  state.counters["surface_ms"] = static_cast<double>(micros[2]) / per_kind / 1e3;
  state.counters["metadata_ms"] = static_cast<double>(micros[3]) / per_kind / 1e3;
}

}  // namespace
}  // namespace fcmi

BENCHMARK(fcmi::BM_UpdateToViewpoints)
    ->Arg(500)
    ->Arg(2000)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
BENCHMARK(fcmi::BM_MixedClients)
    ->Args({250, 8})
    ->Args({1000, 8})
    ->Iterations(1)
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();
