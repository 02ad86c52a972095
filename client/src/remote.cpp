#include "remote.hpp"

#include <chrono>
#include <fstream>
#include <iterator>
#include <sstream>
#include <utility>

#include "validators.hpp"

namespace fcmi::cli {

void AddRemoteOptions(CLI::App& command, RemoteOptions& options) {
  command.add_option("--server", options.server, "Server address host:port")
      ->envname("FCMI_SERVER")
      ->capture_default_str();
  // At most a year: a deadline further out would overflow the clock and lie in the past.
  command.add_option("--timeout", options.timeout_s, "Seconds to wait for the server")
      ->check(OpenClosedRange(0.0, 365.0 * 24 * 3600))
      ->capture_default_str();
  command.add_flag("--json", options.json, "Print the result as JSON");
  command.add_flag("--tls", options.tls, "Connect with TLS")->envname("FCMI_TLS");
  command.add_option("--tls-ca", options.tls_ca, "PEM CA that signed the server (implies --tls)")
      ->envname("FCMI_TLS_CA");
  // Not FCMI_TLS_CERT and FCMI_TLS_KEY: those are the server's own, and a client run beside
  // the server (a container's health check, say) would present the server's key pair.
  command.add_option("--tls-cert", options.tls_cert, "PEM client certificate, for mutual TLS")
      ->envname("FCMI_TLS_CLIENT_CERT");
  command.add_option("--tls-key", options.tls_key, "PEM key of --tls-cert")
      ->envname("FCMI_TLS_CLIENT_KEY");
  // gRPC aborts the process on a header value it cannot send; refuse such a token up front.
  command.add_option("--token", options.token, "Bearer token for a server that needs one")
      ->envname("FCMI_TOKEN")
      ->check(CLI::Validator(
          [](const std::string& token) -> std::string {
            for (const char c : token) {
              if (c < 0x21 || c > 0x7E) {
                return "the token may hold only visible ASCII characters (a line end or space "
                       "copied from a file?)";
              }
            }
            return "";
          },
          "TOKEN"));
}

namespace {
std::string ReadPem(const std::string& path) {
  std::ifstream file(path);
  if (!file) throw std::runtime_error("cannot read " + path);
  return {std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>()};
}

std::shared_ptr<grpc::ChannelCredentials> Credentials(const RemoteOptions& o) {
  if (!o.tls_key.empty() && o.tls_cert.empty()) {
    throw UsageError("--tls-key is the key of --tls-cert: give the certificate too");
  }
  if (!o.tls && o.tls_ca.empty() && o.tls_cert.empty()) return grpc::InsecureChannelCredentials();
  grpc::SslCredentialsOptions ssl;
  if (!o.tls_ca.empty()) ssl.pem_root_certs = ReadPem(o.tls_ca);
  if (!o.tls_cert.empty()) {
    ssl.pem_cert_chain = ReadPem(o.tls_cert);
    ssl.pem_private_key = ReadPem(o.tls_key.empty() ? o.tls_cert : o.tls_key);
  }
  return grpc::SslCredentials(ssl);
}
}  // namespace

Remote::Remote(RemoteOptions options) : options_(std::move(options)) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  args.SetMaxSendMessageSize(64 << 20);
  channel_ = grpc::CreateCustomChannel(options_.server, Credentials(options_), args);
  stub_ = v1::Fcmi::NewStub(channel_);
}

std::unique_ptr<grpc::ClientContext> Remote::Context() const {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(std::chrono::system_clock::now() +
                        std::chrono::milliseconds(static_cast<long>(options_.timeout_s * 1000)));
  if (!options_.token.empty()) context->AddMetadata("authorization", "Bearer " + options_.token);
  return context;
}

void Remote::Check(const grpc::Status& status, const std::string& what) const {
  if (status.ok()) return;
  const grpc::StatusCode code = status.error_code();
  // A host that drops packets keeps the call waiting for a connection until its deadline, so a
  // short --timeout ends it as DEADLINE_EXCEEDED; with no connection it is the same failure.
  const bool connected = channel_->GetState(false) == GRPC_CHANNEL_READY;
  if (code == grpc::StatusCode::UNAVAILABLE && !connected) {
    throw RemoteError(
        "cannot reach the server at " + options_.server + " (" + status.error_message() + ")",
        kUnreachable);
  }
  if (code == grpc::StatusCode::DEADLINE_EXCEEDED && !connected) {
    std::ostringstream timeout;
    timeout << options_.timeout_s;
    throw RemoteError("cannot reach the server at " + options_.server + ": no connection within " +
                          timeout.str() + " s (--timeout)",
                      kUnreachable);
  }
  throw RemoteError(what + ": " + status.error_message(), kFailed);
}

v1::MapInfo Remote::MapInfoOf(const std::string& id) {
  v1::GetMapRequest request;
  request.set_map_id(id);
  v1::GetMapResponse reply;
  auto context = Context();
  Check(stub().GetMap(context.get(), request, &reply), "get " + id);
  return reply.info();
}

}  // namespace fcmi::cli
