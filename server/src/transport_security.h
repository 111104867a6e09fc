// The credentials of the server's listening port, from ServerOptions: plaintext
// (loopback only, ServerOptions::Validate enforces it), or TLS with the server's
// certificate and key, optionally requiring client certificates signed by
// --tls-client-ca (mutual TLS), and with --tokens the TokenAuthProcessor that
// checks every call. The PEM files are read and checked here (parse, key matches
// certificate, not expired), so a bad file is an error naming its option and path
// before the server starts, not a failure inside gRPC.
//
// Thread safety: a function of its arguments.
#pragma once

#include <grpcpp/security/server_credentials.h>

#include <memory>
#include <string>

#include "vtim/server/server.h"

namespace vtim {

class TokenAuthProcessor;

struct TransportSecurity {
  std::shared_ptr<grpc::ServerCredentials> credentials;
  std::string description;  // "plaintext", "TLS, 3 tokens", "mutual TLS, 3 tokens"
  std::shared_ptr<const TokenAuthProcessor> tokens;  // null without --tokens
};

// REQUIRES: options.Validate() is ok.
StatusOr<TransportSecurity> MakeTransportSecurity(const ServerOptions& options);

}  // namespace vtim
