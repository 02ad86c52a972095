#include "remote.hpp"

#include <chrono>

namespace fcmi::cli {

void AddRemoteOptions(CLI::App& command, RemoteOptions& options) {
  command.add_option("--server", options.server, "Server address host:port")
      ->envname("FCMI_SERVER")
      ->capture_default_str();
  command.add_option("--timeout", options.timeout_s, "Seconds to wait for the server")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  command.add_flag("--json", options.json, "Print the result as JSON");
}

Remote::Remote(const RemoteOptions& options) : options_(options) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  args.SetMaxSendMessageSize(64 << 20);
  channel_ = grpc::CreateCustomChannel(options_.server, grpc::InsecureChannelCredentials(), args);
  stub_ = v1::Fcmi::NewStub(channel_);
}

std::unique_ptr<grpc::ClientContext> Remote::Context() const {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() +
                        std::chrono::milliseconds(static_cast<long>(options_.timeout_s * 1000)));
  return context;
}

void Remote::Check(const grpc::Status& status, const std::string& what) const {
  if (status.ok()) return;
  const grpc::StatusCode code = status.error_code();
  if (code == grpc::StatusCode::UNAVAILABLE && channel_->GetState(false) != GRPC_CHANNEL_READY) {
    throw RemoteError(
        "cannot reach the server at " + options_.server + " (" + status.error_message() + ")",
        kUnreachable);
  }
  throw RemoteError(what + ": " + status.error_message(), kFailed);
}

}  // namespace fcmi::cli
