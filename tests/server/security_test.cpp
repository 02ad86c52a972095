// TLS, mutual TLS and bearer tokens, on the in-process server, with certificates made when the
// test runs (by the openssl tool, and with OpenSSL for validity periods it cannot set).
#include <openssl/bio.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/rsa.h>
#include <openssl/x509.h>

#include <cstdlib>
#include <fstream>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "../core/test_maps.hpp"
#include "grpc/health/v1/health.grpc.pb.h"
#include "server_fixture.hpp"
#include "test_files.hpp"
#include "tls_files.hpp"

namespace fcmi::server {
namespace {

using grpc::StatusCode;
namespace fs = std::filesystem;

// A CA, a server certificate for 127.0.0.1 and a client certificate, all signed by the CA.
void MakeCertificates(const fs::path& dir) {
  const std::string d = dir.string();
  const std::string script =
      "set -e; cd '" + d +
      "'; exec >/dev/null 2>&1;"
      "openssl req -x509 -newkey rsa:2048 -nodes -keyout ca.key -out ca.crt -days 2 -subj "
      "/CN=fcmi-test-ca;"
      "openssl req -newkey rsa:2048 -nodes -keyout server.key -out server.csr -subj /CN=127.0.0.1;"
      "printf 'subjectAltName=IP:127.0.0.1' > san.ext;"
      "openssl x509 -req -in server.csr -CA ca.crt -CAkey ca.key -CAcreateserial -out server.crt "
      "-days 2 -extfile san.ext;"
      "openssl req -newkey rsa:2048 -nodes -keyout client.key -out client.csr -subj /CN=robot;"
      "openssl x509 -req -in client.csr -CA ca.crt -CAkey ca.key -CAcreateserial -out client.crt "
      "-days 2";
  ASSERT_EQ(std::system(("bash -c \"" + script + "\"").c_str()), 0);
}

class Security : public testing::ServerTest {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("fcmi-security-" + std::to_string(std::random_device{}()));
    fs::create_directories(dir_);
  }
  void TearDown() override {
    ServerTest::TearDown();
    fs::remove_all(dir_);
  }
  std::unique_ptr<v1::Fcmi::Stub> Stub(
      const std::shared_ptr<grpc::ChannelCredentials>& credentials) {
    grpc::ChannelArguments args;
    args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 10);
    return v1::Fcmi::NewStub(grpc::CreateCustomChannel(
        "127.0.0.1:" + std::to_string(server_->port()), credentials, args));
  }
  static grpc::Status List(v1::Fcmi::Stub& stub, const std::string& token = "",
                           v1::ListMapsResponse* reply = nullptr) {
    grpc::ClientContext context;
    context.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(5));
    if (!token.empty()) context.AddMetadata("authorization", "Bearer " + token);
    v1::ListMapsResponse local;
    return stub.ListMaps(&context, {}, reply != nullptr ? reply : &local);
  }
  static grpc::Status CreateWith(v1::Fcmi::Stub& stub, const std::string& token,
                                 const std::string& id) {
    grpc::ClientContext context;
    if (!token.empty()) context.AddMetadata("authorization", "Bearer " + token);
    v1::MapInfo info;
    return stub.CreateMap(&context, MapRequest(id, fcmi::testing::RandomMap(8, 8, 1), 8), &info);
  }
  // The message of the error that stops a server with these options from starting; empty
  // (and a failure) if it starts.
  static std::string StartUpError(const ServerOptions& options) {
    try {
      const FcmiServer server(options);
    } catch (const std::exception& e) {
      return e.what();
    }
    ADD_FAILURE() << "started";
    return "";
  }
  fs::path dir_;
};

TEST_F(Security, TlsAndMutualTls) {
  MakeCertificates(dir_);
  options_.tls_cert = (dir_ / "server.crt").string();
  options_.tls_key = (dir_ / "server.key").string();
  Start();
  grpc::SslCredentialsOptions trusting;
  trusting.pem_root_certs = testing::ReadBytes(dir_ / "ca.crt");
  EXPECT_TRUE(List(*Stub(grpc::SslCredentials(trusting))).ok());
  // A plaintext client cannot talk to a TLS server.
  EXPECT_EQ(List(*Stub(grpc::InsecureChannelCredentials())).error_code(), StatusCode::UNAVAILABLE);

  options_.tls_client_ca = (dir_ / "ca.crt").string();
  Start();
  EXPECT_EQ(List(*Stub(grpc::SslCredentials(trusting))).error_code(), StatusCode::UNAVAILABLE);
  grpc::SslCredentialsOptions with_certificate = trusting;
  with_certificate.pem_cert_chain = testing::ReadBytes(dir_ / "client.crt");
  with_certificate.pem_private_key = testing::ReadBytes(dir_ / "client.key");
  EXPECT_TRUE(List(*Stub(grpc::SslCredentials(with_certificate))).ok());
}

