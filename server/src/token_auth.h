// TokenAuthProcessor: the one place where a server with tokens checks each call.
// gRPC runs it on a TLS port for every call of every service (vtim.v1.Terrain,
// health, reflection) once the call's headers have arrived, before the request is
// read or any handler runs; a call it refuses never reaches vtim's code. It reads
// the `authorization: Bearer TOKEN` metadata, looks the token up (constant time,
// TokenTable) and compares its role with the one the method (`:path`) needs
// (MethodRoles). A method without a role is refused for every token.
//
// Refusals: no, several or a malformed `authorization` entry, or an unknown token:
// UNAUTHENTICATED; a known token whose role is too low, or a method without a role:
// PERMISSION_DENIED. No message, in the reply or in the log, contains the token.
// Refusals are logged to stderr, at most one line a second (with a count of those
// not printed), naming the method only when it is in the role table.
//
// CallerOf tells a handler which token called (its line in the tokens file, never
// the token), so that a session is bound to the token that opened it
// (TerrainService). The `authorization` entry stays in the call's metadata for it.
//
// Thread safety: Process runs on gRPC's threads, concurrently; the token table is
// immutable and log_mu_ guards the log's rate limit.
#pragma once

#include <grpcpp/security/auth_metadata_processor.h>

#include <chrono>
#include <mutex>
#include <string_view>

#include "vtim/server/token_table.h"

namespace vtim {

class TokenAuthProcessor final : public grpc::AuthMetadataProcessor {
 public:
  // Which token a call that Process let through carries: "token of line N" of the
  // tokens file; empty where it carries none.
  std::string CallerOf(const InputMetadata& metadata) const;

  explicit TokenAuthProcessor(TokenTable tokens) : tokens_(std::move(tokens)) {}

  // Inline on gRPC's thread: one SHA-256 and a compare per configured token.
  bool IsBlocking() const override { return false; }

  grpc::Status Process(const InputMetadata& metadata, grpc::AuthContext* context, OutputMetadata* consumed,
                       OutputMetadata* response) override;

 private:
  // The decision alone; `method` is the call's `:path` (empty when absent).
  // *line: the tokens file's line of the caller's token.
  grpc::Status Check(std::string_view method, const InputMetadata& metadata, int* line) const;
  void LogRefusal(std::string_view method, const grpc::Status& status);

  const TokenTable tokens_;
  std::mutex log_mu_;
  std::chrono::steady_clock::time_point last_log_{};  // GUARDED_BY(log_mu_)
  uint64_t not_logged_ = 0;                          // GUARDED_BY(log_mu_)
};

}  // namespace vtim
