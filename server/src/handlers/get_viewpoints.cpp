#include "common.hpp"

namespace fcmi::server {

grpc::Status GetViewpoints(ServiceContext& service, grpc::ServerContext& context,
                           const v1::GetViewpointsRequest& request,
                           v1::GetViewpointsResponse* reply) {
  return Guarded([&] {
    ValidateMapId(request.map_id());
    const auto entry = service.registry.Find(request.map_id());
    const ViewpointsQuery query = ToViewpointsQuery(request, entry->config(), service.limits);
    const auto snapshot = AwaitSnapshot(service, *entry, context);
    ComputeViewpoints(service, context, *entry, *snapshot, query, reply);
  });
}

}  // namespace fcmi::server
