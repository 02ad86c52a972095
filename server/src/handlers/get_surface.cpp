#include "common.hpp"

namespace fcmi::server {

grpc::Status GetSurface(ServiceContext& service, grpc::ServerContext& context,
                        const v1::GetSurfaceRequest& request,
                        grpc::ServerWriter<v1::SurfaceChunk>& writer) {
  return Guarded([&] {
    ValidateMapId(request.map_id());
    const auto entry = service.registry.Find(request.map_id());
    const auto snapshot = AwaitSnapshot(service, *entry, context);
    const SurfaceResult result = ComputeSurfaceResult(service, context, *entry, *snapshot, request);
    const bool sent = SendSurfaceChunks(
        result, request.encoding(), service.limits,
        [&](const v1::SurfaceChunk& chunk) { return !Ended(context) && writer.Write(chunk); });
    Require(sent, grpc::StatusCode::CANCELLED, "the call ended while the surface was sent");
  });
}

}  // namespace fcmi::server
