#include "fcmi_server.hpp"

#include <grpcpp/ext/proto_server_reflection_plugin.h>
#include <grpcpp/health_check_service_interface.h>
#include <grpcpp/impl/server_builder_option.h>
#include <grpcpp/impl/server_builder_plugin.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <memory>
#include <stdexcept>
#include <thread>
#include <utility>
#include <vector>

#include "access.hpp"
#include "call_slots.hpp"
#include "cell_work_gate.hpp"
#include "compute_scheduler.hpp"
#include "fcmi/thread_pool.hpp"
#include "fcmi_service.hpp"
#include "map_registry.hpp"
#include "metrics.hpp"
#include "stalled_writes.hpp"
#include "store.hpp"
#include "tls_files.hpp"

namespace fcmi::server {

namespace {

// Server reflection is a process-wide plugin, so every server built after it gets it; this
// option takes it off one. Reflection answers from every descriptor linked into the process,
// so on the health-only listener it would describe the whole fcmi.v1 API.
class WithoutReflection : public grpc::ServerBuilderOption {
 public:
  void UpdateArguments(grpc::ChannelArguments* /*args*/) override {}
  void UpdatePlugins(std::vector<std::unique_ptr<grpc::ServerBuilderPlugin>>* plugins) override {
    std::erase_if(*plugins, [](const std::unique_ptr<grpc::ServerBuilderPlugin>& plugin) {
      return plugin->name() == "proto_server_reflection";
    });
  }
};

}  // namespace

FcmiServer::FcmiServer(ServerOptions options) : options_(std::move(options)) {
  try {
    Open();
  } catch (...) {
    // The listeners go first: calls already let in would use the parts stopped below (the
    // health listener can fail after the main one serves). Restored maps may be computing:
    // their tasks must not outlive the registry.
    StopListeners();
    StopParts();
    throw;
  }
}

void FcmiServer::Open() {
  // Bad TLS files are named before a long load of the store, not after it.
  const std::shared_ptr<grpc::ServerCredentials> credentials = Credentials();
  if (!options_.in_memory) store_ = Store::Open(options_.data_dir, {options_.drop_damaged_log});
  if (store_ && store_->read_only()) {
    spdlog::warn("store {} cannot be written: serving its maps for reading, refusing every change",
                 store_->path());
  }
  scheduler_ = std::make_unique<ComputeScheduler>(options_.worker_threads);
  registry_ = std::make_unique<MapRegistry>(options_.limits, *scheduler_, store_.get());
  if (store_) {
    store_->LoadAll([&](const std::string& id, const MapConfig& config, OccupancyGrid grid,
                        std::uint64_t version, std::uint64_t snapshot_version) {
      registry_->Restore(id, config, std::move(grid), version, snapshot_version);
      ++restored_;
    });
  }
  call_slots_ =
      std::make_unique<CallSlots>(options_.limits.max_calls, options_.limits.max_calls_per_client);
  if (!options_.metrics_address.empty()) StartMetrics();
  policy_ = std::make_unique<AccessPolicy>(
      options_.tokens_file.empty() ? AccessPolicy() : AccessPolicy::Load(options_.tokens_file));
  stalled_writes_ = std::make_unique<StalledWriteCanceller>(options_.limits.stalled_write_timeout);
  // One plain viewpoint pick at a time per core (at least two): each holds a few bytes per cell.
  cell_work_ = std::make_unique<CellWorkGate>(std::max(2, DefaultThreadCount()));
  service_ = std::make_unique<FcmiService>(ServiceContext{*registry_, *scheduler_, options_.limits,
                                                          *stalled_writes_, *cell_work_, *policy_},
                                           *call_slots_, metrics_.get(), policy_.get());
  grpc::EnableDefaultHealthCheckService(true);
  grpc::reflection::InitProtoReflectionServerBuilderPlugin();
  grpc::ServerBuilder builder;
  // gRPC shares ports by default (SO_REUSEPORT): a second server on the same address would
  // start and take half the connections instead of failing.
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  // A peer that vanished without closing (a robot out of range, a dropped link) is found within
  // the keepalive time and timeout (80 s by default), and its watch streams end, instead of
  // waiting for TCP to notice.
  // The pings go on however long a watch stays quiet (gRPC would stop after two without data,
  // and space them five minutes apart), and on connections with no call open.
  const int keepalive_ms = static_cast<int>(options_.keepalive_time.count());
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIME_MS, keepalive_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_TIMEOUT_MS,
                             static_cast<int>(options_.keepalive_timeout.count()));
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MAX_PINGS_WITHOUT_DATA, 0);
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_SENT_PING_INTERVAL_WITHOUT_DATA_MS, keepalive_ms);
  builder.AddChannelArgument(GRPC_ARG_KEEPALIVE_PERMIT_WITHOUT_CALLS, 1);
  // Clients may ping as often as every 10 s to keep their own connections alive.
  builder.AddChannelArgument(GRPC_ARG_HTTP2_MIN_RECV_PING_INTERVAL_WITHOUT_DATA_MS, 10000);
  builder.AddListeningPort(options_.listen_address, credentials, &port_);
  builder.SetMaxReceiveMessageSize(static_cast<int>(options_.limits.max_message_bytes));
  builder.SetMaxSendMessageSize(static_cast<int>(options_.limits.max_message_bytes));
  builder.RegisterService(service_.get());
  server_ = builder.BuildAndStart();
  if (!server_ || port_ == 0) {
    // gRPC says only that the port could not be added. The TLS files were checked before.
    throw std::runtime_error("cannot listen on " + options_.listen_address +
                             ": is the address in use, or not one of this host's?" +
                             (options_.tls_cert.empty()
                                  ? std::string()
                                  : " Or gRPC could not load the TLS certificate " +
                                        options_.tls_cert + " with its key " + options_.tls_key));
  }
  if (!options_.health_address.empty()) StartHealthListener();
  const bool loopback = options_.listen_address.rfind("127.", 0) == 0 ||
                        options_.listen_address.rfind("localhost:", 0) == 0 ||
                        options_.listen_address.rfind("[::1]:", 0) == 0;
  if (!loopback && (options_.tls_cert.empty() || !policy_->enabled())) {
    spdlog::warn(
        "*** fcmi-server listens on {} {} {}: anyone who can reach it can read and change every "
        "map. Use --tls-cert/--tls-key and --tokens. ***",
        options_.listen_address, options_.tls_cert.empty() ? "without TLS" : "with TLS",
        policy_->enabled() ? "with tokens" : "without tokens");
  }
  spdlog::info("fcmi-server listening on {} (port {}), {} maps restored, store {}",
               options_.listen_address, port_, restored_,
               store_ ? options_.data_dir : std::string("in memory"));
}

