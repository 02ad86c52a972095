#pragma once

#include <chrono>

#include "fcmi/v1/fcmi.grpc.pb.h"
#include "handlers/handlers.hpp"
#include "metrics.hpp"

namespace fcmi::server {

// The fcmi.v1.Fcmi service: each method forwards to its handler, timed for the metrics.
class FcmiService final : public v1::Fcmi::Service {
 public:
  FcmiService(ServiceContext context, Metrics* metrics) : context_(context), metrics_(metrics) {}

  grpc::Status CreateMap(grpc::ServerContext* /*unused*/, const v1::CreateMapRequest* request,
                         v1::MapInfo* reply) override {
    return Timed("CreateMap", [&] { return server::CreateMap(context_, *request, reply); });
  }
  grpc::Status GetMap(grpc::ServerContext* /*unused*/, const v1::GetMapRequest* request,
                      v1::GetMapResponse* reply) override {
    return Timed("GetMap", [&] { return server::GetMap(context_, *request, reply); });
  }
  grpc::Status ListMaps(grpc::ServerContext* /*unused*/, const v1::ListMapsRequest* request,
                        v1::ListMapsResponse* reply) override {
    return Timed("ListMaps", [&] { return server::ListMaps(context_, *request, reply); });
  }
  grpc::Status DeleteMap(grpc::ServerContext* /*unused*/, const v1::DeleteMapRequest* request,
                         v1::DeleteMapResponse* /*reply*/) override {
    return Timed("DeleteMap", [&] { return server::DeleteMap(context_, *request); });
  }
  grpc::Status UpdateMap(grpc::ServerContext* /*unused*/, const v1::UpdateMapRequest* request,
                         v1::UpdateMapResponse* reply) override {
    return Timed("UpdateMap", [&] { return server::UpdateMap(context_, *request, reply); });
  }
  grpc::Status StreamUpdates(grpc::ServerContext* context,
                             grpc::ServerReader<v1::UpdateMapRequest>* reader,
                             v1::StreamUpdatesResponse* reply) override {
    return Timed("StreamUpdates",
                 [&] { return server::StreamUpdates(context_, *context, *reader, reply); });
  }
  grpc::Status GetSurface(grpc::ServerContext* context, const v1::GetSurfaceRequest* request,
                          grpc::ServerWriter<v1::SurfaceChunk>* writer) override {
    return Timed("GetSurface",
                 [&] { return server::GetSurface(context_, *context, *request, *writer); });
  }
  grpc::Status GetViewpoints(grpc::ServerContext* context, const v1::GetViewpointsRequest* request,
                             v1::GetViewpointsResponse* reply) override {
    return Timed("GetViewpoints",
                 [&] { return server::GetViewpoints(context_, *context, *request, reply); });
  }
  grpc::Status EvaluatePoses(grpc::ServerContext* context, const v1::EvaluatePosesRequest* request,
                             v1::EvaluatePosesResponse* reply) override {
    return Timed("EvaluatePoses",
                 [&] { return server::EvaluatePoses(context_, *context, *request, reply); });
  }
  grpc::Status Watch(grpc::ServerContext* context, const v1::WatchRequest* request,
                     grpc::ServerWriter<v1::WatchEvent>* writer) override {
    return Timed("Watch", [&] { return server::Watch(context_, *context, *request, *writer); });
  }

 private:
  template <typename Call>
  grpc::Status Timed(const char* method, Call&& call) {
    const auto start = std::chrono::steady_clock::now();
    grpc::Status status = call();
    if (metrics_ != nullptr) {
      metrics_->ObserveRpc(
          method, status.error_code(),
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    }
    return status;
  }

  ServiceContext context_;
  Metrics* metrics_;
};

}  // namespace fcmi::server
