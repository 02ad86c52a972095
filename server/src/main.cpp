// fcmi-server: the fcmi.v1 gRPC service.
#include <spdlog/spdlog.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <thread>

#include "fcmi/support/number_options.hpp"
#include "fcmi_server.hpp"

namespace {

volatile std::sig_atomic_t stop_requested = 0;

void RequestStop(int /*signal*/) { stop_requested = 1; }

// host:port with a port in 0..65535 (a larger one would wrap onto another), or for gRPC also
// unix:PATH.
CLI::Validator HostPort(bool unix_socket_allowed) {
  return {[unix_socket_allowed](std::string& address) -> std::string {
            if (address.empty() || (unix_socket_allowed && address.rfind("unix:", 0) == 0))
              return "";
            const std::size_t colon = address.rfind(':');
            const std::string port = colon == std::string::npos ? "" : address.substr(colon + 1);
            const bool digits = !port.empty() && port.size() <= 5 &&
                                port.find_first_not_of("0123456789") == std::string::npos;
            if (colon == 0 || !digits || std::stoi(port) > 65535) {
              return "'" + address + "' is not host:port with a port in 0..65535";
            }
            return "";
          },
          "HOST:PORT"};
}

// A duration flag given in seconds, within [min_s, max_s].
void AddSecondsOption(CLI::App& app, const std::string& name, const std::string& env,
                      std::chrono::milliseconds& target, const std::string& help, double min_s,
                      double max_s) {
  const auto default_s = static_cast<double>(target.count()) / 1000.0;
  app.add_option_function<double>(
         name,
         [&target](double seconds) {
           target = std::chrono::milliseconds(std::llround(seconds * 1000));
         },
         help + " (default " + CLI::detail::to_string(default_s) + ")")
      ->envname(env)
      ->check(fcmi::support::ClosedRange(min_s, max_s));
}

void AddOptions(CLI::App& app, fcmi::server::ServerOptions& o, std::string& log_level) {
  app.add_option("--listen", o.listen_address, "Address to serve gRPC on")
      ->envname("FCMI_LISTEN")
      ->check(HostPort(true))
      ->capture_default_str();
  app.add_option("--data-dir", o.data_dir, "Directory of the durable store")
      ->envname("FCMI_DATA_DIR")
      ->capture_default_str();
  app.add_flag("--in-memory", o.in_memory, "Keep maps in memory only, without a store")
      ->envname("FCMI_IN_MEMORY");
  app.add_flag("--drop-damaged-log", o.drop_damaged_log,
               "Start even if the store's write-ahead log is damaged: drop the updates after "
               "the damage, keeping the damaged log as fcmi.sqlite3-wal.damaged-<unix ms>")
      ->envname("FCMI_DROP_DAMAGED_LOG");
  app.add_option("--metrics", o.metrics_address,
                 "host:port to serve Prometheus metrics on (/metrics); empty for none")
      ->envname("FCMI_METRICS")
      ->check(HostPort(false));
  app.add_option("--health-listen", o.health_address,
                 "host:port of a plaintext listener serving only gRPC health checks (for probes "
                 "that cannot use TLS or tokens); empty for none")
      ->envname("FCMI_HEALTH_LISTEN")
      ->check(HostPort(false));
  app.add_option("--tls-cert", o.tls_cert, "PEM certificate chain: serve TLS")
      ->envname("FCMI_TLS_CERT");
  app.add_option("--tls-key", o.tls_key, "PEM private key of --tls-cert")->envname("FCMI_TLS_KEY");
  app.add_option("--tls-client-ca", o.tls_client_ca,
                 "PEM CA: require client certificates it signed (mutual TLS)")
      ->envname("FCMI_TLS_CLIENT_CA");
  app.add_option("--tokens", o.tokens_file,
                 "Tokens file: lines '<token> read|write [map-ID prefix ...]'; calls then need "
                 "'authorization: Bearer <token>'")
      ->envname("FCMI_TOKENS");
  app.add_option("--threads", o.worker_threads,
                 "Compute threads; 0 uses every CPU this process may use")
      ->envname("FCMI_THREADS")
      ->check(fcmi::support::ClosedRange(0, 4096))
      ->capture_default_str();
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error or off")
      ->envname("FCMI_LOG_LEVEL")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
  auto& l = o.limits;
  app.add_option("--max-maps", l.max_maps, "Most maps the server holds")
      ->envname("FCMI_MAX_MAPS")
      ->check(fcmi::support::AtLeast(1))
      ->capture_default_str();
  app.add_option("--max-cells-per-map", l.max_cells_per_map, "Most cells in one map")
      ->envname("FCMI_MAX_CELLS_PER_MAP")
      ->check(fcmi::support::AtLeast(1))
      ->capture_default_str();
  app.add_option("--max-total-cells", l.max_total_cells, "Most cells over all maps")
      ->envname("FCMI_MAX_TOTAL_CELLS")
      ->check(fcmi::support::AtLeast(1))
      ->capture_default_str();
  app.add_option("--max-beams", l.max_beams, "Most beams a map's sensor may have")
      ->envname("FCMI_MAX_BEAMS")
      ->check(fcmi::support::AtLeast(1))
      ->capture_default_str();
  app.add_option("--max-patch-cells", l.max_patch_cells, "Most cells in one patch or cell list")
      ->envname("FCMI_MAX_PATCH_CELLS")
      ->check(fcmi::support::AtLeast(1))
      ->capture_default_str();
  app.add_option("--max-message-bytes", l.max_message_bytes, "Largest gRPC message accepted")
      ->envname("FCMI_MAX_MESSAGE_BYTES")
      ->check(fcmi::support::ClosedRange(static_cast<double>(fcmi::server::kMinMessageBytes),
                                         static_cast<double>(std::size_t{1} << 30)))
      ->capture_default_str();
  app.add_option("--max-patches-per-update", l.max_patches_per_update, "Most patches in one update")
      ->envname("FCMI_MAX_PATCHES_PER_UPDATE")
      ->check(fcmi::support::AtLeast(1))
      ->capture_default_str();
  app.add_option("--max-viewpoints", l.max_viewpoints, "Largest k of a viewpoint request")
      ->envname("FCMI_MAX_VIEWPOINTS")
      ->check(fcmi::support::AtLeast(1))
      ->capture_default_str();
  app.add_option("--max-poses", l.max_poses, "Most poses in one evaluation request")
      ->envname("FCMI_MAX_POSES")
      ->check(fcmi::support::AtLeast(1))
      ->capture_default_str();
  app.add_option("--max-pose-work", l.max_pose_work,
                 "Most cell steps one evaluation request may trace (poses x beams in view x "
                 "(width + height))")
      ->envname("FCMI_MAX_POSE_WORK")
      ->check(fcmi::support::AtLeast(1))
      ->capture_default_str();
  AddSecondsOption(app, "--stalled-write-timeout", "FCMI_STALLED_WRITE_TIMEOUT",
                   l.stalled_write_timeout,
                   "Seconds a streaming call may wait for its client to read one message before "
                   "it is cancelled",
                   0.1, 86400.0);
  AddSecondsOption(app, "--keepalive-time", "FCMI_KEEPALIVE_TIME", o.keepalive_time,
                   "Seconds between the pings the server sends on every connection", 10.0, 86400.0);
  AddSecondsOption(app, "--keepalive-timeout", "FCMI_KEEPALIVE_TIMEOUT", o.keepalive_timeout,
                   "Seconds a peer may take to answer a ping before its connection and its "
                   "streams are dropped",
                   5.0, 86400.0);
  app.add_option("--max-calls", l.max_calls,
                 "Most fcmi.v1 calls in progress at once; each open stream counts")
      ->envname("FCMI_MAX_CALLS")
      ->check(fcmi::support::AtLeast(1))
      ->capture_default_str();
  app.add_option(
         "--max-calls-per-client", l.max_calls_per_client,
         "Most fcmi.v1 calls in progress from one client: its address, and with --tokens also its "
         "token")
      ->envname("FCMI_MAX_CALLS_PER_CLIENT")
      ->check(fcmi::support::AtLeast(1))
      ->capture_default_str();
  app.add_option("--max-kept-layout-bytes", l.max_kept_layout_bytes,
                 "Most bytes of ray layouts a map keeps between incremental passes (about beams x "
                 "2 x the longer side x 48); a map that needs more builds them for each pass")
      ->envname("FCMI_MAX_KEPT_LAYOUT_BYTES")
      ->capture_default_str();
  app.add_option("--max-selection-work", l.max_selection_work,
                 "Most cell-beams one conditioned viewpoint request may sweep (k x cells x "
                 "beams)")
      ->envname("FCMI_MAX_SELECTION_WORK")
      ->check(fcmi::support::AtLeast(1))
      ->capture_default_str();
}

int Run(int argc, char** argv) {
  CLI::App app{"fcmi-server: mutual-information surfaces and viewpoints over gRPC (fcmi.v1).",
               "fcmi-server"};
  fcmi::server::ServerOptions options;
  std::string log_level = "info";
  AddOptions(app, options, log_level);
  app.set_version_flag("--version", FCMI_VERSION);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  spdlog::set_level(spdlog::level::from_str(log_level));
  std::signal(SIGTERM, RequestStop);
  std::signal(SIGINT, RequestStop);
  // A file-size limit then fails the write, refused like a full disk, instead of killing us.
  std::signal(SIGXFSZ, SIG_IGN);
  try {
    fcmi::server::FcmiServer server(options);
    while (stop_requested == 0) std::this_thread::sleep_for(std::chrono::milliseconds(50));
    spdlog::info("shutting down");
    server.Shutdown();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fcmi-server: error: %s\n", e.what());
    return 1;
  }
  return 0;
}

}  // namespace

// Nothing may escape main: an uncaught exception would abort without a word.
int main(int argc, char** argv) {
  try {
    return Run(argc, argv);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "fcmi-server: error: %s\n", e.what());
  } catch (...) {
    std::fprintf(stderr, "fcmi-server: error: unknown failure\n");
  }
  return 1;
}
