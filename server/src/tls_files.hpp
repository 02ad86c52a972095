#pragma once

#include <string>
#include <vector>

namespace fcmi::server {

// The PEM files of the server's TLS identity, read and checked with OpenSSL before gRPC is
// given them: gRPC says only that a port could not be added.
struct TlsFiles {
  std::string cert_path;
  std::string cert_pem;
  std::string key_path;
  std::string key_pem;
  std::string client_ca_path;  // empty: no client certificates
  std::string client_ca_pem;
};

// Throws std::runtime_error naming the file and what is wrong: no certificate in the
// certificate file or the client CA, no unencrypted private key in the key file, or a key
// that is not the certificate's. Returns warnings an operator should see: a certificate
// outside its validity period, which clients will refuse.
[[nodiscard]] std::vector<std::string> CheckTlsFiles(const TlsFiles& files);

}  // namespace fcmi::server
