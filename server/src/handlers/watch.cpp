#include "common.hpp"

namespace fcmi::server {

namespace {
constexpr std::chrono::milliseconds kPoll{50};
}  // namespace

// Each round computes the result for the newest snapshot, so a slow reader skips the
// versions it was too slow for: latest wins, nothing queues up.
grpc::Status Watch(ServiceContext& service, grpc::ServerContext& context,
                   const v1::WatchRequest& request, grpc::ServerWriter<v1::WatchEvent>& writer) {
  return Guarded([&] {
    Require(request.result_case() != v1::WatchRequest::RESULT_NOT_SET,
            grpc::StatusCode::INVALID_ARGUMENT, "say what to watch: viewpoints or surface");
    const bool viewpoints = request.result_case() == v1::WatchRequest::kViewpoints;
    const std::string& id = viewpoints ? request.viewpoints().map_id() : request.surface().map_id();
    ValidateMapId(id);
    const auto entry = service.registry.Find(id);
    // Checked once, before the first wait: a malformed request is refused at once.
    std::optional<ViewpointsQuery> viewpoints_query;
    std::optional<SurfaceQuery> surface_query;
    if (viewpoints) {
      viewpoints_query = ToViewpointsQuery(request.viewpoints(), entry->config(), service.limits);
    } else {
      surface_query = ToSurfaceQuery(request.surface(), entry->config(), service.limits);
    }
    const auto registration = entry->OpenStream([&context] { context.TryCancel(); });
    std::optional<std::uint64_t> sent;
    while (!Ended(context)) {
      ThrowIfStopping(service);
      const auto snapshot = entry->WaitNewer(sent, kPoll);
      if (!snapshot) {
        ThrowIfNoSurfaceIsComing(*entry);  // ends as the other calls do
        continue;
      }
      bool ok = true;
      std::uint64_t version = snapshot->version;
      if (viewpoints) {
        v1::WatchEvent event;
        ComputeViewpoints(service, context, *entry, *snapshot, *viewpoints_query,
                          event.mutable_viewpoints());
        // Conditioned picks start from the newest state, which may be newer still.
        version = std::max(version, event.viewpoints().version());
        event.set_version(event.viewpoints().version());
        ok = WriteWatched(service, context, *entry, writer, event);
      } else {
        const SurfaceResult result =
            ComputeSurfaceResult(service, context, *entry, snapshot, *surface_query);
        ok = SendSurfaceChunks(result, surface_query->encoding, service.limits,
                               [&](v1::SurfaceChunk chunk) {
                                 v1::WatchEvent event;
                                 event.set_version(chunk.version());
                                 *event.mutable_surface_chunk() = std::move(chunk);
                                 return WriteWatched(service, context, *entry, writer, event);
                               });
      }
      if (!ok) break;
      sent = version;
    }
    // A watch never ends by itself; say what ended it (and count it so in the metrics).
    ThrowIfStopping(service);
    ThrowWhyStreamStopped(*entry, context, "the watcher stopped reading");
  });
}

}  // namespace fcmi::server