TEST_F(Security, TokensWithRolesAndMapPrefixes) {
  std::ofstream(dir_ / "tokens") << "# token role prefixes\n"
                                    "admin-secret write\n"
                                    "viewer-secret read\n"
                                    "fleet-a-secret write fleet-a. shared\n"
                                    "fleet-b-secret write fleet-b.\n";
  options_.tokens_file = (dir_ / "tokens").string();
  Start();
  EXPECT_EQ(List(*stub_).error_code(), StatusCode::UNAUTHENTICATED);
  EXPECT_EQ(List(*stub_, "wrong").error_code(), StatusCode::UNAUTHENTICATED);
  EXPECT_TRUE(List(*stub_, "viewer-secret").ok());
  // The limits are for callers only, and for every one of them.
  for (const char* token : {"", "fleet-b-secret"}) {
    grpc::ClientContext context;
    if (*token != '\0') context.AddMetadata("authorization", std::string("Bearer ") + token);
    v1::ServerInfo info;
    EXPECT_EQ(stub_->GetServerInfo(&context, {}, &info).error_code(),
              *token == '\0' ? StatusCode::UNAUTHENTICATED : StatusCode::OK);
  }
  {
    // The scheme's name in any case (RFC 7235); the token itself is exact.
    for (const char* header : {"bearer viewer-secret", "BEARER viewer-secret"}) {
      grpc::ClientContext context;
      context.AddMetadata("authorization", header);
      v1::ListMapsResponse reply;
      EXPECT_TRUE(stub_->ListMaps(&context, {}, &reply).ok()) << header;
    }
    grpc::ClientContext context;
    context.AddMetadata("authorization", "Bearer VIEWER-SECRET");
    v1::ListMapsResponse reply;
    EXPECT_EQ(stub_->ListMaps(&context, {}, &reply).error_code(), StatusCode::UNAUTHENTICATED);
  }
  EXPECT_EQ(CreateWith(*stub_, "viewer-secret", "x").error_code(), StatusCode::PERMISSION_DENIED);
  ASSERT_TRUE(CreateWith(*stub_, "fleet-a-secret", "fleet-a.1").ok());
  ASSERT_TRUE(CreateWith(*stub_, "fleet-b-secret", "fleet-b.1").ok());
  ASSERT_TRUE(CreateWith(*stub_, "admin-secret", "other").ok());
  EXPECT_EQ(CreateWith(*stub_, "fleet-a-secret", "fleet-b.2").error_code(),
            StatusCode::PERMISSION_DENIED);
  // A generated ID would lie outside the fleet's prefixes: a scoped token names its maps.
  const std::string generated_id;  // empty: the server picks one
  EXPECT_EQ(CreateWith(*stub_, "fleet-a-secret", generated_id).error_code(),
            StatusCode::PERMISSION_DENIED);
  EXPECT_TRUE(CreateWith(*stub_, "admin-secret", generated_id).ok());
  // A fleet sees its own maps only.
  v1::ListMapsResponse seen;
  ASSERT_TRUE(List(*stub_, "fleet-a-secret", &seen).ok());
  ASSERT_EQ(seen.maps_size(), 1);
  EXPECT_EQ(seen.maps(0).map_id(), "fleet-a.1");
  ASSERT_TRUE(List(*stub_, "admin-secret", &seen).ok());
  EXPECT_EQ(seen.maps_size(), 4);
  // Page by page, neither the pages nor their tokens name another fleet's maps.
  ASSERT_TRUE(CreateWith(*stub_, "fleet-a-secret", "fleet-a.2").ok());
  ASSERT_TRUE(CreateWith(*stub_, "fleet-b-secret", "fleet-b.3").ok());
  std::vector<std::string> paged;
  std::string token;
  for (int page = 0; page < 10; ++page) {
    grpc::ClientContext context;
    context.AddMetadata("authorization", "Bearer fleet-a-secret");
    v1::ListMapsRequest request;
    request.set_page_size(1);
    request.set_page_token(token);
    v1::ListMapsResponse reply;
    ASSERT_TRUE(stub_->ListMaps(&context, request, &reply).ok());
    for (const v1::MapInfo& map : reply.maps()) paged.push_back(map.map_id());
    token = reply.next_page_token();
    EXPECT_TRUE(token.empty() || token.rfind("fleet-a.", 0) == 0) << token;
    if (token.empty()) break;
  }
  EXPECT_EQ(paged, (std::vector<std::string>{"fleet-a.1", "fleet-a.2"}));
  {
    grpc::ClientContext context;
    context.AddMetadata("authorization", "Bearer fleet-a-secret");
    v1::GetMapRequest get;
    get.set_map_id("fleet-b.1");
    v1::GetMapResponse reply;
    EXPECT_EQ(stub_->GetMap(&context, get, &reply).error_code(), StatusCode::PERMISSION_DENIED);
  }
  {
    // A stream may not slip an update to another fleet's map.
    grpc::ClientContext context;
    context.AddMetadata("authorization", "Bearer fleet-a-secret");
    v1::StreamUpdatesResponse reply;
    auto writer = stub_->StreamUpdates(&context, &reply);
    v1::UpdateMapRequest update;
    update.set_map_id("fleet-b.1");
    update.mutable_cells()->add_x(0);
    update.mutable_cells()->add_y(0);
    update.mutable_cells()->mutable_cells()->mutable_occupancy()->add_values(1.0F);
    writer->Write(update);
    writer->WritesDone();
    EXPECT_EQ(writer->Finish().error_code(), StatusCode::PERMISSION_DENIED);
  }
  // Health needs no token.
  auto health = grpc::health::v1::Health::NewStub(channel_);
  grpc::ClientContext context;
  grpc::health::v1::HealthCheckResponse status;
  ASSERT_TRUE(health->Check(&context, {}, &status).ok());
  EXPECT_EQ(status.status(), grpc::health::v1::HealthCheckResponse::SERVING);
}

