#include "tls_files.hpp"

#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/evp.h>
#include <openssl/pem.h>
#include <openssl/x509.h>

#include <memory>
#include <stdexcept>

namespace fcmi::server {

namespace {

struct BioFree {
  void operator()(BIO* bio) const { BIO_free(bio); }
};
struct X509Free {
  void operator()(X509* cert) const { X509_free(cert); }
};
struct KeyFree {
  void operator()(EVP_PKEY* key) const { EVP_PKEY_free(key); }
};
using Certificate = std::unique_ptr<X509, X509Free>;
using PrivateKey = std::unique_ptr<EVP_PKEY, KeyFree>;

std::unique_ptr<BIO, BioFree> MemoryOf(const std::string& pem) {
  return std::unique_ptr<BIO, BioFree>(BIO_new_mem_buf(pem.data(), static_cast<int>(pem.size())));
}

// The first certificate of a PEM text, or null. Read as gRPC reads the server's own (the AUX
// form also takes a TRUSTED CERTIFICATE block).
Certificate FirstCertificate(const std::string& pem) {
  const auto bio = MemoryOf(pem);
  return Certificate(PEM_read_bio_X509_AUX(bio.get(), nullptr, nullptr, nullptr));
}

// An encrypted key is refused, never prompted for: gRPC has no way to ask for a passphrase.
PrivateKey KeyOf(const std::string& pem) {
  const auto bio = MemoryOf(pem);
  auto no_passphrase = [](char*, int, int, void*) { return 0; };
  return PrivateKey(PEM_read_bio_PrivateKey(bio.get(), nullptr, no_passphrase, nullptr));
}

std::runtime_error NoCertificate(const std::string& path, const char* what) {
  return std::runtime_error(std::string("the ") + what + " " + path +
                            " holds no PEM certificate (-----BEGIN CERTIFICATE-----)");
}

}  // namespace

std::vector<std::string> CheckTlsFiles(const TlsFiles& files) {
  const Certificate cert = FirstCertificate(files.cert_pem);
  const PrivateKey key = KeyOf(files.key_pem);
  const bool matching = cert && key && X509_check_private_key(cert.get(), key.get()) == 1;
  const bool client_ca = files.client_ca_path.empty() || FirstCertificate(files.client_ca_pem);
  // What failed reads leave in OpenSSL's error queue must not be taken for a later failure.
  ERR_clear_error();
  if (!cert) throw NoCertificate(files.cert_path, "TLS certificate");
  if (!key) {
    throw std::runtime_error("the TLS key " + files.key_path +
                             " holds no unencrypted PEM private key (-----BEGIN PRIVATE KEY-----)");
  }
  if (!matching) {
    throw std::runtime_error("the TLS key " + files.key_path +
                             " is not the key of the certificate " + files.cert_path);
  }
  if (!client_ca) throw NoCertificate(files.client_ca_path, "client CA");
  std::vector<std::string> warnings;
  if (X509_cmp_current_time(X509_get0_notAfter(cert.get())) < 0) {
    warnings.push_back("the TLS certificate " + files.cert_path +
                       " has expired: clients will refuse it");
  } else if (X509_cmp_current_time(X509_get0_notBefore(cert.get())) > 0) {
    warnings.push_back("the TLS certificate " + files.cert_path +
                       " is not valid yet: clients will refuse it until it is");
  }
  return warnings;
}

}  // namespace fcmi::server
