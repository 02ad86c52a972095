#pragma once

// Helpers the handlers share.

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <memory>
#include <span>
#include <vector>

#include "convert.hpp"
#include "handlers.hpp"
#include "map_registry.hpp"

namespace fcmi::server {

// The status a handler's exception ends its call with (call it from a catch block): RpcError
// as given, a cancelled task CANCELLED, std::invalid_argument INVALID_ARGUMENT, want of memory
// RESOURCE_EXHAUSTED, anything else INTERNAL.
grpc::Status StatusOfCurrentException();

// Runs body and turns what it throws into a status, as above.
template <typename Body>
grpc::Status Guarded(Body&& body) {
  try {
    body();
    return grpc::Status::OK;
  } catch (...) {
    return StatusOfCurrentException();
  }
}

// Throws RpcError DEADLINE_EXCEEDED or CANCELLED once the call has ended.
void ThrowIfEnded(grpc::ServerContext& context);
// Throws RpcError NOT_FOUND once the entry's map has been deleted.
void ThrowIfDeleted(const MapEntry& entry);
// Also RESOURCE_EXHAUSTED with its reason when the current version's surface could not be
// computed: no newer surface comes until an update or a retry (after memory ran short) tries
// again.
void ThrowIfNoSurfaceIsComing(const MapEntry& entry);

// The entry's first snapshot, waiting while the first surface is computed. Throws RpcError
// CANCELLED or DEADLINE_EXCEEDED when the call ends first, NOT_FOUND when the map goes.
std::shared_ptr<const MapSnapshot> AwaitSnapshot(const ServiceContext& service, MapEntry& entry,
                                                 grpc::ServerContext& context);
// Throws UNAVAILABLE once the server is shutting down: long waits end then, not at the end of
// the grace period.
void ThrowIfStopping(const ServiceContext& service);

// Fills MapInfo from an entry.
void FillInfo(const MapEntry& entry, v1::MapInfo* info);

// Whether the call has ended (cancelled, deadline passed or client gone).
inline bool Ended(grpc::ServerContext& context) { return context.IsCancelled(); }

// One message of a stream: none once the call has ended or its map is deleted (throws
// NOT_FOUND), and a write that waits too long for the client cancels the call. False when the
// message was not sent.
template <typename Message>
bool WriteWatched(ServiceContext& service, grpc::ServerContext& context, const MapEntry& entry,
                  grpc::ServerWriter<Message>& writer, const Message& message) {
  ThrowIfDeleted(entry);
  if (Ended(context)) return false;
  const auto watched = service.stalled_writes.Watch(context);
  return writer.Write(message);
}

// Why a stream stopped sending: its map was deleted (NOT_FOUND; its stuck streams are
// cancelled), its deadline passed, or it was cancelled.
[[noreturn]] void ThrowWhyStreamStopped(const MapEntry& entry, grpc::ServerContext& context,
                                        const std::string& cancelled);

// The surface a request asks for, for one snapshot: whole-map arrays, of which the region is
// sent. A 360 degree surface is the snapshot's own, not a copy (a stream per client of a large
// map would otherwise hold a copy each); `owner` keeps the arrays alive.
struct SurfaceResult {
  std::uint64_t version = 0;
  CellRect region;
  int map_width = 0;
  std::shared_ptr<const void> owner;
  std::span<const float> mi;            // the whole map, row-major
  std::span<const float> best_heading;  // the same; empty unless best-heading
  // Row y of the region, of `values` (mi or best_heading).
  [[nodiscard]] std::span<const float> RegionRow(std::span<const float> values, int y) const {
    return values.subspan(
        static_cast<std::size_t>(region.y + y) * static_cast<std::size_t>(map_width) +
            static_cast<std::size_t>(region.x),
        static_cast<std::size_t>(region.width));
  }
};
// The bytes one row of a surface takes in a chunk.
inline std::size_t SurfaceRowBytes(int width, v1::SurfaceEncoding encoding, bool headings) {
  return static_cast<std::size_t>(width) *
         ((encoding == v1::SURFACE_ENCODING_UINT16 ? 2 : 4) + (headings ? 4 : 0));
}

// A surface request checked against its map, before any wait for the map's surface: a
// malformed request is refused at once, not after the first pass.
struct SurfaceQuery {
  CellRect region;
  v1::SurfaceEncoding encoding = v1::SURFACE_ENCODING_FLOAT32;
  FieldOfViewRequest fov;
};
[[nodiscard]] SurfaceQuery ToSurfaceQuery(const v1::GetSurfaceRequest& request,
                                          const MapConfig& config, const ServerLimits& limits);
SurfaceResult ComputeSurfaceResult(ServiceContext& service, grpc::ServerContext& context,
                                   MapEntry& entry,
                                   const std::shared_ptr<const MapSnapshot>& snapshot,
                                   const SurfaceQuery& query);
// Sends a result as chunks of at most 1 MiB; false if the stream broke.
template <typename Send>
bool SendSurfaceChunks(const SurfaceResult& result, v1::SurfaceEncoding encoding,
                       const ServerLimits& limits, Send&& send);

// A viewpoints request checked against its map, as SurfaceQuery.
struct ViewpointsQuery {
  ViewpointQuery picks;
  FleetOptions fleet;  // claimed poses and field of view; pool and progress unset
  bool plain = true;   // neither conditioned nor with claimed poses
};
[[nodiscard]] ViewpointsQuery ToViewpointsQuery(const v1::GetViewpointsRequest& request,
                                                const MapConfig& config,
                                                const ServerLimits& limits);
void ComputeViewpoints(ServiceContext& service, grpc::ServerContext& context, MapEntry& entry,
                       const MapSnapshot& snapshot, const ViewpointsQuery& query,
                       v1::GetViewpointsResponse* reply);

}  // namespace fcmi::server

#include "surface_chunks.inl"
