#pragma once

#include "fcmi/v1/fcmi.grpc.pb.h"
#include "handlers/handlers.hpp"

namespace fcmi::server {

// The fcmi.v1.Fcmi service: each method forwards to its handler.
class FcmiService final : public v1::Fcmi::Service {
 public:
  explicit FcmiService(ServiceContext context) : context_(context) {}

  grpc::Status CreateMap(grpc::ServerContext* /*unused*/, const v1::CreateMapRequest* request,
                         v1::MapInfo* reply) override {
    return server::CreateMap(context_, *request, reply);
  }
  grpc::Status GetMap(grpc::ServerContext* /*unused*/, const v1::GetMapRequest* request,
                      v1::GetMapResponse* reply) override {
    return server::GetMap(context_, *request, reply);
  }
  grpc::Status ListMaps(grpc::ServerContext* /*unused*/, const v1::ListMapsRequest* request,
                        v1::ListMapsResponse* reply) override {
    return server::ListMaps(context_, *request, reply);
  }
  grpc::Status DeleteMap(grpc::ServerContext* /*unused*/, const v1::DeleteMapRequest* request,
                         v1::DeleteMapResponse* /*reply*/) override {
    return server::DeleteMap(context_, *request);
  }
  grpc::Status UpdateMap(grpc::ServerContext* /*unused*/, const v1::UpdateMapRequest* request,
                         v1::UpdateMapResponse* reply) override {
    return server::UpdateMap(context_, *request, reply);
  }
  grpc::Status StreamUpdates(grpc::ServerContext* context,
                             grpc::ServerReader<v1::UpdateMapRequest>* reader,
                             v1::StreamUpdatesResponse* reply) override {
    return server::StreamUpdates(context_, *context, *reader, reply);
  }
  grpc::Status GetSurface(grpc::ServerContext* context, const v1::GetSurfaceRequest* request,
                          grpc::ServerWriter<v1::SurfaceChunk>* writer) override {
    return server::GetSurface(context_, *context, *request, *writer);
  }
  grpc::Status GetViewpoints(grpc::ServerContext* context, const v1::GetViewpointsRequest* request,
                             v1::GetViewpointsResponse* reply) override {
    return server::GetViewpoints(context_, *context, *request, reply);
  }
  grpc::Status EvaluatePoses(grpc::ServerContext* context, const v1::EvaluatePosesRequest* request,
                             v1::EvaluatePosesResponse* reply) override {
    return server::EvaluatePoses(context_, *context, *request, reply);
  }
  grpc::Status Watch(grpc::ServerContext* context, const v1::WatchRequest* request,
                     grpc::ServerWriter<v1::WatchEvent>* writer) override {
    return server::Watch(context_, *context, *request, *writer);
  }

 private:
  ServiceContext context_;
};

}  // namespace fcmi::server
