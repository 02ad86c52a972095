#pragma once

#include <algorithm>
#include <chrono>
#include <cstddef>
#include <cstdint>
#include <string>

namespace fcmi::server {

// Limits on what clients may ask for; every one but stuck_stream_grace and
// first_surface_retry is a flag of fcmi-server.
struct ServerLimits {
  std::size_t max_maps = 64;
  std::uint64_t max_cells_per_map = std::uint64_t{4096} * 4096;
  std::uint64_t max_total_cells = std::uint64_t{64} << 20;
  std::uint32_t max_beams = 3600;
  std::uint64_t max_patch_cells = std::uint64_t{4096} * 4096;
  // Patches in one update: each costs far more to decode, queue and store than its cells,
  // and a message full of 1 x 1 patches would take gigabytes.
  std::uint32_t max_patches_per_update = 4096;
  std::size_t max_message_bytes = std::size_t{64} << 20;
  std::uint32_t max_viewpoints = 1000;
  std::size_t max_poses = 10000;
  // Most cell steps one evaluation request may trace: poses x beams in view x (width + height),
  // the longest a ray can be. Exact evaluation runs on the call's own thread, outside the
  // compute pool, so one request must not take a core for hours.
  std::uint64_t max_pose_work = std::uint64_t{1} << 32;
  // Most cell-beams one conditioned viewpoint request may sweep: each pick is a pass over the
  // map (k x cells x beams), on the compute thread that every map shares.
  std::uint64_t max_selection_work = std::uint64_t{1} << 38;
  // How long one write of a streaming call may wait for its client to read before the call is
  // cancelled.
  std::chrono::milliseconds stalled_write_timeout{60000};
  // fcmi.v1 calls in progress, in all and from one client (ClientOf): each holds a server thread,
  // and a stream holds it while it stays open.
  std::uint32_t max_calls = 1024;
  std::uint32_t max_calls_per_client = 256;
  // A map's ray layouts are kept between passes up to this size, else built for each pass.
  std::uint64_t max_kept_layout_bytes = std::uint64_t{256} << 20;
  // How long a streaming call of a deleted map may stay open before it is cancelled.
  std::chrono::milliseconds stuck_stream_grace{10000};
  // How long a map whose surface could not be computed (memory ran short, say) waits before it
  // tries again by itself; each failure in a row doubles the wait, up to kLongestSurfaceRetry.
  std::chrono::milliseconds first_surface_retry{1000};
  static constexpr std::chrono::milliseconds kLongestSurfaceRetry{60000};

  // Room in a reply for the fields beside its bulk values (cells or surface rows).
  static constexpr std::size_t kReplyOverheadBytes = 4096;
  // A surface goes out in messages of whole rows, at most 1 MiB and within the message limit.
  [[nodiscard]] std::size_t ChunkPayloadBytes() const {
    return std::min(std::size_t{1} << 20, max_message_bytes) - kReplyOverheadBytes;
  }
  // The longest side a map may have: one row of floats and best headings (8 bytes a cell)
  // must fit in a chunk.
  [[nodiscard]] std::uint32_t MaxSide() const {
    return static_cast<std::uint32_t>(std::min<std::size_t>(65536, ChunkPayloadBytes() / 8));
  }
};

// The smallest --max-message-bytes: room for a chunk's overhead and a useful row.
inline constexpr std::size_t kMinMessageBytes = 64 * 1024;

struct ServerOptions {
  std::string listen_address = "127.0.0.1:50051";
  std::string data_dir = "fcmi-data";
  bool in_memory = false;         // no store: maps live only as long as the process
  bool drop_damaged_log = false;  // see StoreOptions
  int worker_threads = 0;         // compute threads; 0 means DefaultThreadCount()
  // The server pings every connection this often, and drops a peer that has not answered
  // within the timeout: a robot that vanished (out of range, powered off) ends its streams.
  std::chrono::milliseconds keepalive_time{60000};
  std::chrono::milliseconds keepalive_timeout{20000};
  std::string metrics_address;  // host:port for Prometheus metrics; empty for none
  // host:port of a plaintext listener that serves only grpc.health.v1 (probes that cannot
  // speak TLS or send tokens); empty for none.
  std::string health_address;
  // TLS: the server's certificate chain and key (PEM files); with a client CA, clients must
  // present certificates it signed (mutual TLS).
  std::string tls_cert;
  std::string tls_key;
  std::string tls_client_ca;
  // Bearer tokens (see AccessPolicy); empty: no authentication.
  std::string tokens_file;
  ServerLimits limits;
};

}  // namespace fcmi::server
