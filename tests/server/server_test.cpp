// The real server, in process on 127.0.0.1, driven over gRPC: every RPC and its error paths.
#include <arpa/inet.h>
#include <grpcpp/generic/generic_stub.h>
#include <netinet/in.h>
#include <sqlite3.h>
#include <sys/socket.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <fstream>
#include <functional>
#include <numbers>
#include <regex>
#include <thread>

#include "../core/test_maps.hpp"
#include "call_slots.hpp"
#include "fcmi/field_of_view.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/support/process_memory.hpp"
#include "fcmi/surface.hpp"
#include "fcmi/viewpoints.hpp"
#include "server_fixture.hpp"
#include "tcp_relay.hpp"

namespace fcmi::server {
namespace {

using grpc::StatusCode;
using testing::ServerTest;

// The side of a random map whose 400-beam surface takes about a second on one core, long
// enough for a deadline or a deletion to land mid-pass. Sanitized builds compute about 40x
// slower, so a ninth of the cells takes them a few seconds.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
constexpr int kSlowMapSide = 300;
#else
constexpr int kSlowMapSide = 900;
#endif

struct SurfaceRead {
  grpc::Status status;
  std::uint64_t version = 0;
  std::vector<float> values;
  std::vector<float> headings;
  int chunks = 0;
  std::size_t largest_chunk = 0;
};

SurfaceRead ReadSurface(v1::Fcmi::Stub& stub, const v1::GetSurfaceRequest& request,
                        std::chrono::milliseconds deadline = std::chrono::seconds(60)) {
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + deadline);
  auto reader = stub.GetSurface(&context, request);
  SurfaceRead read;
  v1::SurfaceChunk chunk;
  while (reader->Read(&chunk)) {
    ++read.chunks;
    read.largest_chunk = std::max(read.largest_chunk, chunk.ByteSizeLong());
    read.version = chunk.version();
    if (chunk.uint16_le().empty()) {
      read.values.insert(read.values.end(), chunk.values().begin(), chunk.values().end());
    } else {
      const std::string& codes = chunk.uint16_le();
      for (std::size_t i = 0; i + 1 < codes.size(); i += 2) {
        const auto code = static_cast<std::uint16_t>(
            static_cast<unsigned char>(codes[i]) | (static_cast<unsigned char>(codes[i + 1]) << 8));
        read.values.push_back(static_cast<float>(code * chunk.scale()));
      }
    }
    read.headings.insert(read.headings.end(), chunk.best_heading().begin(),
                         chunk.best_heading().end());
  }
  read.status = reader->Finish();
  return read;
}

v1::UpdateMapRequest PatchUpdate(const std::string& id, std::uint32_t x, std::uint32_t y,
                                 std::uint32_t w, std::uint32_t h, float value) {
  v1::UpdateMapRequest request;
  request.set_map_id(id);
  v1::Patch* patch = request.add_patches();
  patch->set_x(x);
  patch->set_y(y);
  patch->set_width(w);
  patch->set_height(h);
  for (std::uint32_t i = 0; i < w * h; ++i)
    patch->mutable_cells()->mutable_occupancy()->add_values(value);
  return request;
}

// A refusal with its status code and a message naming `fragment` (a flag, a field).
void ExpectRefused(const grpc::Status& status, StatusCode code, const std::string& fragment) {
  EXPECT_EQ(status.error_code(), code) << status.error_message();
  EXPECT_NE(status.error_message().find(fragment), std::string::npos) << status.error_message();
}

// A surface stream and a surface watch of a 2048 x 2048 map, each read once and then left
// unread: their handlers block in a write.
struct UnreadStreams {
  static constexpr int kSide = 2048;  // a 16 MiB surface: more than the transport takes unread
  // Their own connection, whose flow-control window stays at its first size: gRPC's bandwidth
  // probing could else grow it until a whole surface fits, and a handler would not block.
  std::unique_ptr<v1::Fcmi::Stub> stub;
  grpc::ClientContext surface_context;
  grpc::ClientContext watch_context;
  std::unique_ptr<grpc::ClientReader<v1::SurfaceChunk>> surface;
  std::unique_ptr<grpc::ClientReader<v1::WatchEvent>> watch;
  v1::SurfaceChunk chunk;

  // Both calls end cancelled, the surface short of its rows.
  void ExpectCancelled() {
    auto rows = static_cast<int>(chunk.rows());
    while (surface->Read(&chunk)) rows += static_cast<int>(chunk.rows());
    EXPECT_EQ(surface->Finish().error_code(), StatusCode::CANCELLED);
    EXPECT_LT(rows, kSide);
    v1::WatchEvent event;
    while (watch->Read(&event)) {
    }
    EXPECT_EQ(watch->Finish().error_code(), StatusCode::CANCELLED);
  }
};

// A viewpoint watch, open once its first event has come.
struct ViewpointWatch {
  grpc::ClientContext context;
  std::unique_ptr<grpc::ClientReader<v1::WatchEvent>> reader;