// Robots behind one NAT share an address; with tokens of their own they count apart.
TEST_F(Security, EachTokenHasItsOwnBoundOnCallsInProgress) {
  std::ofstream(dir_ / "tokens") << "robot-1-secret write\n"
                                    "robot-2-secret write\n";
  options_.tokens_file = (dir_ / "tokens").string();
  options_.limits.max_calls_per_client = 1;
  Start();
  ASSERT_TRUE(CreateWith(*stub_, "robot-1-secret", "m").ok());
  // The watch holds robot 1's one call from this address for as long as it stays open.
  grpc::ClientContext watching;
  watching.AddMetadata("authorization", "Bearer robot-1-secret");
  v1::WatchRequest request;
  request.mutable_surface()->set_map_id("m");
  const auto watch = stub_->Watch(&watching, request);
  v1::WatchEvent event;
  ASSERT_TRUE(watch->Read(&event));
  const grpc::Status refused = List(*stub_, "robot-1-secret");
  EXPECT_EQ(refused.error_code(), StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(refused.error_message().find("with token 1 "), std::string::npos)
      << refused.error_message();
  EXPECT_EQ(refused.error_message().find("secret"), std::string::npos) << refused.error_message();
  EXPECT_TRUE(List(*stub_, "robot-2-secret").ok());
  watching.TryCancel();
  while (watch->Read(&event)) {
  }
  EXPECT_EQ(watch->Finish().error_code(), StatusCode::CANCELLED);
}

TEST_F(Security, ABadTokensFileStopsTheServerWithItsLine) {
  std::ofstream(dir_ / "tokens") << "good write\nbad owner\n";
  options_.tokens_file = (dir_ / "tokens").string();
  options_.listen_address = "127.0.0.1:0";
  options_.in_memory = true;
  const std::string message = StartUpError(options_);
  EXPECT_NE(message.find("line 2"), std::string::npos) << message;
}

// Each TLS file that cannot serve is named at start, with what is wrong with it.
TEST_F(Security, TlsFilesThatCannotServeAreNamedAtStartUp) {
  MakeCertificates(dir_);
  ASSERT_EQ(std::system(("openssl genpkey -algorithm RSA -aes-128-cbc -pass pass:secret -out '" +
                         (dir_ / "encrypted.key").string() + "' >/dev/null 2>&1")
                            .c_str()),
            0);
  std::ofstream(dir_ / "garbage.pem") << "not a PEM file\n";
  struct Case {
    const char* cert;
    const char* key;
    const char* client_ca;
    std::string expected;
  };
  const Case cases[] = {
      {"server.crt", "client.key", "", "client.key is not the key of the certificate"},
      {"garbage.pem", "server.key", "", "garbage.pem holds no PEM certificate"},
      {"server.key", "server.key", "", "server.key holds no PEM certificate"},
      {"server.crt", "garbage.pem", "", "garbage.pem holds no unencrypted PEM private key"},
      {"server.crt", "encrypted.key", "", "encrypted.key holds no unencrypted PEM private key"},
      {"server.crt", "server.key", "garbage.pem", "the client CA"},
  };
  options_.listen_address = "127.0.0.1:0";
  options_.in_memory = true;
  for (const Case& c : cases) {
    options_.tls_cert = (dir_ / c.cert).string();
    options_.tls_key = (dir_ / c.key).string();
    options_.tls_client_ca = c.client_ca[0] != '\0' ? (dir_ / c.client_ca).string() : "";
    const std::string message = StartUpError(options_);
    EXPECT_NE(message.find(c.expected), std::string::npos) << c.expected << ": " << message;
  }
  // The same files in their right places serve.
  options_.tls_cert = (dir_ / "server.crt").string();
  options_.tls_key = (dir_ / "server.key").string();
  options_.tls_client_ca = (dir_ / "ca.crt").string();
  Start();
}

// A self-signed certificate valid from `from_days` to `to_days` from now, with its key, as PEM;
// empty if OpenSSL fails.
std::pair<std::string, std::string> SelfSigned(long from_days, long to_days) {
  const std::unique_ptr<EVP_PKEY, decltype(&EVP_PKEY_free)> key(EVP_RSA_gen(2048), EVP_PKEY_free);
  const std::unique_ptr<X509, decltype(&X509_free)> cert(X509_new(), X509_free);
  if (!key || !cert) return {};
  constexpr long kDay = 24L * 3600;
  X509_NAME* name = X509_get_subject_name(cert.get());
  const bool made = ASN1_INTEGER_set(X509_get_serialNumber(cert.get()), 1) == 1 &&
                    X509_gmtime_adj(X509_getm_notBefore(cert.get()), from_days * kDay) != nullptr &&
                    X509_gmtime_adj(X509_getm_notAfter(cert.get()), to_days * kDay) != nullptr &&
                    X509_set_pubkey(cert.get(), key.get()) == 1 &&
                    X509_NAME_add_entry_by_txt(name, "CN", MBSTRING_ASC,
                                               reinterpret_cast<const unsigned char*>("fcmi-test"),
                                               -1, -1, 0) == 1 &&
                    X509_set_issuer_name(cert.get(), name) == 1 &&
                    X509_sign(cert.get(), key.get(), EVP_sha256()) > 0;
  if (!made) return {};
  const auto pem = [](auto write) {
    const std::unique_ptr<BIO, decltype(&BIO_free)> bio(BIO_new(BIO_s_mem()), BIO_free);
    if (!bio || write(bio.get()) != 1) return std::string();
    char* data = nullptr;
    const long size = BIO_get_mem_data(bio.get(), &data);
    return std::string(data, static_cast<std::size_t>(size));
  };
  return {pem([&](BIO* bio) { return PEM_write_bio_X509(bio, cert.get()); }), pem([&](BIO* bio) {
            return PEM_write_bio_PrivateKey(bio, key.get(), nullptr, nullptr, 0, nullptr, nullptr);
          })};
}

// A certificate outside its validity period still serves (the operator may be replacing it),
// with a warning that says why clients refuse it.
TEST(CheckTlsFiles, WarnsOfACertificateOutsideItsValidity) {
  const auto check = [](long from_days, long to_days) {
    const auto [cert, key] = SelfSigned(from_days, to_days);
    EXPECT_FALSE(cert.empty() || key.empty()) << "OpenSSL made no certificate";
    return CheckTlsFiles({"server.crt", cert, "server.key", key, "", ""});
  };
  EXPECT_TRUE(check(-1, 1).empty());
  const std::vector<std::string> expired = check(-3, -1);
  ASSERT_EQ(expired.size(), 1U);
  EXPECT_NE(expired[0].find("server.crt has expired"), std::string::npos) << expired[0];
  const std::vector<std::string> early = check(1, 3);
  ASSERT_EQ(early.size(), 1U);
  EXPECT_NE(early[0].find("server.crt is not valid yet"), std::string::npos) << early[0];
}

TEST_F(Security, ABusyMetricsPortIsNamedAtStartUp) {
  options_.metrics_address = "127.0.0.1:0";
  Start();
  ServerOptions second = options_;
  second.metrics_address = "127.0.0.1:" + std::to_string(server_->metrics_port());
  // The reason given comes first, then the likely cause, which may not be the one.
  const std::string message = StartUpError(second);
  const std::string prefix = "cannot serve metrics on " + second.metrics_address + " (--metrics): ";
  const std::string hint = "; for example, the port is in use";
  EXPECT_EQ(message.rfind(prefix, 0), 0U) << message;
  ASSERT_GT(message.size(), prefix.size() + hint.size()) << message;
  EXPECT_EQ(message.substr(message.size() - hint.size()), hint) << message;
}

}  // namespace
}  // namespace fcmi::server
