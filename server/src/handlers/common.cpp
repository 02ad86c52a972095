#include "common.hpp"

#include "fcmi/field_of_view.hpp"
#include "fcmi/oracle.hpp"
#include "fcmi/viewpoints.hpp"

namespace fcmi::server {

namespace {
using grpc::StatusCode;

// Polls a call's end while waiting: short enough that a cancelled call is cleaned up at once.
constexpr std::chrono::milliseconds kPoll{50};

void ThrowIfEnded(grpc::ServerContext& context) {
  if (!Ended(context)) return;
  const bool expired = context.deadline() <= std::chrono::system_clock::now();
  Fail(expired ? StatusCode::DEADLINE_EXCEEDED : StatusCode::CANCELLED,
       expired ? "the deadline passed" : "the call was cancelled");
}

// A progress callback that aborts the computation once its request is cancelled or its map
// deleted: the compute thread is not kept for a result nobody may have.
std::function<void(double)> AbortWhen(const std::atomic<bool>& cancelled, const MapEntry& entry) {
  return [&cancelled, &entry](double) {
    if (cancelled.load()) throw TaskCancelled();
    ThrowIfDeleted(entry);
  };
}

}  // namespace

void ThrowIfDeleted(const MapEntry& entry) {
  Require(!entry.deleted(), StatusCode::NOT_FOUND, "map " + entry.id() + " was deleted");
}

void ThrowIfNoSurfaceIsComing(const MapEntry& entry) {
  ThrowIfDeleted(entry);
  const std::string failure = entry.failure();
  Require(failure.empty(), StatusCode::RESOURCE_EXHAUSTED, failure);
}

std::vector<float> Crop(std::span<const float> full, int width, const CellRect& r) {
  std::vector<float> out;
  out.reserve(static_cast<std::size_t>(r.width) * r.height);
  for (int y = r.y; y < r.y + r.height; ++y) {
    const auto row = full.begin() + static_cast<std::ptrdiff_t>(y) * width;
    out.insert(out.end(), row + r.x, row + r.x + r.width);
  }
  return out;
}

void ThrowIfStopping(const ServiceContext& service) {
  if (!service.scheduler.stopping()) return;
  const grpc::Status refusal = ShuttingDownStatus();
  throw RpcError(refusal.error_code(), refusal.error_message());
}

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
  info->set_version(entry.version());
  const auto snapshot = entry.Snapshot();
  info->set_surface_version(snapshot ? snapshot->version : 0);
  info->set_surface_ready(snapshot != nullptr);
  info->set_created_unix_ms(entry.config().created_unix_ms);
}

SurfaceResult ComputeSurfaceResult(ServiceContext& service, grpc::ServerContext& context,
                                   MapEntry& entry, const MapSnapshot& snapshot,
                                   const v1::GetSurfaceRequest& request) {
  const MapConfig& config = entry.config();
  const GridGeometry& geometry = config.geometry;
  SurfaceResult result;
  result.version = snapshot.version;
  result.region = ToRegion(request.region(), request.has_region(), geometry, "region");
  Require(v1::SurfaceEncoding_IsValid(request.encoding()), StatusCode::INVALID_ARGUMENT,
          "encoding is not a known value");
  const FieldOfViewRequest fov =
      ToFieldOfView(request.field_of_view(), request.has_field_of_view(), config, "field_of_view");
  if (fov.fov >= kFullCircle) {
    result.mi = Crop(snapshot.surface.mi, geometry.width, result.region);
    return result;
  }
  // A limited field of view is computed for this snapshot on the compute thread.
  struct Computed {
    std::vector<float> mi;
    std::vector<float> headings;
  };
  const auto computed = service.scheduler.Run<Computed>(
      [&](const std::atomic<bool>& cancelled) {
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
      },
      [&] { return Ended(context); });
  ThrowIfDeleted(entry);  // during the last stretch, after the last progress report
  result.mi = Crop(computed.mi, geometry.width, result.region);
  if (!computed.headings.empty()) {
    result.best_heading = Crop(computed.headings, geometry.width, result.region);
  }
  return result;
}

void ComputeViewpoints(ServiceContext& service, grpc::ServerContext& context, MapEntry& entry,
                       const MapSnapshot& snapshot, const v1::GetViewpointsRequest& request,
                       v1::GetViewpointsResponse* reply) {
  const MapConfig& config = entry.config();
  const ViewpointQuery query = ToViewpointQuery(request, config.geometry, service.limits);
  const FieldOfViewRequest fov =
      ToFieldOfView(request.field_of_view(), request.has_field_of_view(), config, "field_of_view");
  Require(!fov.heading, StatusCode::INVALID_ARGUMENT,
          "field_of_view.heading_rad: viewpoints choose their headings; ask for best_heading");
  FleetOptions fleet;
  fleet.claimed = ToClaims(request, service.limits);
  fleet.fov = fov.fov;
  fleet.pool = &service.scheduler.pool();
  const bool plain = !request.conditioned() && fleet.claimed.empty();
  std::vector<Viewpoint> picks;
  std::uint64_t version = snapshot.version;
  if (plain && fov.fov >= kFullCircle) {
    picks = TopViewpoints(snapshot.surface, snapshot.grid, query);
  } else {
    using Result = std::pair<std::vector<Viewpoint>, std::uint64_t>;
    std::tie(picks, version) = service.scheduler.Run<Result>(
        [&](const std::atomic<bool>& cancelled) -> Result {
          if (cancelled.load()) throw TaskCancelled();
          ThrowIfDeleted(entry);
          if (plain) {
            SurfaceOptions options;
            options.pool = &service.scheduler.pool();
            options.progress = AbortWhen(cancelled, entry);
            const BestHeadingSurface best =
                ComputeBestHeading(snapshot.grid, config.params, fov.fov, 1, options);
            return {TopViewpoints(best, snapshot.grid, query), snapshot.version};
          }
          fleet.progress = AbortWhen(cancelled, entry);
          // The map state behind the latest snapshot: conditioned picks start from it.
          const MapState* state = entry.StateForCompute();
          const auto current = entry.Snapshot();
          Require(state != nullptr && current != nullptr, StatusCode::UNAVAILABLE,
                  "the map's first surface is not ready");
          return {ConditionedViewpoints(*state, query, fleet), current->version};
        },
        [&] { return Ended(context); });
    ThrowIfDeleted(entry);
  }
  reply->set_version(version);
  for (const Viewpoint& v : picks) FillViewpoint(v, reply->add_viewpoints());
}

}  // namespace fcmi::server
