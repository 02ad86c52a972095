#include "common.hpp"

namespace fcmi::server {

grpc::Status GetSurface(ServiceContext& service, grpc::ServerContext& context,
                        const v1::GetSurfaceRequest& request,
                        grpc::ServerWriter<v1::SurfaceChunk>& writer) {
  return Guarded([&] {
    ValidateMapId(request.map_id());
    const auto entry = service.registry.Find(request.map_id());
    const SurfaceQuery query = ToSurfaceQuery(request, entry->config(), service.limits);
    const auto registration = entry->OpenStream([&context] { context.TryCancel(); });
    const auto snapshot = AwaitSnapshot(service, *entry, context);
    const SurfaceResult result = ComputeSurfaceResult(service, context, *entry, *snapshot, query);
    const bool sent = SendSurfaceChunks(
        result, query.encoding, service.limits, [&](const v1::SurfaceChunk& chunk) {
          ThrowIfDeleted(*entry);
          if (Ended(context)) return false;
          const auto watched = service.stalled_writes.Watch(context);
          return writer.Write(chunk);
        });
    if (sent) return;
    // Why the sending stopped: a deletion (its stuck streams are cancelled), the deadline, or
    // the caller.
    ThrowIfDeleted(*entry);
    ThrowIfEnded(context);
    Fail(grpc::StatusCode::CANCELLED, "the call ended while the surface was sent");
  });
}

}  // namespace fcmi::server