// A second server without the fcmi.v1 service: gRPC gives it a health service of its own,
// which follows the main one's (serving until the shutdown begins). It tells nothing of the
// maps, so it needs neither TLS nor a token, and probes that offer neither can use it.
void FcmiServer::StartHealthListener() {
  grpc::ServerBuilder builder;
  builder.AddChannelArgument(GRPC_ARG_ALLOW_REUSEPORT, 0);
  builder.SetOption(std::make_unique<WithoutReflection>());
  health_fallback_ = std::make_unique<grpc::CallbackGenericService>();
  builder.RegisterCallbackGenericService(health_fallback_.get());
  builder.AddListeningPort(options_.health_address, grpc::InsecureServerCredentials(),
                           &health_port_);
  health_server_ = builder.BuildAndStart();
  if (!health_server_ || health_port_ == 0) {
    throw std::runtime_error("cannot listen on " + options_.health_address +
                             " for health checks: is the address in use, or not one of this "
                             "host's?");
  }
  spdlog::info("health checks (plaintext, grpc.health.v1 only) on {} (port {})",
               options_.health_address, health_port_);
}

void FcmiServer::StartMetrics() {
  const std::string dir = options_.data_dir;
  const bool stored = store_ != nullptr;
  auto sample = [this, dir, stored] {
    MetricSamples s;
    s.maps = static_cast<double>(registry_->size());
    s.queue_depth = static_cast<double>(scheduler_->queued());
    s.calls = static_cast<double>(call_slots_->in_progress());
    if (stored) {
      std::error_code error;
      for (const char* name : {"/fcmi.sqlite3", "/fcmi.sqlite3-wal"}) {
        const auto size = std::filesystem::file_size(dir + name, error);
        if (!error) s.bytes_stored += static_cast<double>(size);
      }
    }
    return s;
  };
  try {
    metrics_ = std::make_unique<Metrics>(options_.metrics_address, sample);
  } catch (const std::exception& e) {
    // civetweb's own words ("null context when constructing CivetServer") rarely say why, so
    // the likely cause follows them; they are kept, since the cause may be another.
    throw std::runtime_error("cannot serve metrics on " + options_.metrics_address +
                             " (--metrics): " + e.what() + "; for example, the port is in use");
  }
  Metrics* metrics = metrics_.get();
  scheduler_->SetObserver([metrics](double seconds) { metrics->ObserveCompute(seconds); });
  spdlog::info("metrics on {} (port {})", options_.metrics_address, metrics_->port());
}

