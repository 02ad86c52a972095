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
    const SurfaceResult result = ComputeSurfaceResult(service, context, *entry, snapshot, query);
    const bool sent = SendSurfaceChunks(
        result, query.encoding, service.limits, [&](const v1::SurfaceChunk& chunk) {
          return WriteWatched(service, context, *entry, writer, chunk);
        });
    if (!sent) ThrowWhyStreamStopped(*entry, context, "the call ended while the surface was sent");
  });
}

}  // namespace fcmi::server
