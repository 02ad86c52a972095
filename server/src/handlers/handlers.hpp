#pragma once

// One function per RPC, each small: validate, call the registry or the compute thread,
// reply. FcmiService forwards to them.

#include <grpcpp/grpcpp.h>

#include <functional>
#include <string>

#include "access.hpp"
#include "cell_work_gate.hpp"
#include "compute_scheduler.hpp"
#include "fcmi/v1/fcmi.grpc.pb.h"
#include "map_registry.hpp"
#include "server_options.hpp"
#include "stalled_writes.hpp"

namespace fcmi::server {

// The state every handler shares.
struct ServiceContext {
  MapRegistry& registry;
  ComputeScheduler& scheduler;
  ServerLimits limits;
  StalledWriteCanceller& stalled_writes;
  CellWorkGate& cell_work;
  const AccessPolicy& access;  // to tell clients apart (ClientOf)
};

grpc::Status CreateMap(ServiceContext& service, const v1::CreateMapRequest& request,
                       v1::MapInfo* reply);
grpc::Status GetMap(ServiceContext& service, const v1::GetMapRequest& request,
                    v1::GetMapResponse* reply);
// Pages through the maps `visible` admits (all when it is empty), so that a page and its
// token name none of the others.
grpc::Status ListMaps(ServiceContext& service, const v1::ListMapsRequest& request,
                      v1::ListMapsResponse* reply,
                      const std::function<bool(const std::string&)>& visible = {});
grpc::Status DeleteMap(ServiceContext& service, const v1::DeleteMapRequest& request);
grpc::Status UpdateMap(ServiceContext& service, const v1::UpdateMapRequest& request,
                       v1::UpdateMapResponse* reply);
// What calls get, and long waits end with, once the server is shutting down.
inline grpc::Status ShuttingDownStatus() {
  return {grpc::StatusCode::UNAVAILABLE, "the server is shutting down; retry once it is back"};
}

// `authorize` is asked about each message's map before it is applied.
grpc::Status StreamUpdates(ServiceContext& service, grpc::ServerContext& context,
                           grpc::ServerReader<v1::UpdateMapRequest>& reader,
                           v1::StreamUpdatesResponse* reply,
                           const std::function<grpc::Status(const std::string&)>& authorize);
grpc::Status GetSurface(ServiceContext& service, grpc::ServerContext& context,
                        const v1::GetSurfaceRequest& request,
                        grpc::ServerWriter<v1::SurfaceChunk>& writer);
grpc::Status GetViewpoints(ServiceContext& service, grpc::ServerContext& context,
                           const v1::GetViewpointsRequest& request,
                           v1::GetViewpointsResponse* reply);
grpc::Status EvaluatePoses(ServiceContext& service, grpc::ServerContext& context,
                           const v1::EvaluatePosesRequest& request,
                           v1::EvaluatePosesResponse* reply);
grpc::Status Watch(ServiceContext& service, grpc::ServerContext& context,
                   const v1::WatchRequest& request, grpc::ServerWriter<v1::WatchEvent>& writer);
grpc::Status GetServerInfo(ServiceContext& service, v1::ServerInfo* reply);

}  // namespace fcmi::server
