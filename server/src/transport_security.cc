#include "transport_security.h"

#include <grpcpp/security/server_credentials.h>
#include <openssl/bio.h>
#include <openssl/err.h>
#include <openssl/pem.h>
#include <openssl/x509.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "open_error.h"
#include "token_auth.h"
#include "vtim/server/token_table.h"

namespace vtim {
namespace {

struct BioFree {
  void operator()(BIO* b) const { BIO_free(b); }
};
struct X509Free {
  void operator()(X509* x) const { X509_free(x); }
};
struct KeyFree {
  void operator()(EVP_PKEY* k) const { EVP_PKEY_free(k); }
};
using Bio = std::unique_ptr<BIO, BioFree>;
using Certificate = std::unique_ptr<X509, X509Free>;
using Key = std::unique_ptr<EVP_PKEY, KeyFree>;

// "--tls-cert server.pem: ..."
std::string Where(const char* option, const std::string& path) { return std::string(option) + " " + path + ": "; }

StatusOr<std::string> ReadFile(const char* option, const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) return Status::NotFound(Where(option, path) + WhyNotOpened(errno));
  std::stringstream text;
  text << in.rdbuf();
  if (in.bad()) return Status::IOError(Where(option, path) + "read failed");
  return text.str();
}

Bio MemoryBio(const std::string& pem) { return Bio(BIO_new_mem_buf(pem.data(), int(pem.size()))); }

// The certificates of a PEM file, the first one first; empty when there is none.
std::vector<Certificate> ReadCertificates(const std::string& pem) {
  std::vector<Certificate> out;
  Bio bio = MemoryBio(pem);
  while (bio) {
    Certificate c(PEM_read_bio_X509(bio.get(), nullptr, nullptr, nullptr));
    if (!c) break;
    out.push_back(std::move(c));
  }
  ERR_clear_error();  // the end of the file reads as an error
  return out;
}

Status CheckCertificates(const char* option, const std::string& path, const std::vector<Certificate>& certs) {
  if (certs.empty()) return Status::InvalidArgument(Where(option, path) + "no PEM certificate (BEGIN CERTIFICATE)");
  for (size_t i = 0; i < certs.size(); ++i) {
    if (X509_cmp_current_time(X509_get0_notAfter(certs[i].get())) < 0) {
      return Status::InvalidArgument(Where(option, path) + "certificate " + std::to_string(i + 1) + " has expired");
    }
  }
  return Status::Ok();
}

// Refuses to prompt for a passphrase: encrypted keys are not supported.
int NoPassphrase(char*, int, int, void*) { return 0; }

}  // namespace

StatusOr<TransportSecurity> MakeTransportSecurity(const ServerOptions& options) {
  TransportSecurity out;
  if (options.tls_cert_path.empty()) {
    out.credentials = grpc::InsecureServerCredentials();
    out.description = "plaintext, no tokens";
    return out;
  }
  StatusOr<std::string> cert_pem = ReadFile("--tls-cert", options.tls_cert_path);
  if (!cert_pem.ok()) return cert_pem.status();
  StatusOr<std::string> key_pem = ReadFile("--tls-key", options.tls_key_path);
  if (!key_pem.ok()) return key_pem.status();
  const std::vector<Certificate> chain = ReadCertificates(*cert_pem);
  VTIM_RETURN_IF_ERROR(CheckCertificates("--tls-cert", options.tls_cert_path, chain));
  Bio key_bio = MemoryBio(*key_pem);
  Key key(key_bio ? PEM_read_bio_PrivateKey(key_bio.get(), nullptr, NoPassphrase, nullptr) : nullptr);
  ERR_clear_error();
  if (!key) {
    return Status::InvalidArgument(Where("--tls-key", options.tls_key_path) +
                                   "no unencrypted PEM private key (BEGIN PRIVATE KEY)");
  }
  if (X509_check_private_key(chain[0].get(), key.get()) != 1) {
    ERR_clear_error();
    return Status::InvalidArgument(Where("--tls-key", options.tls_key_path) +
                                   "does not match the certificate of --tls-cert " + options.tls_cert_path);
  }

  grpc::SslServerCredentialsOptions ssl;
  ssl.pem_key_cert_pairs.push_back({*key_pem, *cert_pem});
  out.description = "TLS";
  if (!options.tls_client_ca_path.empty()) {
    StatusOr<std::string> ca_pem = ReadFile("--tls-client-ca", options.tls_client_ca_path);
    if (!ca_pem.ok()) return ca_pem.status();
    VTIM_RETURN_IF_ERROR(CheckCertificates("--tls-client-ca", options.tls_client_ca_path, ReadCertificates(*ca_pem)));
    ssl.pem_root_certs = *ca_pem;
    ssl.client_certificate_request = GRPC_SSL_REQUEST_AND_REQUIRE_CLIENT_CERTIFICATE_AND_VERIFY;
    out.description = "mutual TLS";
  }
  out.credentials = grpc::SslServerCredentials(ssl);
  if (!options.tokens_path.empty()) {
    StatusOr<TokenTable> tokens = TokenTable::Load(options.tokens_path);
    if (!tokens.ok()) return tokens.status().WithContext("--tokens");
    out.description += ", " + std::to_string(tokens->size()) + " tokens";
    auto processor = std::make_shared<TokenAuthProcessor>(std::move(tokens).value());
    out.tokens = processor;
    out.credentials->SetAuthMetadataProcessor(std::move(processor));
  } else {
    out.description += ", no tokens";
  }
  return out;
}

}  // namespace vtim
