#include "remote.hpp"

#include <sys/stat.h>

#include <cerrno>
#include <chrono>
#include <cstring>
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

// A PEM file's text. An empty or unreadable one must be refused: gRPC takes "" as "the system's
// roots", so a wrong --tls-ca path would quietly trust every public CA.
std::string ReadPem(const char* option, const std::string& path) {
  auto refuse = [&](const std::string& why) -> std::runtime_error {
    return std::runtime_error(std::string(option) + " " + path + ": " + why);
  };
  struct stat st {};
  if (::stat(path.c_str(), &st) != 0) throw refuse(std::strerror(errno));
  // A directory opens and reads as nothing; a pipe (a shell's <(...)) or a device is read as
  // a file is, and its text checked below.
  if (S_ISDIR(st.st_mode)) throw refuse("a directory, not a file");
  std::ifstream file(path, std::ios::binary);
  if (!file) throw refuse("cannot open for reading");
  std::string text{std::istreambuf_iterator<char>(file), std::istreambuf_iterator<char>()};
  if (file.bad()) throw refuse("read error");
  if (text.empty()) throw refuse("the file is empty");
  if (text.find("-----BEGIN") == std::string::npos) throw refuse("no PEM block (-----BEGIN) in it");
  return text;
}

std::shared_ptr<grpc::ChannelCredentials> Credentials(const RemoteOptions& o) {
  if (!o.tls_key.empty() && o.tls_cert.empty()) {
    throw UsageError("--tls-key is the key of --tls-cert: give the certificate too");
  }
  if (!o.tls && o.tls_ca.empty() && o.tls_cert.empty()) return grpc::InsecureChannelCredentials();
  grpc::SslCredentialsOptions ssl;
  if (!o.tls_ca.empty()) ssl.pem_root_certs = ReadPem("--tls-ca", o.tls_ca);
  if (!o.tls_cert.empty()) {
    ssl.pem_cert_chain = ReadPem("--tls-cert", o.tls_cert);
    // Without --tls-key the key is in the certificate's file.
    ssl.pem_private_key = o.tls_key.empty() ? ssl.pem_cert_chain : ReadPem("--tls-key", o.tls_key);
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

std::chrono::system_clock::time_point Remote::Deadline() const {
  // Rounded up, never down: a --timeout below the clock's step must not become no time at all.
  return std::chrono::system_clock::now() + std::chrono::ceil<std::chrono::microseconds>(
                                                std::chrono::duration<double>(options_.timeout_s));
}

void Remote::Authorize(grpc::ClientContext& context) const {
  if (!options_.token.empty()) context.AddMetadata("authorization", "Bearer " + options_.token);
}

std::unique_ptr<grpc::ClientContext> Remote::Context() const {
  auto context = std::make_unique<grpc::ClientContext>();
  context->set_deadline(Deadline());
  Authorize(*context);
  return context;
}

RemoteError Remote::NoConnection() const {
  std::ostringstream timeout;
  timeout << options_.timeout_s;
  return {"cannot reach the server at " + options_.server + ": no connection within " +
              timeout.str() + " s (--timeout)",
          kUnreachable};
}

void Remote::WaitForConnection() const {
  if (!channel_->WaitForConnected(Deadline())) throw NoConnection();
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
  if (code == grpc::StatusCode::DEADLINE_EXCEEDED && !connected) throw NoConnection();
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

const std::optional<v1::ServerInfo>& Remote::ServerInfo() {
  if (server_info_) return *server_info_;
  v1::ServerInfo reply;
  auto context = Context();
  const grpc::Status status = stub().GetServerInfo(context.get(), {}, &reply);
  if (status.error_code() == grpc::StatusCode::UNIMPLEMENTED) return server_info_.emplace();
  Check(status, "server info");
  return server_info_.emplace(std::move(reply));
}

}  // namespace fcmi::cli
