#pragma once

#include <atomic>
#include <chrono>
#include <functional>

#include "access.hpp"
#include "call_slots.hpp"
#include "fcmi/v1/fcmi.grpc.pb.h"
#include "handlers/handlers.hpp"
#include "metrics.hpp"

namespace fcmi::server {

// The fcmi.v1.Fcmi service: each method checks the caller's token, forwards to its handler,
// and is timed for the metrics.
class FcmiService final : public v1::Fcmi::Service {
 public:
  FcmiService(ServiceContext context, CallSlots& slots, Metrics* metrics,
              const AccessPolicy* policy)
      : context_(context), slots_(slots), metrics_(metrics), policy_(policy) {}

  grpc::Status CreateMap(grpc::ServerContext* context, const v1::CreateMapRequest* request,
                         v1::MapInfo* reply) override {
    return Call("CreateMap", *context, Access::kCreate, request->map_id(),
                [&] { return server::CreateMap(context_, *request, reply); });
  }
  grpc::Status GetMap(grpc::ServerContext* context, const v1::GetMapRequest* request,
                      v1::GetMapResponse* reply) override {
    return Call("GetMap", *context, Access::kRead, request->map_id(),
                [&] { return server::GetMap(context_, *request, reply); });
  }
  grpc::Status ListMaps(grpc::ServerContext* context, const v1::ListMapsRequest* request,
                        v1::ListMapsResponse* reply) override {
    return Call("ListMaps", *context, Access::kRead, "", [&] {
      // A token scoped to prefixes sees only its own maps, in its pages and in their tokens.
      const TokenGrant* grant = nullptr;
      const grpc::Status allowed = policy_->Check(*context, Access::kRead, "", &grant);
      if (!allowed.ok()) return allowed;
      if (grant == nullptr) return server::ListMaps(context_, *request, reply);
      return server::ListMaps(context_, *request, reply,
                              [grant](const std::string& id) { return grant->Covers(id); });
    });
  }
  grpc::Status DeleteMap(grpc::ServerContext* context, const v1::DeleteMapRequest* request,
                         v1::DeleteMapResponse* /*reply*/) override {
    return Call("DeleteMap", *context, Access::kWrite, request->map_id(),
                [&] { return server::DeleteMap(context_, *request); });
  }
  grpc::Status UpdateMap(grpc::ServerContext* context, const v1::UpdateMapRequest* request,
                         v1::UpdateMapResponse* reply) override {
    return Call("UpdateMap", *context, Access::kWrite, request->map_id(),
                [&] { return server::UpdateMap(context_, *request, reply); });
  }
  grpc::Status StreamUpdates(grpc::ServerContext* context,
                             grpc::ServerReader<v1::UpdateMapRequest>* reader,
                             v1::StreamUpdatesResponse* reply) override {
    // Every message names its map: each is checked as it arrives.
    const std::function<grpc::Status(const std::string&)> authorize =
        [&](const std::string& map_id) { return policy_->Check(*context, Access::kWrite, map_id); };
    return Call("StreamUpdates", *context, Access::kWrite, "", [&] {
      return server::StreamUpdates(context_, *context, *reader, reply, authorize);
    });
  }
  grpc::Status GetSurface(grpc::ServerContext* context, const v1::GetSurfaceRequest* request,
                          grpc::ServerWriter<v1::SurfaceChunk>* writer) override {
    return Call("GetSurface", *context, Access::kRead, request->map_id(),
                [&] { return server::GetSurface(context_, *context, *request, *writer); });
  }
  grpc::Status GetViewpoints(grpc::ServerContext* context, const v1::GetViewpointsRequest* request,
                             v1::GetViewpointsResponse* reply) override {
    return Call("GetViewpoints", *context, Access::kRead, request->map_id(),
                [&] { return server::GetViewpoints(context_, *context, *request, reply); });
  }
  grpc::Status EvaluatePoses(grpc::ServerContext* context, const v1::EvaluatePosesRequest* request,
                             v1::EvaluatePosesResponse* reply) override {
    return Call("EvaluatePoses", *context, Access::kRead, request->map_id(),
                [&] { return server::EvaluatePoses(context_, *context, *request, reply); });
  }
  grpc::Status Watch(grpc::ServerContext* context, const v1::WatchRequest* request,
                     grpc::ServerWriter<v1::WatchEvent>* writer) override {
    const std::string& map_id =
        request->has_viewpoints() ? request->viewpoints().map_id() : request->surface().map_id();
    return Call("Watch", *context, Access::kRead, map_id,
                [&] { return server::Watch(context_, *context, *request, *writer); });
  }

  grpc::Status GetServerInfo(grpc::ServerContext* context,
                             const v1::GetServerInfoRequest* /*request*/,
                             v1::ServerInfo* reply) override {
    return Call("GetServerInfo", *context, Access::kRead, "",
                [&] { return server::GetServerInfo(context_, reply); });
  }

  // Calls of this service that have not yet returned.
  [[nodiscard]] int active_calls() const { return active_calls_.load(); }

 private:
  // Counts the call while it runs, so that a shutdown knows when the last one has ended.
  class ActiveCall {
   public:
    explicit ActiveCall(std::atomic<int>& count) : count_(count) { ++count_; }
    ~ActiveCall() { --count_; }
    ActiveCall(const ActiveCall&) = delete;
    ActiveCall& operator=(const ActiveCall&) = delete;

   private:
    std::atomic<int>& count_;
  };

  template <typename Handler>
  grpc::Status Call(const char* method, const grpc::ServerContext& context, Access access,
                    const std::string& map_id, Handler&& handler) {
    const ActiveCall active(active_calls_);
    const auto start = std::chrono::steady_clock::now();
    grpc::Status status = policy_->Check(context, access, map_id);
    if (status.ok() && context_.scheduler.stopping()) status = ShuttingDownStatus();
    const std::optional<CallSlots::Slot> slot =
        status.ok() ? slots_.TryTake(ClientOf(context, *policy_), status) : std::nullopt;
    if (slot) status = handler();
    if (metrics_ != nullptr) {
      metrics_->ObserveRpc(
          method, status.error_code(),
          std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    }
    return status;
  }

  ServiceContext context_;
  CallSlots& slots_;
  std::atomic<int> active_calls_{0};
  Metrics* metrics_;
  const AccessPolicy* policy_;
};

}  // namespace fcmi::server
