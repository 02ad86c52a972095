#include "common.hpp"

#include "call_slots.hpp"
#include "fcmi/field_of_view.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/viewpoints.hpp"

namespace fcmi::server {

namespace {
using grpc::StatusCode;

// Polls a call's end while waiting: short enough that a cancelled call is cleaned up at once.
constexpr std::chrono::milliseconds kPoll{50};

// A progress callback that aborts the computation once its request is cancelled or its map
// deleted: the compute thread is not kept for a result nobody may have.
std::function<void(double)> AbortWhen(const std::atomic<bool>& cancelled, const MapEntry& entry) {
  return [&cancelled, &entry](double) {
    if (cancelled.load()) throw TaskCancelled();
    ThrowIfDeleted(entry);
  };
}

}  // namespace

grpc::Status StatusOfCurrentException() {
  try {
    throw;
  } catch (const RpcError& e) {
    return e.status();
  } catch (const TaskCancelled&) {
    return {StatusCode::CANCELLED, "the request was cancelled"};
  } catch (const std::invalid_argument& e) {
    return {StatusCode::INVALID_ARGUMENT, e.what()};
  } catch (const std::bad_alloc&) {
    return {StatusCode::RESOURCE_EXHAUSTED, "the server ran out of memory"};
  } catch (const std::exception& e) {
    return {StatusCode::INTERNAL, e.what()};
  } catch (...) {
    return {StatusCode::INTERNAL, "an unknown error"};
  }
}

void ThrowIfEnded(grpc::ServerContext& context) {
  if (!Ended(context)) return;
  const bool expired = context.deadline() <= std::chrono::system_clock::now();
  Fail(expired ? StatusCode::DEADLINE_EXCEEDED : StatusCode::CANCELLED,
       expired ? "the deadline passed" : "the call was cancelled");
}

void ThrowIfDeleted(const MapEntry& entry) {
  Require(!entry.deleted(), StatusCode::NOT_FOUND, "map " + entry.id() + " was deleted");
}

void ThrowWhyStreamStopped(const MapEntry& entry, grpc::ServerContext& context,
                           const std::string& cancelled) {
  ThrowIfDeleted(entry);
  ThrowIfEnded(context);
  Fail(StatusCode::CANCELLED, cancelled);
}

void ThrowIfNoSurfaceIsComing(const MapEntry& entry) {
  ThrowIfDeleted(entry);
  const std::string failure = entry.failure();
  Require(failure.empty(), StatusCode::RESOURCE_EXHAUSTED, failure);
}

void ThrowIfStopping(const ServiceContext& service) {
  if (!service.scheduler.stopping()) return;
  const grpc::Status refusal = ShuttingDownStatus();
  throw RpcError(refusal.error_code(), refusal.error_message());
}

namespace {

// Runs a call's job on the compute thread. A job stopped early says why: the server shutting
// down is UNAVAILABLE (worth a retry elsewhere), a passed deadline DEADLINE_EXCEEDED, and
// only the caller's own cancellation CANCELLED.
template <typename R>
R RunForCall(const ServiceContext& service, grpc::ServerContext& context,
             std::function<R(const std::atomic<bool>&)> job) {
  try {
    // Each client's jobs take their turns in a lane of their own: many requests from one
    // client delay its own, not the others' or the maps' refreshes.
    return service.scheduler.Run<R>(
        std::move(job), [&] { return Ended(context); },
        "client " + ClientOf(context, service.access));
  } catch (const TaskCancelled&) {
    ThrowIfStopping(service);
    ThrowIfEnded(context);
    throw;
  }
}

}  // namespace

std::shared_ptr<const MapSnapshot> AwaitSnapshot(const ServiceContext& service, MapEntry& entry,
                                                 grpc::ServerContext& context) {
  while (true) {
    if (auto snapshot = entry.WaitNewer(std::nullopt, kPoll)) return snapshot;
    ThrowIfNoSurfaceIsComing(entry);
    ThrowIfEnded(context);
    ThrowIfStopping(service);
  }
}

void FillInfo(const MapEntry& entry, v1::MapInfo* info) {
  info->set_map_id(entry.id());
  FillGeometry(entry.config().geometry, info->mutable_geometry());
  FillSettings(entry.config(), info->mutable_settings());
  // The snapshot first: the version only grows, so it is then never behind the surface's.
  const auto snapshot = entry.Snapshot();
  info->set_version(entry.version());
  info->set_surface_version(snapshot ? snapshot->version : 0);
  info->set_surface_ready(snapshot != nullptr);
  info->set_created_unix_ms(entry.config().created_unix_ms);
}

SurfaceQuery ToSurfaceQuery(const v1::GetSurfaceRequest& request, const MapConfig& config,
                            const ServerLimits& limits) {
  SurfaceQuery query;
  query.region = ToRegion(request.region(), request.has_region(), config.geometry, "region");
  Require(v1::SurfaceEncoding_IsValid(request.encoding()), StatusCode::INVALID_ARGUMENT,
          "encoding is not a known value");
  query.encoding = request.encoding();
  query.fov =
      ToFieldOfView(request.field_of_view(), request.has_field_of_view(), config, "field_of_view");
  // New maps are held to the side limit, so a row always fits; a map kept from a server with a
  // larger message limit may not, and gRPC's own refusal would say nothing of why.
  const bool headings = query.fov.fov < kFullCircle && !query.fov.heading;
  const std::size_t row_bytes = SurfaceRowBytes(query.region.width, query.encoding, headings);
  const bool uint16_would_fit = query.encoding != v1::SURFACE_ENCODING_UINT16 &&
                                SurfaceRowBytes(query.region.width, v1::SURFACE_ENCODING_UINT16,
                                                headings) <= limits.ChunkPayloadBytes();
  Require(row_bytes <= limits.ChunkPayloadBytes(), StatusCode::RESOURCE_EXHAUSTED,
          "a row of this surface" + std::string(headings ? " with its best headings" : "") +
              " takes " + std::to_string(row_bytes) +
              " bytes, more than a message of this server's --max-message-bytes " +
              std::to_string(limits.max_message_bytes) + " can carry: ask for a narrower region" +
              (uint16_would_fit ? ", or the uint16 encoding" : ""));
  return query;
}

SurfaceResult ComputeSurfaceResult(ServiceContext& service, grpc::ServerContext& context,
                                   MapEntry& entry,
                                   const std::shared_ptr<const MapSnapshot>& snapshot_ptr,
                                   const SurfaceQuery& query) {
  const MapSnapshot& snapshot = *snapshot_ptr;
  const MapConfig& config = entry.config();
  const GridGeometry& geometry = config.geometry;
  SurfaceResult result;
  result.version = snapshot.version;
  result.region = query.region;
  result.map_width = geometry.width;
  const FieldOfViewRequest& fov = query.fov;
  if (fov.fov >= kFullCircle) {
    result.owner = snapshot_ptr;
    result.mi = snapshot.surface.mi;
    return result;
  }
  // A limited field of view is computed for this snapshot on the compute thread.
  struct Computed {
    std::vector<float> mi;
    std::vector<float> headings;
  };
  auto computed = RunForCall<Computed>(service, context, [&](const std::atomic<bool>& cancelled) {
    SurfaceOptions options;
    options.pool = &service.scheduler.pool();
    options.progress = AbortWhen(cancelled, entry);
    Computed out;
    if (fov.heading) {
      const int index =
          NearestHeadingIndex(config.params.beams, GridHeading(geometry, *fov.heading));
      out.mi = ComputeHeadingSurface(snapshot.grid, config.params, fov.fov, index, options).mi;
    } else {
      const BestHeadingSurface best =
          ComputeBestHeading(snapshot.grid, config.params, fov.fov, 1, options);
      out.mi = best.mi;
      out.headings = best.WorldHeadings();
    }
    return out;
  });
  ThrowIfDeleted(entry);  // during the last stretch, after the last progress report
  const auto owned = std::make_shared<const Computed>(std::move(computed));
  result.mi = owned->mi;
  result.best_heading = owned->headings;
  result.owner = owned;
  return result;
}

namespace {

// A conditioned selection scans from every claim and pick, and makes a pass over the map for
// every pick: both are bounded before the request takes the compute thread.
void RequireSelectionWork(const ViewpointsQuery& query, const MapConfig& config,
                          const ServerLimits& limits) {
  const auto picks = static_cast<std::uint64_t>(query.picks.k);
  RequireTraceWork(query.fleet.claimed.size() + picks,
                   FieldOfViewWindow(config.params.beams, query.fleet.fov).count, config.geometry,
                   limits, "claimed poses or picks (k)");
  const std::uint64_t pass = config.geometry.CellCount() * config.params.beams;
  const std::uint64_t most_picks = limits.max_selection_work / pass;
  Require(picks <= most_picks, StatusCode::RESOURCE_EXHAUSTED,
          "k = " + std::to_string(picks) + " conditioned picks of " + std::to_string(pass) +
              " cell-beams each (cells x beams) are over this server's limit of " +
              std::to_string(limits.max_selection_work) + " (--max-selection-work): ask for at " +
              "most " + std::to_string(most_picks) + " picks, or for plain viewpoints");
}

}  // namespace

ViewpointsQuery ToViewpointsQuery(const v1::GetViewpointsRequest& request, const MapConfig& config,
                                  const ServerLimits& limits) {
  ViewpointsQuery query;
  query.picks = ToViewpointQuery(request, config.geometry, limits);
  const FieldOfViewRequest fov =
      ToFieldOfView(request.field_of_view(), request.has_field_of_view(), config, "field_of_view");
  Require(!fov.heading, StatusCode::INVALID_ARGUMENT,
          "field_of_view.heading_rad: viewpoints choose their headings; ask for best_heading");
  query.fleet.claimed = ToClaims(request, limits);
  query.fleet.fov = fov.fov;
  for (std::size_t i = 0; i < query.fleet.claimed.size(); ++i) {
    Require(fov.fov >= kFullCircle || query.fleet.claimed[i].heading.has_value(),
            StatusCode::INVALID_ARGUMENT,
            "claimed[" + std::to_string(i) + "] needs a heading with a limited field of view");
  }
  query.plain = !request.conditioned() && query.fleet.claimed.empty();
  if (!query.plain) RequireSelectionWork(query, config, limits);
  return query;
}

void ComputeViewpoints(ServiceContext& service, grpc::ServerContext& context, MapEntry& entry,
                       const MapSnapshot& snapshot, const ViewpointsQuery& query,
                       v1::GetViewpointsResponse* reply) {
  const MapConfig& config = entry.config();
  FleetOptions fleet = query.fleet;
  fleet.pool = &service.scheduler.pool();
  std::vector<Viewpoint> picks;
  std::uint64_t version = snapshot.version;
  if (query.plain && fleet.fov >= kFullCircle) {
    const auto pass = service.cell_work.Enter(
        [&] {
          ThrowIfEnded(context);
          ThrowIfStopping(service);
          ThrowIfDeleted(entry);
        },
        kPoll);
    picks = TopViewpoints(snapshot.surface, snapshot.grid, query.picks);
  } else {
    using Result = std::pair<std::vector<Viewpoint>, std::uint64_t>;
    std::tie(picks, version) =
        RunForCall<Result>(service, context, [&](const std::atomic<bool>& cancelled) -> Result {
          if (cancelled.load()) throw TaskCancelled();
          ThrowIfDeleted(entry);
          if (query.plain) {
            SurfaceOptions options;
            options.pool = &service.scheduler.pool();
            options.progress = AbortWhen(cancelled, entry);
            const BestHeadingSurface best =
                ComputeBestHeading(snapshot.grid, config.params, fleet.fov, 1, options);
            return {TopViewpoints(best, snapshot.grid, query.picks), snapshot.version};
          }
          fleet.progress = AbortWhen(cancelled, entry);
          // The map state behind the latest snapshot: conditioned picks start from it.
          const MapState* state = entry.StateForCompute();
          const auto current = entry.Snapshot();
          if (state == nullptr || current == nullptr) {
            ThrowIfNoSurfaceIsComing(entry);  // deleted, or its last pass failed
            Fail(StatusCode::UNAVAILABLE, "the map's first surface is not ready");
          }
          return {ConditionedViewpoints(*state, query.picks, fleet), current->version};
        });
    ThrowIfDeleted(entry);
  }
  reply->set_version(version);
  for (const Viewpoint& v : picks) FillViewpoint(v, reply->add_viewpoints());
}

}  // namespace fcmi::server
