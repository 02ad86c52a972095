// Request validation of every RPC: the fuzz bytes are parsed as each request message and fed
// to the conversions and to the unary handlers of an in-memory server without a network.
// Anything may be refused; nothing may crash.
#include <memory>

#include "compute_scheduler.hpp"
#include "convert.hpp"
#include "handlers.hpp"
#include "map_registry.hpp"

namespace {

using namespace fcmi::server;  // NOLINT(google-build-using-namespace)
namespace v1 = fcmi::v1;

struct Harness {
  Harness()
      : scheduler(1),
        registry(Limits(), scheduler, nullptr),
        stalled_writes(Limits().stalled_write_timeout),
        context{registry, scheduler, Limits(), stalled_writes, cell_work, access} {
    v1::CreateMapRequest create;
    create.set_map_id("fuzz");
    create.mutable_geometry()->set_width(16);
    create.mutable_geometry()->set_height(12);
    create.mutable_geometry()->set_resolution(0.1);
    create.mutable_settings()->mutable_sensor()->set_beams(8);
    v1::MapInfo info;
    (void)CreateMap(context, create, &info);
  }
  static ServerLimits Limits() {
    ServerLimits l;
    l.max_maps = 4;
    l.max_cells_per_map = 4096;
    l.max_total_cells = 16384;
    l.max_beams = 64;
    l.max_patch_cells = 4096;
    return l;
  }
  ComputeScheduler scheduler;
  MapRegistry registry;
  StalledWriteCanceller stalled_writes;
  CellWorkGate cell_work{1};
  AccessPolicy access;
  ServiceContext context;
};

template <typename Message>
bool Parse(const std::uint8_t* data, std::size_t size, Message& message) {
  return message.ParseFromArray(data, static_cast<int>(size));
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  static Harness harness;
  ServiceContext& c = harness.context;
  const MapConfig config = [] {
    MapConfig m;
    m.geometry = {16, 12, 0.1, {}};
    return m;
  }();
  if (v1::CreateMapRequest r; Parse(data, size, r)) {
    try {
      (void)ToConfig(r, c.limits);
    } catch (const RpcError&) {
    }
    // Keep the map count bounded: created maps are deleted again.
    v1::MapInfo info;
    if (CreateMap(c, r, &info).ok()) {
      v1::DeleteMapRequest del;
      del.set_map_id(info.map_id());
      (void)DeleteMap(c, del);
    }
  }
  if (v1::UpdateMapRequest r; Parse(data, size, r)) {
    r.set_map_id("fuzz");
    v1::UpdateMapResponse reply;
    (void)UpdateMap(c, r, &reply);
  }
  if (v1::GetMapRequest r; Parse(data, size, r)) {
    v1::GetMapResponse reply;
    (void)GetMap(c, r, &reply);
  }
  if (v1::ListMapsRequest r; Parse(data, size, r)) {
    v1::ListMapsResponse reply;
    (void)ListMaps(c, r, &reply);
  }
  if (v1::GetViewpointsRequest r; Parse(data, size, r)) {
    try {
      (void)ToViewpointQuery(r, config.geometry, c.limits);
      (void)ToClaims(r, c.limits);
      (void)ToFieldOfView(r.field_of_view(), r.has_field_of_view(), config, "field_of_view");
    } catch (const RpcError&) {
    }
  }
  if (v1::GetSurfaceRequest r; Parse(data, size, r)) {
    try {
      (void)ToRegion(r.region(), r.has_region(), config.geometry, "region");
      (void)ToFieldOfView(r.field_of_view(), r.has_field_of_view(), config, "field_of_view");
    } catch (const RpcError&) {
    }
  }
  return 0;
}
