#pragma once

#include <grpcpp/generic/async_generic_service.h>
#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>

#include "server_options.hpp"

namespace fcmi::server {

class ComputeScheduler;
class CallSlots;
class CellWorkGate;
class FcmiService;
class StalledWriteCanceller;
class Metrics;
class AccessPolicy;
class MapRegistry;
class Store;

// The whole server: store, registry, compute thread, and the gRPC server with the fcmi.v1
// service, grpc.health.v1 health checking and server reflection. Used by fcmi-server and by
// in-process tests.
class FcmiServer {
 public:
  // Opens the store, restores its maps, and starts listening. Throws std::runtime_error when
  // the store cannot be opened or the address cannot be bound.
  explicit FcmiServer(ServerOptions options);
  ~FcmiServer();
  FcmiServer(const FcmiServer&) = delete;
  FcmiServer& operator=(const FcmiServer&) = delete;

  // The port actually bound (useful with port 0).
  [[nodiscard]] int port() const { return port_; }
  [[nodiscard]] std::size_t restored_maps() const { return restored_; }
  // The health-only port, or 0 without one.
  [[nodiscard]] int health_port() const { return health_port_; }
  // The metrics port, or 0 without metrics.
  [[nodiscard]] int metrics_port() const;
  // fcmi.v1 calls in their handlers now: lets a caller see that a call has reached the server.
  [[nodiscard]] int active_calls() const;
  // Stops accepting calls, ends the ones in flight within `grace`, and flushes the store.
  void Shutdown(std::chrono::milliseconds grace = std::chrono::seconds(5));
  void Wait();

 private:
  void Open();
  void StartMetrics();
  // Stops the listeners (main, then health) that were started, cancelling what still runs.
  void StopListeners();
  void StartHealthListener();
  // Stops the threads that read the other parts, in an order that keeps what each reads.
  void StopParts();
  [[nodiscard]] std::shared_ptr<grpc::ServerCredentials> Credentials() const;

  ServerOptions options_;
  std::unique_ptr<Store> store_;
  std::unique_ptr<ComputeScheduler> scheduler_;
  std::unique_ptr<MapRegistry> registry_;
  std::unique_ptr<Metrics> metrics_;
  std::unique_ptr<AccessPolicy> policy_;
  std::unique_ptr<StalledWriteCanceller> stalled_writes_;  // outlives every call
  std::unique_ptr<CallSlots> call_slots_;                  // likewise
  std::unique_ptr<CellWorkGate> cell_work_;                // likewise
  std::unique_ptr<FcmiService> service_;
  std::unique_ptr<grpc::Server> server_;
  // Answers the health-only listener's other methods as unimplemented; gRPC needs a service
  // of its own there to poll for calls (the health service has none).
  std::unique_ptr<grpc::CallbackGenericService> health_fallback_;
  std::unique_ptr<grpc::Server> health_server_;
  int port_ = 0;
  int health_port_ = 0;
  std::size_t restored_ = 0;
  bool shut_down_ = false;
};

}  // namespace fcmi::server