namespace {
std::string ReadPem(const std::string& path, const char* what) {
  std::ifstream file(path);
  if (!file) throw std::runtime_error(std::string("cannot read the ") + what + " " + path);
  return {std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>()};
}
}  // namespace

std::shared_ptr<grpc::ServerCredentials> FcmiServer::Credentials() const {
  if (options_.tls_cert.empty() && options_.tls_key.empty()) {
    if (!options_.tls_client_ca.empty()) {
      throw std::runtime_error("--tls-client-ca needs --tls-cert and --tls-key");
    }
    return grpc::InsecureServerCredentials();
  }
  if (options_.tls_cert.empty() || options_.tls_key.empty()) {
    throw std::runtime_error("TLS needs both --tls-cert and --tls-key");
  }
  TlsFiles files{options_.tls_cert,      ReadPem(options_.tls_cert, "TLS certificate"),
                 options_.tls_key,       ReadPem(options_.tls_key, "TLS key"),
                 options_.tls_client_ca, ""};
  if (!files.client_ca_path.empty()) {
    files.client_ca_pem = ReadPem(files.client_ca_path, "client CA");
  }
  for (const std::string& warning : CheckTlsFiles(files)) spdlog::warn("{}", warning);
  grpc::SslServerCredentialsOptions ssl;
  ssl.pem_key_cert_pairs.push_back({files.key_pem, files.cert_pem});
  if (!files.client_ca_path.empty()) {
    ssl.pem_root_certs = files.client_ca_pem;
    ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
  }
  return grpc::SslServerCredentials(ssl);
}

int FcmiServer::metrics_port() const { return metrics_ ? metrics_->port() : 0; }

int FcmiServer::active_calls() const { return service_ ? service_->active_calls() : 0; }

FcmiServer::~FcmiServer() {
  Shutdown();
  StopParts();
}

void FcmiServer::StopParts() {
  // The sampler reads the scheduler and the registry, and the compute thread reports to the
  // metrics until it ends. So sampling stops first, then the compute thread (whose tasks refer
  // to the registry), then the metrics.
  if (metrics_) metrics_->StopSampling();
  // The registry's timer queues retries on the scheduler.
  if (registry_) registry_->StopTimer();
  scheduler_.reset();
  metrics_.reset();
}

void FcmiServer::Shutdown(std::chrono::milliseconds grace) {
  if (shut_down_) return;
  shut_down_ = true;
  // Computation stops first: calls waiting on it or on a surface end as unavailable,
  // new calls are refused, and probes see NOT_SERVING. The rest get until the deadline.
  scheduler_->Stop();
  for (grpc::Server* server : {server_.get(), health_server_.get()}) {
    if (server == nullptr) continue;
    if (grpc::HealthCheckServiceInterface* health = server->GetHealthCheckService()) {
      health->Shutdown();
    }
  }
  const auto deadline = std::chrono::steady_clock::now() + grace;
  while (service_->active_calls() > 0 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  StopListeners();
  spdlog::info("fcmi-server stopped");
}

void FcmiServer::StopListeners() {
  // At once: connected but idle clients would otherwise hold a listener until the deadline.
  for (grpc::Server* server : {server_.get(), health_server_.get()}) {
    if (server == nullptr) continue;
    server->Shutdown(std::chrono::system_clock::now());
    server->Wait();
  }
}

void FcmiServer::Wait() { server_->Wait(); }

}  // namespace fcmi::server