  void Open(v1::Fcmi::Stub& stub, const std::string& id) {
    v1::WatchRequest request;
    request.mutable_viewpoints()->set_map_id(id);
    request.mutable_viewpoints()->set_k(1);
    reader = stub.Watch(&context, request);
    v1::WatchEvent event;
    ASSERT_TRUE(reader->Read(&event));
  }
  // Cancels the watch and waits for its end.
  void Close() {
    context.TryCancel();
    v1::WatchEvent event;
    while (reader->Read(&event)) {
    }
    EXPECT_EQ(reader->Finish().error_code(), StatusCode::CANCELLED);
  }
};

class Server : public ServerTest {
 protected:
  grpc::Status Update(const v1::UpdateMapRequest& request, std::uint64_t* version = nullptr) {
    grpc::ClientContext context;
    v1::UpdateMapResponse reply;
    const grpc::Status status = stub_->UpdateMap(&context, request, &reply);
    if (version != nullptr) *version = reply.version();
    return status;
  }
  grpc::Status GetMapOf(const std::string& id, v1::GetMapResponse* reply) {
    v1::GetMapRequest request;
    request.set_map_id(id);
    return GetMap(request, reply);
  }
  v1::MapInfo Info(const std::string& id) {
    v1::GetMapResponse reply;
    EXPECT_TRUE(GetMapOf(id, &reply).ok());
    return reply.info();
  }
  // GetMap of `id` until it is let in, for up to ten seconds: a cancelled stream's handler
  // gives its slot back only once it notices the cancellation.
  grpc::Status GetMapOnceLetIn(const std::string& id) {
    grpc::Status status;
    for (int i = 0; i < 200; ++i) {
      v1::GetMapResponse reply;
      status = GetMapOf(id, &reply);
      if (status.error_code() != StatusCode::RESOURCE_EXHAUSTED) return status;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    return status;
  }
  // Waits until the map's surface has caught up with `version`.
  void AwaitSurface(const std::string& id, std::uint64_t version) {
    auto ready = [&] {
      const v1::MapInfo info = Info(id);
      return info.surface_ready() && info.surface_version() >= version;
    };
    // Sanitized builds compute many times slower, more so on a loaded machine: allow three
    // minutes.
    for (int i = 0; i < 36000 && !ready(); ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
    ASSERT_TRUE(ready()) << id << " has no surface of version " << version;
  }
  v1::GetSurfaceRequest SurfaceOf(const std::string& id) {
    v1::GetSurfaceRequest request;
    request.set_map_id(id);
    return request;
  }
  // Map "m" with two watches of it open, after which a GetMap is refused naming `limit`.
  void OpenTwoWatchesUpTo(const std::string& limit, ViewpointWatch& first, ViewpointWatch& second) {
    ASSERT_TRUE(Create(MapRequest("m", fcmi::testing::RandomRooms(40, 30, 9))).ok());
    ASSERT_NO_FATAL_FAILURE(first.Open(*stub_, "m"));
    ASSERT_NO_FATAL_FAILURE(second.Open(*stub_, "m"));
    v1::GetMapResponse reply;
    ExpectRefused(GetMapOf("m", &reply), StatusCode::RESOURCE_EXHAUSTED, limit);
  }
  // A 2048 x 2048 map "m" with its first surface, and unread streams of it.
  void CreateMapWithUnreadStreams(UnreadStreams& streams) {
    ASSERT_TRUE(
        Create(MapRequest(
                   "m", fcmi::testing::RandomMap(UnreadStreams::kSide, UnreadStreams::kSide, 5), 8))
            .ok());
    AwaitSurface("m", 0);
    for (grpc::ClientContext* context : {&streams.surface_context, &streams.watch_context}) {
      context->set_deadline(std::chrono::system_clock::now() + std::chrono::minutes(2));
    }
    grpc::ChannelArguments fixed_window;
    fixed_window.SetInt(GRPC_ARG_HTTP2_BDP_PROBE, 0);
    streams.stub = v1::Fcmi::NewStub(
        grpc::CreateCustomChannel("127.0.0.1:" + std::to_string(server_->port()),
                                  grpc::InsecureChannelCredentials(), fixed_window));
    streams.surface = streams.stub->GetSurface(&streams.surface_context, SurfaceOf("m"));
    ASSERT_TRUE(streams.surface->Read(&streams.chunk));
    v1::WatchRequest watch_request;
    watch_request.mutable_surface()->set_map_id("m");
    streams.watch = streams.stub->Watch(&streams.watch_context, watch_request);
    v1::WatchEvent event;
    ASSERT_TRUE(streams.watch->Read(&event));
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // both calls fill the transport
  }
  // Reads a field-of-view surface of `id` into `read` on a thread of its own, and returns once
  // the call is in its handler: its job is queued or running, and only a deletion, a deadline
  // or a shutdown can stop it short of a whole pass.
  std::jthread ReadFieldOfViewSurfaceInBackground(const std::string& id, SurfaceRead& read) {
    v1::GetSurfaceRequest request = SurfaceOf(id);
    request.mutable_field_of_view()->set_fov(1.0);
    std::jthread reader(
        [this, request, &read] { read = ReadSurface(*stub_, request, std::chrono::minutes(10)); });
    for (int i = 0; i < 60000 && server_->active_calls() == 0; ++i) {
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    return reader;
  }
};

// The grpc.health.v1 Check reply for the whole server, as bytes ("\x08\x01" is SERVING).
std::string HealthCheck(const std::shared_ptr<grpc::Channel>& channel) {
  grpc::GenericStub generic(channel);
  grpc::ClientContext context;
  grpc::ByteBuffer response;
  // An empty HealthCheckRequest asks about the whole server.
  grpc::Slice empty(std::string{});
  grpc::ByteBuffer request(&empty, 1);
  grpc::Status status;
  grpc::CompletionQueue queue;
  auto call = generic.PrepareUnaryCall(&context, "/grpc.health.v1.Health/Check", request, &queue);
  call->StartCall();
  call->Finish(&response, &status, reinterpret_cast<void*>(1));
  void* tag = nullptr;
  bool ok = false;
  EXPECT_TRUE(queue.Next(&tag, &ok));
  EXPECT_TRUE(status.ok()) << status.error_code() << " " << status.error_message();
  std::vector<grpc::Slice> slices;
  EXPECT_TRUE(response.Dump(&slices).ok());
  std::string bytes;
  for (const auto& s : slices) bytes.append(reinterpret_cast<const char*>(s.begin()), s.size());
  return bytes;
}

// What grpcurl does first: ask the reflection service for the services (list_services).
struct ReflectionReply {
  grpc::Status status;
  std::string bytes;  // the ServerReflectionResponse
};

ReflectionReply ListServicesThroughReflection(const std::shared_ptr<grpc::Channel>& channel) {
  grpc::GenericStub generic(channel);
  grpc::ClientContext context;
  context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
  grpc::CompletionQueue queue;
  auto call = generic.PrepareCall(
      &context, "/grpc.reflection.v1alpha.ServerReflection/ServerReflectionInfo", &queue);
  // Each operation is waited for once, and only when it was started.
  auto next = [&] {
    void* tag = nullptr;
    bool ok = false;
    return queue.Next(&tag, &ok) && ok;
  };
  ReflectionReply reply;
  call->StartCall(reinterpret_cast<void*>(1));
  if (next()) {
    grpc::Slice list_services(std::string("\x3a\x00", 2));  // field 7, an empty string
    call->Write(grpc::ByteBuffer(&list_services, 1), reinterpret_cast<void*>(2));
    if (next()) {
      grpc::ByteBuffer response;
      call->Read(&response, reinterpret_cast<void*>(3));
      std::vector<grpc::Slice> slices;
      if (next() && response.Dump(&slices).ok()) {
        for (const auto& slice : slices) {
          reply.bytes.append(reinterpret_cast<const char*>(slice.begin()), slice.size());
        }
      }
      call->WritesDone(reinterpret_cast<void*>(4));
      next();
    }
  }
  call->Finish(&reply.status, reinterpret_cast<void*>(5));
  next();
  return reply;
}

TEST_F(Server, AnswersHealthChecks) {
  EXPECT_EQ(HealthCheck(channel_), std::string("\x08\x01", 2));  // status: SERVING
}

// Probes that speak neither TLS nor tokens get a plaintext port of their own, which serves
// health checks and nothing of the maps.
TEST_F(Server, AHealthOnlyListenerServesNoMaps) {
  options_.health_address = "127.0.0.1:0";
  Start();
  ASSERT_GT(server_->health_port(), 0);
  const auto health = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->health_port()),
                                          grpc::InsecureChannelCredentials());
  EXPECT_EQ(HealthCheck(health), std::string("\x08\x01", 2));
  ASSERT_TRUE(Create(MapRequest("m", fcmi::testing::RandomRooms(20, 20, 1))).ok());
  grpc::ClientContext context;
  v1::ListMapsResponse maps;
  EXPECT_EQ(
      v1::Fcmi::NewStub(health)->ListMaps(&context, v1::ListMapsRequest{}, &maps).error_code(),
      StatusCode::UNIMPLEMENTED);
  // Reflection would describe the whole API from the process's descriptors.
  const ReflectionReply reflection = ListServicesThroughReflection(health);
  EXPECT_EQ(reflection.status.error_code(), StatusCode::UNIMPLEMENTED);
  EXPECT_EQ(reflection.bytes.find("fcmi.v1.Fcmi"), std::string::npos);
}

// A health port in use fails the start cleanly, after the main listener was already serving.
TEST_F(Server, AHealthPortInUseFailsTheStartCleanly) {
  options_.health_address = "127.0.0.1:0";
  Start();
  ServerOptions second = options_;
  second.health_address = "127.0.0.1:" + std::to_string(server_->health_port());
  try {
    const FcmiServer other(second);
    ADD_FAILURE() << "started on a health port in use";
  } catch (const std::runtime_error& error) {
    EXPECT_NE(std::string(error.what()).find("for health checks"), std::string::npos)
        << error.what();
  }
  EXPECT_EQ(HealthCheck(channel_), std::string("\x08\x01", 2));
}

// While a shutdown waits for the calls still running, probes on both ports are told to stop
// sending work (an open update stream holds the server in that wait).
TEST_F(Server, ProbesSeeNotServingWhileAShutdownDrainsCalls) {
  options_.health_address = "127.0.0.1:0";
  Start();
  const auto health = grpc::CreateChannel("127.0.0.1:" + std::to_string(server_->health_port()),
                                          grpc::InsecureChannelCredentials());
  ASSERT_TRUE(Create(MapRequest("m", fcmi::testing::RandomMap(10, 10, 2))).ok());
  grpc::ClientContext context;
  v1::StreamUpdatesResponse reply;
  auto writer = stub_->StreamUpdates(&context, &reply);
  ASSERT_TRUE(writer->Write(PatchUpdate("m", 0, 0, 2, 2, 0.3F)));
  // Applied: the stream's handler is past its admission, which a shutdown would refuse.
  for (int i = 0; i < 5000 && Info("m").version() == 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_EQ(server_->active_calls(), 1);
  std::jthread stopping([this] { server_->Shutdown(std::chrono::seconds(20)); });
  const std::string not_serving("\x08\x02", 2);
  std::string probe;
  for (int i = 0; i < 500 && probe != not_serving; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
    probe = HealthCheck(health);
  }
  EXPECT_EQ(probe, not_serving);
  EXPECT_EQ(HealthCheck(channel_), not_serving);
  writer->WritesDone();
  EXPECT_TRUE(writer->Finish().ok());
}

TEST_F(Server, ListsItsServicesThroughReflection) {
  const ReflectionReply reply = ListServicesThroughReflection(channel_);
  EXPECT_TRUE(reply.status.ok()) << reply.status.error_message();
  EXPECT_NE(reply.bytes.find("fcmi.v1.Fcmi"), std::string::npos);
  EXPECT_NE(reply.bytes.find("grpc.health.v1.Health"), std::string::npos);
}

TEST_F(Server, CreateGetListDelete) {
  const OccupancyGrid grid = fcmi::testing::RandomRooms(40, 30, 1);
  v1::MapInfo info;
  ASSERT_TRUE(Create(MapRequest("lab", grid), &info).ok());
  EXPECT_EQ(info.map_id(), "lab");
  EXPECT_EQ(info.version(), 0U);
  EXPECT_EQ(info.geometry().width(), 40U);
  EXPECT_EQ(info.settings().sensor().beams(), 64U);
  EXPECT_NEAR(info.settings().unknown_prior(), 0.5, 0);
  v1::CreateMapRequest generated = MapRequest("", grid);
  ASSERT_TRUE(Create(generated, &info).ok());
  EXPECT_EQ(info.map_id().rfind("map-", 0), 0U);
  for (int i = 0; i < 5; ++i) ASSERT_TRUE(Create(MapRequest("m" + std::to_string(i), grid)).ok());

  grpc::ClientContext get_context;
  v1::GetMapRequest get;
  get.set_map_id("lab");
  get.set_include_cells(true);
  v1::GetMapResponse got;
  ASSERT_TRUE(stub_->GetMap(&get_context, get, &got).ok());
  ASSERT_EQ(got.cells().values_size(), 1200);
  for (int i = 0; i < 1200; ++i) {
    const float expected = grid.cells()[static_cast<std::size_t>(i)];
    if (OccupancyGrid::IsUnknown(expected)) {
      EXPECT_EQ(got.cells().values(i), -1.0F);
    } else {
      EXPECT_EQ(got.cells().values(i), expected);
    }
  }

  // A region of the cells, row-major over the region.
  {
    get.mutable_region()->set_x(5);
    get.mutable_region()->set_y(7);
    get.mutable_region()->set_width(9);
    get.mutable_region()->set_height(4);
    v1::GetMapResponse part;
    ASSERT_TRUE(GetMap(get, &part).ok());
    ASSERT_EQ(part.cells().values_size(), 36);
    for (int y = 0; y < 4; ++y) {
      for (int x = 0; x < 9; ++x) {
        EXPECT_EQ(part.cells().values(y * 9 + x), got.cells().values((7 + y) * 40 + 5 + x));
      }
    }
  }

  std::vector<std::string> ids;
  std::string token;
  do {
    grpc::ClientContext context;
    v1::ListMapsRequest list;
    list.set_page_size(3);
    list.set_page_token(token);
    v1::ListMapsResponse page;
    ASSERT_TRUE(stub_->ListMaps(&context, list, &page).ok());
    EXPECT_LE(page.maps_size(), 3);
    for (const auto& m : page.maps()) ids.push_back(m.map_id());
    token = page.next_page_token();
  } while (!token.empty());
  ASSERT_EQ(ids.size(), 7U);
  EXPECT_TRUE(std::is_sorted(ids.begin(), ids.end()));

  ASSERT_TRUE(Delete("lab").ok());
  EXPECT_EQ(Delete("lab").error_code(), StatusCode::NOT_FOUND);
}

TEST_F(Server, RejectsBadMapsWithTheFieldNamed) {
  const OccupancyGrid grid = fcmi::testing::RandomMap(10, 10, 2);
  struct Case {
    std::string id;
    StatusCode code;
    std::string fragment;
  };
  for (const Case& c : {Case{"../x", StatusCode::INVALID_ARGUMENT, "map_id"},
                        Case{std::string(65, 'a'), StatusCode::INVALID_ARGUMENT, "64"},
                        Case{".hidden", StatusCode::INVALID_ARGUMENT, "start"},
                        Case{"a/b", StatusCode::INVALID_ARGUMENT, "map_id"}}) {
    const grpc::Status s = Create(MapRequest(c.id, grid));
    EXPECT_EQ(s.error_code(), c.code) << c.id;
    EXPECT_NE(s.error_message().find(c.fragment), std::string::npos) << s.error_message();
  }
  ASSERT_TRUE(Create(MapRequest("taken", grid)).ok());
  EXPECT_EQ(Create(MapRequest("taken", grid)).error_code(), StatusCode::ALREADY_EXISTS);

  v1::CreateMapRequest r = MapRequest("bad", grid);
  r.mutable_cells()->mutable_occupancy()->set_values(3, std::numeric_limits<float>::infinity());
  grpc::Status s = Create(r);
  EXPECT_EQ(s.error_code(), StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("cells.occupancy[3]"), std::string::npos) << s.error_message();
  r = MapRequest("bad", grid);
  r.mutable_cells()->mutable_occupancy()->add_values(0.5F);
  EXPECT_NE(Create(r).error_message().find("expected 100"), std::string::npos);
  r = MapRequest("bad", grid);
  r.mutable_geometry()->set_resolution(std::nan(""));
  EXPECT_EQ(Create(r).error_code(), StatusCode::INVALID_ARGUMENT);
  r = MapRequest("bad", grid);
  r.mutable_geometry()->set_width(100000);
  r.mutable_geometry()->set_height(100000);
  EXPECT_EQ(Create(r).error_code(), StatusCode::RESOURCE_EXHAUSTED);
  r = MapRequest("bad", grid, 100000);
  EXPECT_NE(Create(r).error_message().find("beams"), std::string::npos);
  r = MapRequest("bad", grid);
  r.mutable_cells()->set_ros_int8(std::string(100, static_cast<char>(101)));
  EXPECT_NE(Create(r).error_message().find("ros_int8[0]"), std::string::npos);
  r.mutable_cells()->set_ros_int8(std::string(100, static_cast<char>(-1)));
  EXPECT_TRUE(Create(r).ok());  // all unknown

  grpc::ClientContext context;
  v1::GetMapRequest get;
  get.set_map_id("nope");
  v1::GetMapResponse reply;
  const grpc::Status missing = stub_->GetMap(&context, get, &reply);
  EXPECT_EQ(missing.error_code(), StatusCode::NOT_FOUND);
  EXPECT_NE(missing.error_message().find("nope"), std::string::npos);
}

TEST_F(Server, TheDefaultBeamCountIsHeldToTheServersLimit) {
  options_.limits.max_beams = 50;
  Start();
  const OccupancyGrid grid = fcmi::testing::RandomMap(10, 10, 2);
  const grpc::Status unset = Create(MapRequest("unset", grid, 0));
  EXPECT_EQ(unset.error_code(), StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(unset.error_message().find("default of 200 beams is above this server's limit of 50"),
            std::string::npos)
      << unset.error_message();
  EXPECT_TRUE(Create(MapRequest("set", grid, 50)).ok());
}

TEST_F(Server, AnOccupancyOutsideZeroToOneIsShownExactly) {
  v1::CreateMapRequest r = MapRequest("bad", fcmi::testing::RandomMap(10, 10, 2));
  r.mutable_cells()->mutable_occupancy()->set_values(7, 1.0000001F);
  const grpc::Status s = Create(r);
  EXPECT_EQ(s.error_code(), StatusCode::INVALID_ARGUMENT);
  // Not "1.000000", which looks valid.
  EXPECT_NE(s.error_message().find("cells.occupancy[7] = 1.0000001"), std::string::npos)
      << s.error_message();
}

TEST_F(Server, MapCountAndCellBudgetsAreEnforced) {
  options_.limits.max_maps = 2;
  options_.limits.max_total_cells = 250;
  Start();
  const OccupancyGrid grid = fcmi::testing::RandomMap(10, 10, 3);
  ASSERT_TRUE(Create(MapRequest("a", grid)).ok());
  ASSERT_TRUE(Create(MapRequest("b", grid)).ok());
  EXPECT_EQ(Create(MapRequest("c", grid)).error_code(), StatusCode::RESOURCE_EXHAUSTED);
  options_.limits.max_maps = 10;
  Start();
  ASSERT_TRUE(Create(MapRequest("a", grid)).ok());
  ASSERT_TRUE(Create(MapRequest("b", grid)).ok());
  const grpc::Status s = Create(MapRequest("c", grid));
  EXPECT_EQ(s.error_code(), StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(s.error_message().find("budget"), std::string::npos);
}

TEST_F(Server, MapCellsOverTheMessageLimitAreRefusedWithAWayOut) {
  options_.limits.max_message_bytes = std::size_t{1} << 20;
  Start();
  ASSERT_TRUE(Create(UnknownMapRequest("big", 600, 600, 8)).ok());
  v1::GetMapRequest get;
  get.set_map_id("big");
  get.set_include_cells(true);
  {
    v1::GetMapResponse reply;
    const grpc::Status whole = GetMap(get, &reply);
    EXPECT_EQ(whole.error_code(), StatusCode::RESOURCE_EXHAUSTED);
    EXPECT_NE(whole.error_message().find("smaller region"), std::string::npos)
        << whole.error_message();
  }
  get.mutable_region()->set_width(600);
  get.mutable_region()->set_height(300);
  v1::GetMapResponse half;
  ASSERT_TRUE(GetMap(get, &half).ok());
  EXPECT_EQ(half.cells().values_size(), 180000);
}

TEST_F(Server, ReportsItsReleaseAndLimits) {
  ServerLimits& limits = options_.limits;
  limits.max_message_bytes = 300000;
  limits.max_maps = 7;
  limits.max_cells_per_map = 123456;
  limits.max_total_cells = 234567;
  limits.max_beams = 720;
  limits.max_patch_cells = 4321;
  limits.max_patches_per_update = 17;
  limits.max_viewpoints = 33;
  limits.max_poses = 44;
  limits.max_pose_work = 55555;
  limits.max_selection_work = 66666;
  limits.max_calls = 88;
  limits.max_calls_per_client = 9;
  Start();
  grpc::ClientContext context;
  v1::ServerInfo info;
  ASSERT_TRUE(stub_->GetServerInfo(&context, {}, &info).ok());
  EXPECT_EQ(info.version(), FCMI_VERSION);
  EXPECT_TRUE(std::regex_match(info.version(), std::regex(R"(\d+\.\d+\.\d+)"))) << info.version();
  // Every limit is told: none is left at the protocol's default of 0.
  const auto* descriptor = v1::ServerLimits::GetDescriptor();
  const auto* reflection = v1::ServerLimits::GetReflection();
  for (int i = 0; i < descriptor->field_count(); ++i) {
    const auto* field = descriptor->field(i);
    using google::protobuf::FieldDescriptor;
    if (field->cpp_type() == FieldDescriptor::CPPTYPE_UINT64) {
      EXPECT_NE(reflection->GetUInt64(info.limits(), field), 0U) << field->name();
    } else if (field->cpp_type() == FieldDescriptor::CPPTYPE_UINT32) {
      EXPECT_NE(reflection->GetUInt32(info.limits(), field), 0U) << field->name();
    } else {
      ADD_FAILURE() << field->name() << " is not an unsigned integer";
    }
  }
  EXPECT_EQ(info.compute_threads(), static_cast<std::uint32_t>(options_.worker_threads));
  const v1::ServerLimits& told = info.limits();
  EXPECT_EQ(told.max_message_bytes(), limits.max_message_bytes);
  EXPECT_EQ(told.message_overhead_bytes(), ServerLimits::kReplyOverheadBytes);
  EXPECT_EQ(told.max_map_side(), limits.MaxSide());
  EXPECT_EQ(told.max_maps(), limits.max_maps);
  EXPECT_EQ(told.max_cells_per_map(), limits.max_cells_per_map);
  EXPECT_EQ(told.max_total_cells(), limits.max_total_cells);
  EXPECT_EQ(told.max_beams(), limits.max_beams);
  EXPECT_EQ(told.max_patch_cells(), limits.max_patch_cells);
  EXPECT_EQ(told.max_patches_per_update(), limits.max_patches_per_update);
  EXPECT_EQ(told.max_viewpoints(), limits.max_viewpoints);
  EXPECT_EQ(told.max_poses(), limits.max_poses);
  EXPECT_EQ(told.max_pose_work(), limits.max_pose_work);
  EXPECT_EQ(told.max_selection_work(), limits.max_selection_work);
  EXPECT_EQ(told.max_calls(), limits.max_calls);
  EXPECT_EQ(told.max_calls_per_client(), limits.max_calls_per_client);
}

// What GetServerInfo promises: n cells fit a message where n * 4 + message_overhead_bytes is
// within max_message_bytes, whether they go up in a CreateMap or an update, or come down.
TEST_F(Server, AsManyCellsAsTheReportedLimitsAllowFitEveryMessage) {
  options_.limits.max_message_bytes = std::size_t{256} << 10;
  Start();
  grpc::ClientContext context;
  v1::ServerInfo info;
  ASSERT_TRUE(stub_->GetServerInfo(&context, {}, &info).ok());
  const std::uint64_t cells =
      (info.limits().max_message_bytes() - info.limits().message_overhead_bytes()) / 4;
  constexpr int kWidth = 252;
  ASSERT_EQ(cells % kWidth, 0U);
  const int height = static_cast<int>(cells / kWidth);
  const OccupancyGrid grid = fcmi::testing::RandomMap(kWidth, height, 11);
  // The longest map ID and every setting, so that the fields beside the cells are their largest.
  v1::CreateMapRequest create = MapRequest(std::string(64, 'm'), grid, 8);
  create.mutable_settings()->set_unknown_prior(0.25);
  create.mutable_settings()->set_semantics(v1::SEMANTICS_PER_METRE);
  create.mutable_settings()->mutable_sensor()->set_ln_lambda(12.5);
  create.mutable_settings()->mutable_sensor()->set_fov(1.5);
  create.mutable_geometry()->mutable_origin()->set_x(-1234.5678);
  create.mutable_geometry()->mutable_origin()->set_y(8765.4321);
  create.mutable_geometry()->mutable_origin()->set_yaw(0.7);
  const grpc::Status created = Create(create);
  ASSERT_TRUE(created.ok()) << created.error_message();
  v1::GetMapRequest get;
  get.set_map_id(create.map_id());
  get.set_include_cells(true);
  v1::GetMapResponse reply;
  const grpc::Status got = GetMap(get, &reply);
  ASSERT_TRUE(got.ok()) << got.error_message();
  EXPECT_EQ(static_cast<std::uint64_t>(reply.cells().values_size()), cells);
  v1::UpdateMapRequest update;
  update.set_map_id(create.map_id());
  update.set_expected_version(0);
  v1::Patch* patch = update.add_patches();
  patch->set_width(kWidth);
  patch->set_height(static_cast<std::uint32_t>(height));
  for (const float v : grid.cells()) patch->mutable_cells()->mutable_occupancy()->add_values(1 - v);
  grpc::ClientContext update_context;
  v1::UpdateMapResponse updated;
  const grpc::Status applied = stub_->UpdateMap(&update_context, update, &updated);
  EXPECT_TRUE(applied.ok()) << applied.error_message();
}

TEST_F(Server, UpdatesCountVersionsAndCheckThem) {
  ASSERT_TRUE(Create(MapRequest("m", fcmi::testing::RandomRooms(60, 40, 4))).ok());
  std::uint64_t version = 0;
  ASSERT_TRUE(Update(PatchUpdate("m", 2, 3, 5, 4, 0.9F), &version).ok());
  EXPECT_EQ(version, 1U);
  v1::UpdateMapRequest checked = PatchUpdate("m", 0, 0, 1, 1, 0.2F);
  checked.set_expected_version(1);
  ASSERT_TRUE(Update(checked, &version).ok());
  EXPECT_EQ(version, 2U);
  const grpc::Status stale = Update(checked);
  EXPECT_EQ(stale.error_code(), StatusCode::FAILED_PRECONDITION);
  EXPECT_NE(stale.error_message().find("version 2"), std::string::npos) << stale.error_message();
  const grpc::Status outside = Update(PatchUpdate("m", 58, 0, 5, 1, 0.5F));
  EXPECT_EQ(outside.error_code(), StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(outside.error_message().find("patches[0]"), std::string::npos);
  v1::UpdateMapRequest sparse;
  sparse.set_map_id("m");
  sparse.mutable_cells()->add_x(1);
  sparse.mutable_cells()->add_y(1);
  sparse.mutable_cells()->mutable_cells()->mutable_log_odds()->add_values(2.0F);
  ASSERT_TRUE(Update(sparse, &version).ok());
  EXPECT_EQ(version, 3U);
  sparse.mutable_cells()->add_x(1000);
  EXPECT_EQ(Update(sparse).error_code(), StatusCode::INVALID_ARGUMENT);  // x and y differ
  EXPECT_EQ(Info("m").version(), 3U);

  // A stream applies its updates in order; a bad one ends it and keeps those before.
  grpc::ClientContext context;
  v1::StreamUpdatesResponse reply;
  auto writer = stub_->StreamUpdates(&context, &reply);
  for (std::uint32_t i = 0; i < 10; ++i)
    ASSERT_TRUE(writer->Write(PatchUpdate("m", i, i, 2, 2, 0.1F * i)));
  writer->Write(PatchUpdate("m", 100, 0, 1, 1, 0.5F));
  writer->WritesDone();
  const grpc::Status status = writer->Finish();
  EXPECT_EQ(status.error_code(), StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(status.error_message().find("update 10"), std::string::npos) << status.error_message();
  EXPECT_EQ(Info("m").version(), 13U);
}

TEST_F(Server, UpdatesAreHeldToTheirPatchCount) {
  options_.limits.max_patches_per_update = 3;
  Start();
  ASSERT_TRUE(Create(MapRequest("m", fcmi::testing::RandomMap(10, 10, 2))).ok());
  v1::UpdateMapRequest request = PatchUpdate("m", 0, 0, 1, 1, 0.5F);
  for (std::uint32_t i = 1; i < 3; ++i)
    *request.add_patches() = PatchUpdate("m", i, 0, 1, 1, 0.5F).patches(0);
  EXPECT_TRUE(Update(request).ok());
  *request.add_patches() = PatchUpdate("m", 3, 0, 1, 1, 0.5F).patches(0);
  ExpectRefused(Update(request), StatusCode::RESOURCE_EXHAUSTED, "--max-patches-per-update");
  EXPECT_EQ(Info("m").version(), 1U);
}

TEST_F(Server, AnUpdateThatChangesNothingIsRefused) {
  ASSERT_TRUE(Create(MapRequest("m", fcmi::testing::RandomMap(10, 10, 2))).ok());
  v1::UpdateMapRequest empty;
  empty.set_map_id("m");
  grpc::Status s = Update(empty);
  EXPECT_EQ(s.error_code(), StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("the update changes nothing: give patches or cells"),
            std::string::npos)
      << s.error_message();
  empty.mutable_cells();  // present, listing nothing
  s = Update(empty);
  EXPECT_EQ(s.error_code(), StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("cells lists no cells"), std::string::npos) << s.error_message();
  EXPECT_EQ(Info("m").version(), 0U);
}

// A few bytes claiming a large map or patch are refused before the cells they claim are given
// memory: a creation under a taken ID, and a patch with too few values.
TEST_F(Server, ARefusedRequestTakesNoMemoryForTheCellsItClaims) {
  const v1::CreateMapRequest wide = UnknownMapRequest("wide", 2048, 2048, 4);
  ASSERT_TRUE(Create(wide).ok());
  AwaitSurface("wide", 0);  // the compute thread's memory is taken before the probes

  constexpr std::size_t kLeast = std::size_t{8} << 20;  // below the 16 MiB either would take
  v1::CreateMapRequest taken = wide;
  taken.mutable_geometry()->set_width(4096);
  {
    const support::PeakMemoryProbe probe;
    ASSERT_TRUE(probe.Available());
    EXPECT_EQ(Create(taken).error_code(), StatusCode::ALREADY_EXISTS);
    EXPECT_LT(probe.AddedBytes(), kLeast);
  }
  v1::UpdateMapRequest short_patch = PatchUpdate("wide", 0, 0, 1, 1, 0.5F);
  short_patch.mutable_patches(0)->set_width(2048);
  short_patch.mutable_patches(0)->set_height(2048);
  {
    const support::PeakMemoryProbe probe;
    const grpc::Status refused = Update(short_patch);
    EXPECT_EQ(refused.error_code(), StatusCode::INVALID_ARGUMENT);
    EXPECT_NE(refused.error_message().find("has 1 values"), std::string::npos)
        << refused.error_message();
    EXPECT_LT(probe.AddedBytes(), kLeast);
  }
}

TEST_F(Server, ViewpointRepliesOverTheMessageLimitAreRefusedWithAWayOut) {
  options_.limits.max_message_bytes = kMinMessageBytes;
  options_.limits.max_viewpoints = 5000;
  Start();
  ASSERT_TRUE(Create(MapRequest("m", fcmi::testing::RandomMap(60, 60, 4))).ok());
  v1::GetViewpointsRequest request;
  request.set_map_id("m");
  request.set_any_cell(true);
  request.set_k(1000);  // fits
  {
    grpc::ClientContext context;
    v1::GetViewpointsResponse reply;
    const grpc::Status s = stub_->GetViewpoints(&context, request, &reply);
    ASSERT_TRUE(s.ok()) << s.error_message();
    EXPECT_EQ(reply.viewpoints_size(), 1000);
  }
  request.set_k(3000);
  grpc::ClientContext context;
  v1::GetViewpointsResponse reply;
  const grpc::Status s = stub_->GetViewpoints(&context, request, &reply);
  EXPECT_EQ(s.error_code(), StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(s.error_message().find("ask for a smaller k, or raise the server's "
                                   "--max-message-bytes"),
            std::string::npos)
      << s.error_message();
}

// With a small message limit the chunks shrink to fit it, and sides are limited so that one
// row still fits.
TEST_F(Server, ChunksFollowASmallMessageLimit) {
  options_.limits.max_message_bytes = kMinMessageBytes;
  Start();
  const int side = static_cast<int>(options_.limits.MaxSide());
  v1::CreateMapRequest wide = MapRequest("wide", fcmi::testing::RandomMap(side, 4, 3), 8);
  wide.clear_cells();  // all unknown: the cells alone would not fit a message
  ASSERT_TRUE(Create(wide).ok());
  const SurfaceRead read = ReadSurface(*stub_, SurfaceOf("wide"));
  ASSERT_TRUE(read.status.ok()) << read.status.error_message();
  EXPECT_EQ(read.values.size(), static_cast<std::size_t>(side) * 4);
  EXPECT_GE(read.chunks, 2);
  EXPECT_LE(read.largest_chunk, kMinMessageBytes);
  v1::CreateMapRequest wider = MapRequest("wider", fcmi::testing::RandomMap(side + 1, 1, 3), 8);
  wider.clear_cells();
  const grpc::Status refused = Create(wider);
  EXPECT_EQ(refused.error_code(), StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(refused.error_message().find("at most " + std::to_string(side)), std::string::npos)
      << refused.error_message();
}

TEST_F(Server, SurfaceMatchesTheEngineInChunksOfAtMostOneMebibyte) {
  const OccupancyGrid grid = fcmi::testing::RandomRooms(700, 420, 5);
  ASSERT_TRUE(Create(MapRequest("big", grid, 32)).ok());
  const SurfaceRead read = ReadSurface(*stub_, SurfaceOf("big"));
  ASSERT_TRUE(read.status.ok()) << read.status.error_message();
  EXPECT_GE(read.chunks, 2);
  EXPECT_LE(read.largest_chunk, std::size_t{1} << 20);
  const Surface<double> expected = ComputeSurfaceF64(grid, MiParams{.beams = 32});
  ASSERT_EQ(read.values.size(), expected.mi.size());
  const double peak = *std::max_element(expected.mi.begin(), expected.mi.end());
  for (std::size_t i = 0; i < read.values.size(); ++i) {
    ASSERT_NEAR(read.values[i], expected.mi[i], 1e-6 * peak) << i;
  }
  // A region, as uint16 codes.
  v1::GetSurfaceRequest region = SurfaceOf("big");
  region.mutable_region()->set_x(100);
  region.mutable_region()->set_y(50);
  region.mutable_region()->set_width(30);
  region.mutable_region()->set_height(20);
  region.set_encoding(v1::SURFACE_ENCODING_UINT16);
  const SurfaceRead part = ReadSurface(*stub_, region);
  ASSERT_TRUE(part.status.ok());
  ASSERT_EQ(part.values.size(), 600U);
  for (int y = 0; y < 20; ++y) {
    for (int x = 0; x < 30; ++x) {
      const double want = expected.at(100 + x, 50 + y);
      ASSERT_NEAR(part.values[static_cast<std::size_t>(y) * 30 + x], want,
                  2e-5 * peak + 1e-3 * want);
    }
  }
  region.mutable_region()->set_x(690);
  EXPECT_EQ(ReadSurface(*stub_, region).status.error_code(), StatusCode::INVALID_ARGUMENT);
}

TEST_F(Server, SurfaceFollowsUpdatesAndCarriesTheirVersion) {
  const OccupancyGrid grid = fcmi::testing::RandomRooms(80, 60, 6);
  ASSERT_TRUE(Create(MapRequest("m", grid)).ok());
  std::uint64_t version = 0;
  ASSERT_TRUE(Update(PatchUpdate("m", 10, 10, 20, 20, 0.5F), &version).ok());
  AwaitSurface("m", version);
  const SurfaceRead read = ReadSurface(*stub_, SurfaceOf("m"));
  EXPECT_EQ(read.version, version);
  OccupancyGrid updated = grid;
  for (int y = 10; y < 30; ++y) {
    for (int x = 10; x < 30; ++x) updated.Set(x, y, 0.5F);
  }
  const Surface<double> expected = ComputeSurfaceF64(updated, MiParams{.beams = 64});
  const double peak = *std::max_element(expected.mi.begin(), expected.mi.end());
  for (std::size_t i = 0; i < expected.mi.size(); ++i) {
    ASSERT_NEAR(read.values[i], expected.mi[i], 1e-5 * peak) << i;
  }
}

TEST_F(Server, FieldOfViewSurfacesAndViewpoints) {
  const OccupancyGrid grid = fcmi::testing::RandomRooms(70, 50, 7);
  ASSERT_TRUE(Create(MapRequest("m", grid, 40)).ok());
  v1::GetSurfaceRequest request = SurfaceOf("m");
  request.mutable_field_of_view()->set_fov(std::numbers::pi / 2);
  request.mutable_field_of_view()->set_best_heading(true);
  const SurfaceRead best = ReadSurface(*stub_, request);
  ASSERT_TRUE(best.status.ok()) << best.status.error_message();
  const BestHeadingSurface expected =
      ComputeBestHeading(grid, MiParams{.beams = 40}, std::numbers::pi / 2);
  ASSERT_EQ(best.values, expected.mi);
  ASSERT_EQ(best.headings.size(), expected.mi.size());
  // A region of it: the same values and headings, cell by cell.
  const CellRect rect{5, 7, 20, 9};
  request.mutable_region()->set_x(static_cast<std::uint32_t>(rect.x));
  request.mutable_region()->set_y(static_cast<std::uint32_t>(rect.y));
  request.mutable_region()->set_width(static_cast<std::uint32_t>(rect.width));
  request.mutable_region()->set_height(static_cast<std::uint32_t>(rect.height));
  const SurfaceRead part = ReadSurface(*stub_, request);
  ASSERT_TRUE(part.status.ok()) << part.status.error_message();
  ASSERT_EQ(part.values.size(), 180U);
  ASSERT_EQ(part.headings.size(), 180U);
  for (int y = 0; y < rect.height; ++y) {
    for (int x = 0; x < rect.width; ++x) {
      const std::size_t at = static_cast<std::size_t>(y) * rect.width + x;
      const std::size_t cell = grid.geometry().Index(rect.x + x, rect.y + y);
      EXPECT_EQ(part.values[at], expected.mi[cell]) << x << ", " << y;
      EXPECT_EQ(part.headings[at], best.headings[cell]) << x << ", " << y;
    }
  }
  request.clear_region();

  grpc::ClientContext context;
  v1::GetViewpointsRequest vp;
  vp.set_map_id("m");
  vp.set_k(3);
  vp.mutable_field_of_view()->set_fov(std::numbers::pi / 2);
  v1::GetViewpointsResponse reply;
  ASSERT_TRUE(stub_->GetViewpoints(&context, vp, &reply).ok());
  ASSERT_EQ(reply.viewpoints_size(), 3);
  const std::vector<Viewpoint> top = TopViewpoints(expected, grid, ViewpointQuery{.k = 3});
  for (int i = 0; i < 3; ++i) {
    EXPECT_EQ(reply.viewpoints(i).cell_x(), static_cast<std::uint32_t>(top[i].cell_x));
    EXPECT_TRUE(reply.viewpoints(i).has_heading());
  }
}

TEST_F(Server, ViewpointsPlainAndConditioned) {
  const OccupancyGrid grid = fcmi::testing::ShippedMap("classroom_incomplete_small");
  ASSERT_TRUE(Create(MapRequest("m", grid, 200)).ok());
  auto ask = [&](bool conditioned, std::vector<v1::Pose> claimed = {}) {
    grpc::ClientContext context;
    v1::GetViewpointsRequest request;
    request.set_map_id("m");
    request.set_k(4);
    request.set_min_separation_m(3.0);
    request.set_conditioned(conditioned);
    for (const auto& c : claimed) *request.add_claimed() = c;
    v1::GetViewpointsResponse reply;
    EXPECT_TRUE(stub_->GetViewpoints(&context, request, &reply).ok());
    return reply;
  };
  const v1::GetViewpointsResponse plain = ask(false);
  const v1::GetViewpointsResponse fleet = ask(true);
  ASSERT_EQ(plain.viewpoints_size(), 4);
  ASSERT_EQ(fleet.viewpoints_size(), 4);
  EXPECT_EQ(plain.viewpoints(0).cell_x(), fleet.viewpoints(0).cell_x());
  EXPECT_LT(fleet.viewpoints(1).mi(), plain.viewpoints(1).mi());
  v1::Pose claim;
  claim.set_x(plain.viewpoints(0).x());
  claim.set_y(plain.viewpoints(0).y());
  const v1::GetViewpointsResponse claimed = ask(true, {claim});
  EXPECT_LT(claimed.viewpoints(0).mi(), plain.viewpoints(0).mi());

  grpc::ClientContext context;
  v1::GetViewpointsRequest bad;
  bad.set_map_id("m");
  bad.set_k(0);
  v1::GetViewpointsResponse reply;
  EXPECT_EQ(stub_->GetViewpoints(&context, bad, &reply).error_code(), StatusCode::INVALID_ARGUMENT);
  grpc::ClientContext context2;
  bad.set_k(2);
  bad.set_mask("xyz");
  EXPECT_EQ(stub_->GetViewpoints(&context2, bad, &reply).error_code(),
            StatusCode::INVALID_ARGUMENT);
}

TEST_F(Server, EvaluatesPosesExactly) {
  const OccupancyGrid grid = fcmi::testing::RandomRooms(50, 40, 8);
  ASSERT_TRUE(Create(MapRequest("m", grid)).ok());
  grpc::ClientContext context;
  v1::EvaluatePosesRequest request;
  request.set_map_id("m");
  for (const auto& [x, y] : {std::pair{0.3, 0.4}, std::pair{1.2, 0.9}, std::pair{-5.0, 1.0}}) {
    v1::Pose* pose = request.add_poses();
    pose->set_x(x);
    pose->set_y(y);
  }
  v1::EvaluatePosesResponse reply;
  ASSERT_TRUE(stub_->EvaluatePoses(&context, request, &reply).ok());
  const PoseEvaluator oracle(grid, MiParams{.beams = 64});
  ASSERT_EQ(reply.mi_size(), 3);
  EXPECT_DOUBLE_EQ(reply.mi(0), oracle.EvaluateWorld({0.3, 0.4}));
  EXPECT_DOUBLE_EQ(reply.mi(1), oracle.EvaluateWorld({1.2, 0.9}));
  EXPECT_EQ(reply.mi(2), 0.0);
  grpc::ClientContext context2;
  request.set_fov(1.0);  // needs headings
  EXPECT_EQ(stub_->EvaluatePoses(&context2, request, &reply).error_code(),
            StatusCode::INVALID_ARGUMENT);
}

// A request is held to its work bound, poses x beams in view x (width + height), up front.
TEST_F(Server, PoseEvaluationsAreHeldToTheirWorkLimit) {
  options_.limits.max_pose_work = 50000;
  Start();
  ASSERT_TRUE(Create(MapRequest("m", fcmi::testing::RandomRooms(60, 40, 8))).ok());
  auto evaluate = [&](int poses, double fov) {
    grpc::ClientContext context;
    v1::EvaluatePosesRequest request;
    request.set_map_id("m");
    request.set_fov(fov);
    for (int i = 0; i < poses; ++i) {
      v1::Pose* pose = request.add_poses();
      pose->set_x(0.5);
      pose->set_y(0.5);
      pose->set_heading(0.0);
    }
    v1::EvaluatePosesResponse reply;
    return stub_->EvaluatePoses(&context, request, &reply);
  };
  // 64 beams, rays of at most 100 cells: 7 poses are 44800 cells, 8 are 51200.
  EXPECT_TRUE(evaluate(7, 0.0).ok());
  ExpectRefused(evaluate(8, 0.0), StatusCode::RESOURCE_EXHAUSTED, "--max-pose-work");
  // Half the circle in view is half the beams.
  EXPECT_TRUE(evaluate(14, std::numbers::pi).ok());
}

// Conditioned viewpoints are held to both bounds up front: the scans of claims and picks to
// --max-pose-work, the picks' passes over the map to --max-selection-work.
TEST_F(Server, ConditionedViewpointsAreHeldToTheirWorkLimits) {
  options_.limits.max_pose_work = 50000;            // 64 beams x 100 cells: 7 scans
  options_.limits.max_selection_work = 2 * 153600;  // 60 x 40 cells x 64 beams: 2 picks
  Start();
  ASSERT_TRUE(Create(MapRequest("m", fcmi::testing::RandomRooms(60, 40, 8))).ok());
  auto select = [&](std::uint32_t k, int claims) {
    grpc::ClientContext context;
    v1::GetViewpointsRequest request;
    request.set_map_id("m");
    request.set_k(k);
    request.set_conditioned(true);
    for (int i = 0; i < claims; ++i) {
      v1::Pose* pose = request.add_claimed();
      pose->set_x(0.5 + i);
      pose->set_y(0.5);
    }
    v1::GetViewpointsResponse reply;
    return stub_->GetViewpoints(&context, request, &reply);
  };
  EXPECT_TRUE(select(2, 5).ok());
  ExpectRefused(select(2, 6), StatusCode::RESOURCE_EXHAUSTED, "--max-pose-work");
  ExpectRefused(select(3, 0), StatusCode::RESOURCE_EXHAUSTED,
                "--max-selection-work): ask for at most 2 picks");
}

// Exact evaluations run on the handler thread, one pose after another: deleting the map ends
// them instead of leaving the thread busy for the rest of the request.
TEST_F(Server, DeletingAMapStopsItsPoseEvaluation) {
  options_.limits.max_poses = 20000;  // seconds of work, more when sanitized
  Start();
  ASSERT_TRUE(Create(MapRequest("m", fcmi::testing::RandomMap(200, 200, 5), 400)).ok());
  AwaitSurface("m", 0);
  v1::EvaluatePosesRequest request;
  request.set_map_id("m");
  for (int i = 0; i < 20000; ++i) {
    v1::Pose* pose = request.add_poses();
    pose->set_x(0.5 + 0.05 * (i % 150));
    pose->set_y(0.5 + 0.05 * ((i / 150) % 150));
  }
  grpc::Status status;
  std::atomic<bool> done{false};
  std::thread caller([&] {
    grpc::ClientContext context;
    v1::EvaluatePosesResponse reply;
    status = stub_->EvaluatePoses(&context, request, &reply);
    done = true;
  });
  // Whether or not the evaluation has begun, the call must end as NOT_FOUND: the map is gone
  // either before it is found or while its poses are evaluated.
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  EXPECT_FALSE(done.load()) << "the evaluation should take far longer: " << status.error_message();
  ASSERT_TRUE(Delete("m").ok());
  caller.join();
  EXPECT_EQ(status.error_code(), StatusCode::NOT_FOUND) << status.error_message();
}

TEST_F(Server, WatchSendsEachNewVersionAndASlowReaderGetsTheLatest) {
  ASSERT_TRUE(Create(MapRequest("m", fcmi::testing::RandomRooms(60, 40, 9))).ok());
  grpc::ClientContext context;
  v1::WatchRequest request;
  request.mutable_viewpoints()->set_map_id("m");
  request.mutable_viewpoints()->set_k(2);
  auto reader = stub_->Watch(&context, request);
  v1::WatchEvent event;
  ASSERT_TRUE(reader->Read(&event));
  EXPECT_EQ(event.version(), 0U);
  EXPECT_EQ(event.viewpoints().viewpoints_size(), 2);
  std::uint64_t version = 0;
  ASSERT_TRUE(Update(PatchUpdate("m", 5, 5, 10, 10, 0.5F), &version).ok());
  ASSERT_TRUE(reader->Read(&event));
  EXPECT_EQ(event.version(), version);
  // Many versions while the reader is away: it catches up with the latest, not all of them.
  for (int i = 0; i < 30; ++i)
    ASSERT_TRUE(Update(PatchUpdate("m", 1, 1, 3, 3, 0.02F * i), &version).ok());
  AwaitSurface("m", version);
  int events = 0;
  while (event.version() < version && reader->Read(&event)) ++events;
  EXPECT_EQ(event.version(), version);
  EXPECT_LT(events, 30);
  context.TryCancel();
  while (reader->Read(&event)) {
  }
  EXPECT_EQ(reader->Finish().error_code(), StatusCode::CANCELLED);
}

TEST_F(Server, WatchesASurfaceRegionAndEndsWhenTheMapGoes) {
  ASSERT_TRUE(Create(MapRequest("m", fcmi::testing::RandomRooms(60, 40, 13))).ok());
  grpc::ClientContext context;
  v1::WatchRequest request;
  request.mutable_surface()->set_map_id("m");
  request.mutable_surface()->mutable_region()->set_width(20);
  request.mutable_surface()->mutable_region()->set_height(10);
  auto reader = stub_->Watch(&context, request);
  v1::WatchEvent event;
  ASSERT_TRUE(reader->Read(&event));
  ASSERT_TRUE(event.has_surface_chunk());
  EXPECT_TRUE(event.surface_chunk().last());
  EXPECT_EQ(event.surface_chunk().values_size(), 200);
  std::uint64_t version = 0;
  ASSERT_TRUE(Update(PatchUpdate("m", 0, 0, 4, 4, 1.0F), &version).ok());
  ASSERT_TRUE(reader->Read(&event));
  EXPECT_EQ(event.version(), version);
  EXPECT_EQ(event.surface_chunk().version(), version);
  ASSERT_TRUE(Delete("m").ok());
  while (reader->Read(&event)) {
  }
  EXPECT_EQ(reader->Finish().error_code(), StatusCode::NOT_FOUND);
}

bool AwaitNoActiveCalls(const FcmiServer& server) {
  for (int i = 0; i < 600 && server.active_calls() > 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return server.active_calls() == 0;
}

// A client that stops reading leaves the call blocked in a write, where no check of the
// deletion reaches it: the call, and what it holds of the map, ends only by being cancelled.
TEST_F(Server, StreamsOfADeletedMapThatNobodyReadsAreCancelled) {
  options_.limits.stuck_stream_grace = std::chrono::milliseconds(300);
  Start();
  UnreadStreams streams;
  ASSERT_NO_FATAL_FAILURE(CreateMapWithUnreadStreams(streams));
  ASSERT_TRUE(Delete("m").ok());
  // Unread, both handlers end only by the cancellation.
  EXPECT_TRUE(AwaitNoActiveCalls(*server_));
  streams.ExpectCancelled();
}

// On a map that stays, too: a write that waits past the stalled-write timeout cancels its call,
// which would otherwise hold its thread and snapshot for as long as the connection lives.
TEST_F(Server, StreamsThatNobodyReadsAreCancelledAfterTheStalledWriteTimeout) {
  options_.limits.stalled_write_timeout = std::chrono::milliseconds(500);
  Start();
  UnreadStreams streams;
  ASSERT_NO_FATAL_FAILURE(CreateMapWithUnreadStreams(streams));
  EXPECT_TRUE(AwaitNoActiveCalls(*server_));
  streams.ExpectCancelled();
  EXPECT_EQ(Info("m").map_id(), "m");
}

TEST(CallSlots, CountEachClientAndAllCalls) {
  CallSlots slots(3, 2);
  grpc::Status refusal;
  auto a1 = slots.TryTake("a", refusal);
  auto a2 = slots.TryTake("a", refusal);
  ASSERT_TRUE(a1 && a2);
  EXPECT_FALSE(slots.TryTake("a", refusal));
  ExpectRefused(refusal, StatusCode::RESOURCE_EXHAUSTED, "a already has 2 calls");
  ExpectRefused(refusal, StatusCode::RESOURCE_EXHAUSTED, "--max-calls-per-client 2");
  auto b1 = slots.TryTake("b", refusal);
  ASSERT_TRUE(b1);
  EXPECT_EQ(slots.in_progress(), 3U);
  EXPECT_FALSE(slots.TryTake("c", refusal));
  ExpectRefused(refusal, StatusCode::RESOURCE_EXHAUSTED, "--max-calls 3");
  a1.reset();
  EXPECT_EQ(slots.in_progress(), 2U);
  auto a3 = slots.TryTake("a", refusal);  // a's freed slot, and room in all
  EXPECT_TRUE(a3);
  EXPECT_FALSE(slots.TryTake("a", refusal));
  a2.reset();
  a3.reset();
  b1.reset();
  EXPECT_EQ(slots.in_progress(), 0U);
  EXPECT_TRUE(slots.TryTake("a", refusal) && slots.TryTake("a", refusal));
}

TEST(CallSlots, AClientIsItsAddressWithoutThePort) {
  EXPECT_EQ(ClientOfPeer("ipv4:10.0.0.7:53122"), "ipv4:10.0.0.7");
  EXPECT_EQ(ClientOfPeer("ipv6:[::1]:50051"), "ipv6:[::1]");
  EXPECT_EQ(ClientOfPeer("ipv6:%5B::1%5D:50051"), "ipv6:%5B::1%5D");
  EXPECT_EQ(ClientOfPeer("unix:/run/fcmi.sock"), "unix:/run/fcmi.sock");
  EXPECT_EQ(ClientOfPeer("ipv4:10.0.0.7"), "ipv4:10.0.0.7");
  EXPECT_EQ(ClientOfPeer(""), "");
}

// Each open stream holds a server thread: one client's streams must not take them all.
TEST_F(Server, ACallerIsHeldToItsCallsInProgress) {
  options_.limits.max_calls_per_client = 2;
  Start();
  ViewpointWatch first;
  ViewpointWatch second;
  ASSERT_NO_FATAL_FAILURE(OpenTwoWatchesUpTo("--max-calls-per-client 2", first, second));
  ViewpointWatch third;
  v1::WatchRequest request;
  request.mutable_viewpoints()->set_map_id("m");
  third.reader = stub_->Watch(&third.context, request);
  v1::WatchEvent event;
  EXPECT_FALSE(third.reader->Read(&event));
  ExpectRefused(third.reader->Finish(), StatusCode::RESOURCE_EXHAUSTED, "--max-calls-per-client");
  first.Close();
  EXPECT_TRUE(GetMapOnceLetIn("m").ok());
  second.Close();
}

// A peer that vanishes without closing its connection (a robot out of range) stops answering
// the server's pings: the connection is dropped and its streams end within the keepalive time
// and timeout, not when TCP gives up many minutes later.
TEST_F(Server, AVanishedPeersStreamsEndAfterTheKeepaliveTimeout) {
  // Shorter than the flags allow: the client here is in-process, read by the server's threads.
  options_.keepalive_time = std::chrono::milliseconds(500);
  options_.keepalive_timeout = std::chrono::seconds(2);
  Start();
  ASSERT_TRUE(Create(MapRequest("m", fcmi::testing::RandomRooms(40, 30, 9))).ok());
  testing::TcpRelay relay(server_->port());
  const auto stub = v1::Fcmi::NewStub(grpc::CreateChannel(
      "127.0.0.1:" + std::to_string(relay.port()), grpc::InsecureChannelCredentials()));
  ViewpointWatch watch;
  ASSERT_NO_FATAL_FAILURE(watch.Open(*stub, "m"));
  std::this_thread::sleep_for(std::chrono::seconds(2));  // answered pings keep it open
  EXPECT_EQ(server_->active_calls(), 1);
  relay.GoSilent();
  const auto silent = std::chrono::steady_clock::now();
  for (int i = 0; i < 400 && server_->active_calls() > 0; ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_EQ(server_->active_calls(), 0);
  EXPECT_LT(std::chrono::steady_clock::now() - silent, std::chrono::seconds(10));
  watch.context.TryCancel();
  EXPECT_FALSE(watch.reader->Finish().ok());
}

TEST_F(Server, AllCallersTogetherAreHeldToTheServersCallsInProgress) {
  options_.limits.max_calls = 2;
  Start();
  ViewpointWatch first;
  ViewpointWatch second;
  ASSERT_NO_FATAL_FAILURE(OpenTwoWatchesUpTo("--max-calls 2", first, second));
  second.Close();
  EXPECT_TRUE(GetMapOnceLetIn("m").ok());
  first.Close();
}

// A malformed request is refused before any wait for the map's first surface, which here
// takes many seconds.
TEST_F(Server, BadRequestsAreRefusedBeforeTheFirstSurface) {
  ASSERT_TRUE(
      Create(MapRequest("m", fcmi::testing::RandomMap(kSlowMapSide, kSlowMapSide, 10), 3600)).ok());
  const auto deadline = std::chrono::seconds(5);
  v1::GetSurfaceRequest far = SurfaceOf("m");
  far.mutable_region()->set_x(10000);
  far.mutable_region()->set_width(1);
  far.mutable_region()->set_height(1);
  const SurfaceRead region = ReadSurface(*stub_, far, deadline);
  EXPECT_EQ(region.status.error_code(), StatusCode::INVALID_ARGUMENT)
      << region.status.error_message();
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + deadline);
    v1::GetViewpointsRequest request;
    request.set_map_id("m");
    request.set_k(1);
    request.mutable_field_of_view()->set_fov(1.0);
    request.add_claimed()->set_x(1.0);
    v1::GetViewpointsResponse reply;
    const grpc::Status status = stub_->GetViewpoints(&context, request, &reply);
    EXPECT_EQ(status.error_code(), StatusCode::INVALID_ARGUMENT) << status.error_message();
    EXPECT_NE(status.error_message().find("claimed[0] needs a heading"), std::string::npos)
        << status.error_message();
  }
  {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + deadline);
    v1::WatchRequest request;
    request.mutable_surface()->set_map_id("m");
    request.mutable_surface()->set_encoding(static_cast<v1::SurfaceEncoding>(77));
    auto reader = stub_->Watch(&context, request);
    v1::WatchEvent event;
    EXPECT_FALSE(reader->Read(&event));
    EXPECT_EQ(reader->Finish().error_code(), StatusCode::INVALID_ARGUMENT);
  }
  EXPECT_FALSE(Info("m").surface_ready());
  ASSERT_TRUE(Delete("m").ok());
}

// Work cut short by a shutdown is UNAVAILABLE, which a client retries, not CANCELLED, which
// says the client itself gave up.
TEST_F(Server, WorkStoppedByAShutdownIsUnavailable) {
  ASSERT_TRUE(
      Create(MapRequest("m", fcmi::testing::RandomMap(kSlowMapSide, kSlowMapSide, 10), 400)).ok());
  AwaitSurface("m", 0);
  SurfaceRead read;
  std::jthread reader = ReadFieldOfViewSurfaceInBackground("m", read);
  ASSERT_EQ(server_->active_calls(), 1);
  server_->Shutdown();
  reader.join();
  EXPECT_EQ(read.status.error_code(), StatusCode::UNAVAILABLE) << read.status.error_message();
}

TEST_F(Server, ADeadlineStopsASlowSurface) {
  ASSERT_TRUE(
      Create(MapRequest("m", fcmi::testing::RandomMap(kSlowMapSide, kSlowMapSide, 10), 400)).ok());
  AwaitSurface("m", 0);
  v1::GetSurfaceRequest request = SurfaceOf("m");
  request.mutable_field_of_view()->set_fov(1.0);
  const auto start = std::chrono::steady_clock::now();
  const SurfaceRead read = ReadSurface(*stub_, request, std::chrono::milliseconds(200));
  EXPECT_EQ(read.status.error_code(), StatusCode::DEADLINE_EXCEEDED);
  // The server stopped the work: the next request is served promptly.
  const SurfaceRead next = ReadSurface(*stub_, SurfaceOf("m"));
  EXPECT_TRUE(next.status.ok());
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(10));
}

TEST_F(Server, DeletingAMapStopsItsFieldOfViewWork) {
  ASSERT_TRUE(
      Create(MapRequest("m", fcmi::testing::RandomMap(kSlowMapSide, kSlowMapSide, 10), 400)).ok());
  const auto created = std::chrono::steady_clock::now();
  AwaitSurface("m", 0);
  // The best-heading pass below takes longer than the first surface did; both slow down alike
  // under load or a sanitizer, so the first surface's time is the yardstick, not a fixed bound.
  const auto first_surface = std::chrono::steady_clock::now() - created;
  SurfaceRead read;
  std::jthread reader = ReadFieldOfViewSurfaceInBackground("m", read);
  ASSERT_EQ(server_->active_calls(), 1);
  const auto start = std::chrono::steady_clock::now();
  ASSERT_TRUE(Delete("m").ok());
  reader.join();
  const auto stopped = std::chrono::steady_clock::now() - start;
  EXPECT_EQ(read.status.error_code(), StatusCode::NOT_FOUND) << read.status.error_message();
  EXPECT_EQ(read.chunks, 0);
  EXPECT_LT(stopped, first_surface / 2)
      << "stopped after " << std::chrono::duration<double>(stopped).count()
      << " s; the first surface took " << std::chrono::duration<double>(first_surface).count()
      << " s";
}

TEST_F(Server, ReadersSeeConsistentSnapshotsWhileWritersUpdate) {
  const OccupancyGrid grid = fcmi::testing::RandomRooms(60, 40, 11);
  ASSERT_TRUE(Create(MapRequest("m", grid)).ok());
  std::vector<std::thread> writers;
  for (int w = 0; w < 2; ++w) {
    writers.emplace_back([&, w] {
      for (int i = 0; i < 40; ++i) {
        Update(PatchUpdate("m", static_cast<std::uint32_t>(w * 20), 0, 10, 40, 0.02F * i));
      }
    });
  }
  // Each cell of the written columns holds one value per version; a snapshot's surface must be
  // the one its own grid gives.
  for (int r = 0; r < 5; ++r) {
    const SurfaceRead read = ReadSurface(*stub_, SurfaceOf("m"));
    ASSERT_TRUE(read.status.ok());
    EXPECT_LE(read.version, Info("m").version());
  }
  for (auto& t : writers) t.join();
  const std::uint64_t last = Info("m").version();
  EXPECT_EQ(last, 80U);
  AwaitSurface("m", last);
  grpc::ClientContext context;
  v1::GetMapRequest get;
  get.set_map_id("m");
  get.set_include_cells(true);
  v1::GetMapResponse map;
  ASSERT_TRUE(stub_->GetMap(&context, get, &map).ok());
  std::vector<float> cells(map.cells().values().begin(), map.cells().values().end());
  for (float& c : cells) c = c == -1.0F ? OccupancyGrid::kUnknown : c;
  const Surface<double> expected =
      ComputeSurfaceF64(OccupancyGrid(grid.geometry(), cells), MiParams{.beams = 64});
  const SurfaceRead read = ReadSurface(*stub_, SurfaceOf("m"));
  EXPECT_EQ(read.version, last);
  const double peak = *std::max_element(expected.mi.begin(), expected.mi.end());
  for (std::size_t i = 0; i < expected.mi.size(); ++i) {
    ASSERT_NEAR(read.values[i], expected.mi[i], 1e-5 * peak) << i;
  }
}

// A kept map wider than a lowered message limit allows is still served; a surface whose rows
// no longer fit in a message is refused with the reason, not with gRPC's own words.
TEST_F(Server, AKeptMapPastLoweredLimitsIsServedAndSaysWhatNoLongerFits) {
  UseStore();
  constexpr int kWide = 8200;
  ASSERT_TRUE(Create(MapRequest("wide", fcmi::testing::RandomMap(kWide, 2, 4), 8)).ok());
  options_.limits.max_message_bytes = kMinMessageBytes;
  Start();
  AwaitSurface("wide", 0);
  EXPECT_EQ(ReadSurface(*stub_, SurfaceOf("wide")).values.size(), 2U * kWide);
  v1::GetSurfaceRequest narrow_view = SurfaceOf("wide");
  narrow_view.mutable_field_of_view()->set_fov(1.0);
  const SurfaceRead refused = ReadSurface(*stub_, narrow_view);
  EXPECT_EQ(refused.status.error_code(), StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(refused.status.error_message().find("narrower region"), std::string::npos)
      << refused.status.error_message();
  narrow_view.mutable_region()->set_width(kWide / 2);
  narrow_view.mutable_region()->set_height(2);
  const SurfaceRead half = ReadSurface(*stub_, narrow_view);
  EXPECT_TRUE(half.status.ok()) << half.status.error_message();
  EXPECT_EQ(half.values.size(), static_cast<std::size_t>(kWide));
}

TEST_F(Server, StoreBringsMapsBackAtTheirVersion) {
  UseStore();
  const OccupancyGrid grid = fcmi::testing::RandomRooms(50, 30, 12);
  ASSERT_TRUE(Create(MapRequest("kept", grid)).ok());
  ASSERT_TRUE(Create(MapRequest("gone", grid)).ok());
  for (std::uint32_t i = 0; i < 300; ++i) {  // past a compaction
    ASSERT_TRUE(Update(PatchUpdate("kept", i % 40, i % 20, 3, 3, (i % 10) * 0.1F)).ok());
  }
  ASSERT_TRUE(Delete("gone").ok());
  auto cells = [&] {
    grpc::ClientContext c;
    v1::GetMapRequest get;
    get.set_map_id("kept");
    get.set_include_cells(true);
    v1::GetMapResponse reply;
    EXPECT_TRUE(stub_->GetMap(&c, get, &reply).ok());
    return reply;
  };
  const v1::GetMapResponse before = cells();
  Start();  // a new server on the same store
  EXPECT_EQ(server_->restored_maps(), 1U);
  const v1::GetMapResponse after = cells();
  EXPECT_EQ(after.info().version(), 300U);
  ASSERT_EQ(after.cells().values_size(), before.cells().values_size());
  for (int i = 0; i < after.cells().values_size(); ++i) {
    const float a = after.cells().values(i);
    const float b = before.cells().values(i);
    ASSERT_EQ(a, b) << i;
  }
  grpc::ClientContext gone_context;
  v1::GetMapRequest gone;
  gone.set_map_id("gone");
  v1::GetMapResponse gone_reply;
  EXPECT_EQ(stub_->GetMap(&gone_context, gone, &gone_reply).error_code(), StatusCode::NOT_FOUND);
}

// Rows of the store's update log, read from its file.
int StoredUpdateRows(const std::string& data_dir) {
  sqlite3* db = nullptr;
  int rows = -1;
  if (sqlite3_open_v2((data_dir + "/fcmi.sqlite3").c_str(), &db, SQLITE_OPEN_READONLY, nullptr) ==
      SQLITE_OK) {
    sqlite3_stmt* count = nullptr;
    sqlite3_prepare_v2(db, "SELECT COUNT(*) FROM updates", -1, &count, nullptr);
    if (sqlite3_step(count) == SQLITE_ROW) rows = sqlite3_column_int(count, 0);
    sqlite3_finalize(count);
  }
  sqlite3_close(db);
  return rows;
}

// Updates from before a restart count towards the next compaction: a server restarted more
// often than it compacts keeps its log as short as one that runs on.
TEST_F(Server, RestartsDoNotPostponeCompaction) {
  UseStore();
  const OccupancyGrid grid = fcmi::testing::RandomRooms(30, 20, 5);
  ASSERT_TRUE(Create(MapRequest("often", grid, 16)).ok());
  std::uint32_t updates = 0;
  for (int restart = 0; restart < 4; ++restart) {
    for (int i = 0; i < 200; ++i, ++updates) {  // fewer than a compaction's 256
      ASSERT_TRUE(Update(PatchUpdate("often", updates % 28, updates % 18, 2, 2, 0.3F)).ok());
    }
    Start();
  }
  EXPECT_EQ(Info("often").version(), 800U);
  stub_.reset();
  server_.reset();
  const int rows = StoredUpdateRows(data_dir_);
  EXPECT_GE(rows, 0);
  EXPECT_LT(rows, 256) << "the log was not compacted across restarts";
  Start();
  EXPECT_EQ(Info("often").version(), 800U);
}

// A client that resends its whole map with every update (as a republished ROS map) has its log
// compacted by size, long before the count of updates would: the log stays within a few grids.
TEST_F(Server, WholeMapUpdatesAreCompactedBySize) {
  UseStore();
  ASSERT_TRUE(Create(MapRequest("whole", fcmi::testing::RandomRooms(30, 20, 5), 16)).ok());
  for (int i = 0; i < 10; ++i) {
    ASSERT_TRUE(Update(PatchUpdate("whole", 0, 0, 30, 20, 0.05F * i)).ok());
  }
  EXPECT_EQ(Info("whole").version(), 10U);
  stub_.reset();
  server_.reset();
  EXPECT_LE(StoredUpdateRows(data_dir_), 2);
  Start();
  EXPECT_EQ(Info("whole").version(), 10U);
}

std::string StartError(const ServerOptions& options) {
  try {
    FcmiServer server(options);
  } catch (const std::exception& e) {
    return e.what();
  }
  return "started";
}

TEST_F(Server, ADamagedStoreRecordIsReportedByNameNotLoaded) {
  UseStore();
  ASSERT_TRUE(Create(MapRequest("damaged", fcmi::testing::RandomMap(20, 20, 1))).ok());
  for (std::uint32_t i = 0; i < 3; ++i)
    ASSERT_TRUE(Update(PatchUpdate("damaged", i, i, 2, 2, 0.5F)).ok());
  stub_.reset();
  server_.reset();
  // One byte of the second update's record changes.
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open((data_dir_ + "/fcmi.sqlite3").c_str(), &db), SQLITE_OK);
  sqlite3_stmt* read = nullptr;
  sqlite3_prepare_v2(db, "SELECT data FROM updates WHERE id = 'damaged' AND version = 2", -1, &read,
                     nullptr);
  ASSERT_EQ(sqlite3_step(read), SQLITE_ROW);
  std::string blob(static_cast<const char*>(sqlite3_column_blob(read, 0)),
                   static_cast<std::size_t>(sqlite3_column_bytes(read, 0)));
  sqlite3_finalize(read);
  blob[blob.size() / 2] = static_cast<char>(blob[blob.size() / 2] ^ 1);
  sqlite3_stmt* write = nullptr;
  sqlite3_prepare_v2(db, "UPDATE updates SET data = ? WHERE id = 'damaged' AND version = 2", -1,
                     &write, nullptr);
  sqlite3_bind_blob(write, 1, blob.data(), static_cast<int>(blob.size()), SQLITE_TRANSIENT);
  ASSERT_EQ(sqlite3_step(write), SQLITE_DONE);
  sqlite3_finalize(write);
  sqlite3_close(db);
  const std::string error = StartError(options_);
  EXPECT_NE(error.find("fcmi.sqlite3"), std::string::npos) << error;
  EXPECT_NE(error.find("map damaged"), std::string::npos) << error;
  EXPECT_NE(error.find("update 2 fails its checksum"), std::string::npos) << error;
}

// SQLite would open an emptied file as a new database: the server refuses it instead of
// starting with no maps.
TEST_F(Server, AnEmptiedStoreFileIsRefused) {
  UseStore();
  ASSERT_TRUE(Create(MapRequest("kept", fcmi::testing::RandomMap(10, 10, 1), 8)).ok());
  stub_.reset();
  server_.reset();  // a clean stop folds the log into the main file
  ASSERT_FALSE(std::filesystem::exists(data_dir_ + "/fcmi.sqlite3-wal"));
  std::filesystem::resize_file(data_dir_ + "/fcmi.sqlite3", 0);
  const std::string error = StartError(options_);
  EXPECT_NE(error.find("fcmi.sqlite3 is empty"), std::string::npos) << error;
  std::filesystem::remove(data_dir_ + "/fcmi.sqlite3");
  Start();  // removed: a fresh store
  EXPECT_EQ(server_->restored_maps(), 0U);
}

// A new store is made under another name and renamed into place, so a first start cut short
// leaves no empty store file, only that other file, which the next start makes afresh.
TEST_F(Server, AFirstStartCutShortLeavesNoEmptyStore) {
  UseFreshDataDir();
  std::filesystem::create_directories(data_dir_);
  std::ofstream(data_dir_ + "/fcmi.sqlite3.creating") << "what a killed first start left";
  Start();
  ASSERT_TRUE(Create(MapRequest("kept", fcmi::testing::RandomMap(10, 10, 1), 8)).ok());
  EXPECT_FALSE(std::filesystem::exists(data_dir_ + "/fcmi.sqlite3.creating"));
  stub_.reset();
  server_.reset();
  Start();
  EXPECT_EQ(server_->restored_maps(), 1U);
}

TEST_F(Server, AStoreFileThatIsNotADatabaseIsRefusedByName) {
  UseStore();
  stub_.reset();
  server_.reset();
  std::filesystem::remove(data_dir_ + "/fcmi.sqlite3-wal");
  std::filesystem::remove(data_dir_ + "/fcmi.sqlite3-shm");
  {
    std::ofstream garbage(data_dir_ + "/fcmi.sqlite3", std::ios::binary | std::ios::trunc);
    garbage << std::string(8192, 'x');
  }
  const std::string error = StartError(options_);
  EXPECT_NE(error.find("fcmi.sqlite3"), std::string::npos) << error;
  EXPECT_NE(error.find("not a database"), std::string::npos) << error;
}

// A table of hostile requests, each with the status it must get; afterwards the server is
// healthy and the other maps are unchanged.
TEST_F(Server, CatalogOfBadRequests) {
  const OccupancyGrid grid = fcmi::testing::RandomRooms(40, 30, 14);
  ASSERT_TRUE(Create(MapRequest("victim", grid)).ok());
  ASSERT_TRUE(Create(MapRequest("bystander", grid)).ok());
  AwaitSurface("bystander", 0);
  const SurfaceRead before = ReadSurface(*stub_, SurfaceOf("bystander"));
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const float inf = std::numeric_limits<float>::infinity();
  struct Case {
    std::string name;
    StatusCode expected;
    std::function<grpc::Status()> call;
    std::string names_field;  // the field the message must name, when set
  };
  auto create = [&](auto edit) {
    return [&, edit] {
      v1::CreateMapRequest r = MapRequest("fresh", grid);
      edit(r);
      return Create(r);
    };
  };
  auto update = [&](auto edit) {
    return [&, edit] {
      v1::UpdateMapRequest r = PatchUpdate("victim", 0, 0, 2, 2, 0.5F);
      edit(r);
      return Update(r);
    };
  };
  auto viewpoints = [&](auto edit) {
    return [&, edit] {
      v1::GetViewpointsRequest r;
      r.set_map_id("victim");
      r.set_k(3);
      edit(r);
      grpc::ClientContext context;
      v1::GetViewpointsResponse reply;
      return stub_->GetViewpoints(&context, r, &reply);
    };
  };
  const std::vector<Case> cases = {
      {"NaN cell", StatusCode::INVALID_ARGUMENT, update([&](auto& r) {
         r.mutable_patches(0)->mutable_cells()->mutable_occupancy()->set_values(0, nan);
       })},
      {"NaN log-odds", StatusCode::INVALID_ARGUMENT, update([&](auto& r) {
         auto* cells = r.mutable_patches(0)->mutable_cells();
         cells->clear_occupancy();
         for (int i = 0; i < 4; ++i) cells->mutable_log_odds()->add_values(i == 2 ? nan : 0.0F);
       })},
      {"cell above 1", StatusCode::INVALID_ARGUMENT, update([&](auto& r) {
         r.mutable_patches(0)->mutable_cells()->mutable_occupancy()->set_values(0, 2.0F);
       })},
      {"inf cell", StatusCode::INVALID_ARGUMENT,
       create([&](auto& r) { r.mutable_cells()->mutable_occupancy()->set_values(5, inf); })},
      {"NaN resolution", StatusCode::INVALID_ARGUMENT,
       create([&](auto& r) { r.mutable_geometry()->set_resolution(nan); })},
      {"negative resolution", StatusCode::INVALID_ARGUMENT,
       create([&](auto& r) { r.mutable_geometry()->set_resolution(-1); })},
      {"zero width", StatusCode::INVALID_ARGUMENT,
       create([&](auto& r) { r.mutable_geometry()->set_width(0); })},
      {"huge size", StatusCode::RESOURCE_EXHAUSTED, create([&](auto& r) {
         r.mutable_geometry()->set_width(4000000000U);
         r.mutable_geometry()->set_height(4000000000U);
       })},
      {"zero beams means default", StatusCode::OK,
       create([&](auto& r) { r.mutable_settings()->mutable_sensor()->set_beams(0); })},
      {"huge beams", StatusCode::INVALID_ARGUMENT, create([&](auto& r) {
         r.set_map_id("b");
         r.mutable_settings()->mutable_sensor()->set_beams(1U << 30);
       })},
      {"NaN ln lambda", StatusCode::INVALID_ARGUMENT, create([&](auto& r) {
         r.set_map_id("c");
         r.mutable_settings()->mutable_sensor()->set_ln_lambda(nan);
       }),
       "settings.sensor.ln_lambda must be in (0, 700], got nan"},
      {"huge ln lambda", StatusCode::INVALID_ARGUMENT, create([&](auto& r) {
         r.set_map_id("c");
         r.mutable_settings()->mutable_sensor()->set_ln_lambda(1e308);
       }),
       "settings.sensor.ln_lambda must be in (0, 700], got 1e+308"},
      {"prior above 1", StatusCode::INVALID_ARGUMENT, create([&](auto& r) {
         r.set_map_id("d");
         r.mutable_settings()->set_unknown_prior(1.5);
       }),
       "settings.unknown_prior must be in [0, 1], got 1.5"},
      {"empty ID", StatusCode::INVALID_ARGUMENT, update([](auto& r) { r.set_map_id(""); })},
      {"overlong ID", StatusCode::INVALID_ARGUMENT,
       update([](auto& r) { r.set_map_id(std::string(1000, 'a')); })},
      {"path-like ID", StatusCode::INVALID_ARGUMENT, update([](auto& r) { r.set_map_id("../x"); })},
      {"unknown map", StatusCode::NOT_FOUND, update([](auto& r) { r.set_map_id("ghost"); })},
      {"patch outside", StatusCode::INVALID_ARGUMENT,
       update([](auto& r) { r.mutable_patches(0)->set_x(39); })},
      {"patch offset overflow", StatusCode::INVALID_ARGUMENT,
       update([](auto& r) { r.mutable_patches(0)->set_x(0xFFFFFFFFU); })},
      {"patch larger than any map", StatusCode::INVALID_ARGUMENT, update([](auto& r) {
         r.mutable_patches(0)->set_width(0xFFFFFFFFU);
         r.mutable_patches(0)->set_height(0xFFFFFFFFU);
       }),
       "patches[0]: 4294967295 x 4294967295 at (0, 0) does not fit"},
      {"patch value count", StatusCode::INVALID_ARGUMENT,
       update([](auto& r) { r.mutable_patches(0)->set_width(3); })},
      {"patch without values", StatusCode::INVALID_ARGUMENT,
       update([](auto& r) { r.mutable_patches(0)->clear_cells(); })},
      {"wrong version", StatusCode::FAILED_PRECONDITION,
       update([](auto& r) { r.set_expected_version(99); })},
      {"k zero", StatusCode::INVALID_ARGUMENT, viewpoints([](auto& r) { r.set_k(0); })},
      {"k huge", StatusCode::INVALID_ARGUMENT, viewpoints([](auto& r) { r.set_k(1000000); })},
      {"NaN separation", StatusCode::INVALID_ARGUMENT,
       viewpoints([&](auto& r) { r.set_min_separation_m(nan); })},
      {"negative clearance", StatusCode::INVALID_ARGUMENT,
       viewpoints([](auto& r) { r.set_clearance_m(-1); })},
      {"bad fov", StatusCode::INVALID_ARGUMENT,
       viewpoints([](auto& r) { r.mutable_field_of_view()->set_fov(7.0); }),
       "field_of_view.fov must"},
      {"bad pose fov", StatusCode::INVALID_ARGUMENT,
       [&] {
         v1::EvaluatePosesRequest r;
         r.set_map_id("victim");
         r.add_poses()->set_x(1.0);
         r.set_fov(-1.0);
         grpc::ClientContext context;
         v1::EvaluatePosesResponse reply;
         return stub_->EvaluatePoses(&context, r, &reply);
       },
       "fov must be in (0, 2 pi]"},
      {"NaN claim", StatusCode::INVALID_ARGUMENT,
       viewpoints([&](auto& r) { r.add_claimed()->set_x(nan); })},
      {"too many claimed poses", StatusCode::INVALID_ARGUMENT, viewpoints([](auto& r) {
         for (int i = 0; i < 10001; ++i) r.add_claimed()->set_x(1.0);
       })},
      {"side over 65536", StatusCode::INVALID_ARGUMENT, create([&](auto& r) {
         r.set_map_id("long");
         r.mutable_geometry()->set_width(70000);
         r.mutable_geometry()->set_height(1);
         r.clear_cells();
       })},
      {"map cells region outside", StatusCode::INVALID_ARGUMENT,
       [&] {
         v1::GetMapRequest r;
         r.set_map_id("victim");
         r.set_include_cells(true);
         r.mutable_region()->set_x(39);
         r.mutable_region()->set_width(2);
         r.mutable_region()->set_height(1);
         v1::GetMapResponse reply;
         return GetMap(r, &reply);
       }},
      {"region outside", StatusCode::INVALID_ARGUMENT, viewpoints([](auto& r) {
         r.mutable_region()->set_x(30);
         r.mutable_region()->set_width(20);
         r.mutable_region()->set_height(1);
       })},
      {"truncated stream", StatusCode::INVALID_ARGUMENT,
       [&] {
         grpc::ClientContext context;
         v1::StreamUpdatesResponse reply;
         auto writer = stub_->StreamUpdates(&context, &reply);
         writer->Write(PatchUpdate("victim", 0, 0, 1, 1, 0.5F));
         v1::UpdateMapRequest broken = PatchUpdate("victim", 0, 0, 2, 2, 0.5F);
         broken.mutable_patches(0)
             ->mutable_cells()
             ->mutable_occupancy()
             ->mutable_values()
             ->RemoveLast();
         writer->Write(broken);
         writer->WritesDone();
         return writer->Finish();
       }},
      {"surface bad encoding", StatusCode::INVALID_ARGUMENT,
       [&] {
         v1::GetSurfaceRequest r = SurfaceOf("victim");
         r.set_encoding(static_cast<v1::SurfaceEncoding>(77));
         return ReadSurface(*stub_, r).status;
       }},
      {"list page too big", StatusCode::INVALID_ARGUMENT,
       [&] {
         grpc::ClientContext context;
         v1::ListMapsRequest r;
         r.set_page_size(100000);
         v1::ListMapsResponse reply;
         return stub_->ListMaps(&context, r, &reply);
       }},
      {"list bad page token", StatusCode::INVALID_ARGUMENT,
       [&] {
         grpc::ClientContext context;
         v1::ListMapsRequest r;
         r.set_page_token("../victim");
         v1::ListMapsResponse reply;
         return stub_->ListMaps(&context, r, &reply);
       },
       "page_token may only hold"},
      {"empty watch", StatusCode::INVALID_ARGUMENT,
       [&] {
         grpc::ClientContext context;
         auto reader = stub_->Watch(&context, v1::WatchRequest{});
         v1::WatchEvent event;
         while (reader->Read(&event)) {
         }
         return reader->Finish();
       }},
  };
  for (const Case& c : cases) {
    const grpc::Status status = c.call();
    EXPECT_EQ(status.error_code(), c.expected) << c.name << ": " << status.error_message();
    if (c.expected != StatusCode::OK) {
      EXPECT_FALSE(status.error_message().empty()) << c.name;
    }
    if (!c.names_field.empty()) {
      EXPECT_EQ(status.error_message().rfind(c.names_field, 0), 0U)
          << c.name << ": " << status.error_message();
    }
  }
  // Still healthy, and the bystander untouched.
  EXPECT_EQ(Info("bystander").version(), 0U);
  const SurfaceRead after = ReadSurface(*stub_, SurfaceOf("bystander"));
  EXPECT_EQ(after.values, before.values);
  EXPECT_EQ(Info("victim").version(), 1U);  // only the good first update of the stream
}

// GET http://127.0.0.1:port/path, the whole response.
std::string HttpGet(int port, const std::string& path) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(static_cast<std::uint16_t>(port));
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  if (connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof(address)) != 0) {
    close(fd);
    return "";
  }
  const std::string request = "GET " + path + " HTTP/1.0\r\nHost: localhost\r\n\r\n";
  (void)write(fd, request.data(), request.size());
  std::string response;
  char buffer[4096];
  for (ssize_t n = 0; (n = read(fd, buffer, sizeof(buffer))) > 0;) response.append(buffer, n);
  close(fd);
  return response;
}

TEST_F(Server, ServesPrometheusMetrics) {
  options_.metrics_address = "127.0.0.1:0";
  Start();
  ASSERT_GT(server_->metrics_port(), 0);
  ASSERT_TRUE(Create(MapRequest("m", fcmi::testing::RandomMap(20, 20, 1))).ok());
  EXPECT_EQ(Create(MapRequest("m", fcmi::testing::RandomMap(20, 20, 1))).error_code(),
            StatusCode::ALREADY_EXISTS);
  ViewpointWatch watch;  // one call in progress while a sample is taken
  ASSERT_NO_FATAL_FAILURE(watch.Open(*stub_, "m"));
  std::string text;
  for (int i = 0; i < 100; ++i) {  // samples come about once a second
    text = HttpGet(server_->metrics_port(), "/metrics");
    if (text.find("fcmi_calls_in_progress 1") != std::string::npos) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  watch.Close();
  for (const char* line : {"fcmi_requests_total{code=\"0\",method=\"CreateMap\"} 1",
                           "fcmi_requests_total{code=\"6\",method=\"CreateMap\"} 1",
                           "fcmi_request_seconds_count{method=\"CreateMap\"} 2", "fcmi_maps 1",
                           "fcmi_compute_seconds_count", "fcmi_compute_queue_depth",
                           "fcmi_store_bytes", "fcmi_calls_in_progress 1"}) {
    EXPECT_NE(text.find(line), std::string::npos) << line << "\n" << text.substr(0, 2000);
  }
}

// The metrics sampler reads the compute queue: it must stop before the compute thread goes,
// which at a shutdown waits for the part of a pass that does not check for one.
TEST_F(Server, ShutsDownWithMetricsWhileAPassRuns) {
  options_.metrics_address = "127.0.0.1:0";
  Start();
  // Building the ray layouts of this map takes seconds, longer than a sampling period.
  ASSERT_TRUE(Create(MapRequest("big", fcmi::testing::RandomMap(1024, 1024, 3), 3600)).ok());
  // A sample that counts the new map shows the sampler running while the pass does.
  bool sampled = false;
  for (int i = 0; i < 600 && !sampled; ++i) {
    sampled = HttpGet(server_->metrics_port(), "/metrics").find("fcmi_maps 1") != std::string::npos;
    if (!sampled) std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  ASSERT_TRUE(sampled);
  EXPECT_FALSE(Info("big").surface_ready());
  stub_.reset();
  server_.reset();  // crashed here when the sampler outlived the compute thread
}

}  // namespace
}  // namespace fcmi::server
