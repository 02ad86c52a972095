#pragma once

// What every command that talks to a server shares: the address, the call deadline, JSON
// output, and turning a failed call into one line and an exit status.

#include <grpcpp/grpcpp.h>

#include <CLI/CLI.hpp>
#include <chrono>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>

#include "command.hpp"
#include "fcmi/v1/fcmi.grpc.pb.h"

namespace fcmi::cli {

struct RemoteOptions {
  std::string server = "127.0.0.1:50051";
  double timeout_s = 60.0;
  bool json = false;
  bool tls = false;
  std::string tls_ca;    // PEM CA to trust instead of the system's
  std::string tls_cert;  // PEM client certificate and key, for mutual TLS
  std::string tls_key;
  std::string token;  // bearer token
};

// Adds --server (or FCMI_SERVER), --timeout, --json, the TLS options and --token to a
// subcommand.
void AddRemoteOptions(CLI::App& command, RemoteOptions& options);

// A failed call: its one-line message and the exit status it means.
class RemoteError : public std::runtime_error {
 public:
  RemoteError(const std::string& message, int status)
      : std::runtime_error(message), status_(status) {}
  [[nodiscard]] int status() const { return status_; }

 private:
  int status_;
};

class Remote {
 public:
  explicit Remote(RemoteOptions options);
  [[nodiscard]] v1::Fcmi::Stub& stub() { return *stub_; }
  [[nodiscard]] const std::shared_ptr<grpc::Channel>& channel() const { return channel_; }
  // A context with the deadline set.
  [[nodiscard]] std::unique_ptr<grpc::ClientContext> Context() const;
  // --timeout from now.
  [[nodiscard]] std::chrono::system_clock::time_point Deadline() const;
  // Adds the bearer token, if any, to a context made by hand (one without a deadline).
  void Authorize(grpc::ClientContext& context) const;
  // Waits up to --timeout for a connection; throws the RemoteError of NoConnection without one.
  void WaitForConnection() const;
  // Throws RemoteError unless the status is OK; `what` names the call.
  void Check(const grpc::Status& status, const std::string& what) const;
  // A map's metadata (GetMap without its cells). Throws RemoteError.
  [[nodiscard]] v1::MapInfo MapInfoOf(const std::string& id);
  // The server's release and limits (GetServerInfo), asked once; none from a server that
  // predates the call. Throws RemoteError.
  [[nodiscard]] const std::optional<v1::ServerInfo>& ServerInfo();

 private:
  // "cannot reach the server ...: no connection within T s (--timeout)", exit status 3.
  [[nodiscard]] RemoteError NoConnection() const;

  RemoteOptions options_;
  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Fcmi::Stub> stub_;
  std::optional<std::optional<v1::ServerInfo>> server_info_;  // outer: asked yet
};

// A subcommand that talks to a server: its node in the command line, the connection options
// and, for most, the ID of the map it works on.
class RemoteCommand : public Command {
 public:
  [[nodiscard]] bool selected() const final { return app_->parsed(); }

 protected:
  RemoteCommand(CLI::App& parent, const std::string& name, const std::string& description)
      : app_(parent.add_subcommand(name, description)) {}
  void AddMapId(const std::string& help = "Map ID") {
    app_->add_option("id", id_, help)->required();
  }
  // Called last, so that --help lists them after the command's own options.
  void AddConnectionOptions() { AddRemoteOptions(*app_, remote_); }

  CLI::App* app_;
  RemoteOptions remote_;
  std::string id_;
};

}  // namespace fcmi::cli
