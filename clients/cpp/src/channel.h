// Client::Channel: the gRPC channel and stub a Client and its Sessions share, and the
// one place a grpc::Status becomes a vtim::Status. Thread-safe (gRPC stubs are).
#pragma once

#include <grpcpp/grpcpp.h>

#include <chrono>
#include <memory>

#include "vtim/client/client.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim::client {

struct Client::Channel {
  std::shared_ptr<grpc::Channel> channel;
  std::unique_ptr<v1::Terrain::Stub> stub;
  double call_timeout_s = 30;
  int step_retries = 3;
  double retry_backoff_s = 0.1;
  std::string address;      // HOST:PORT it connects to
  ConnectOptions options;   // as Connect resolved them (files read): for other servers

  // A context whose deadline is call_timeout_s from now.
  std::unique_ptr<grpc::ClientContext> Context() const {
    auto c = std::make_unique<grpc::ClientContext>();
    c->set_deadline(std::chrono::system_clock::now() +
                    std::chrono::microseconds(int64_t(call_timeout_s * 1e6)));
    return c;
  }
};

// A channel to `address`, connected (client.cc): Client::Connect's, and a Session's
// moving to the server that owns its ground.
StatusOr<std::shared_ptr<Client::Channel>> OpenChannel(const std::string& address, const ConnectOptions& options);

// The owner a step refused with ABORTED names (trailing metadata vtim-tile-owner),
// or empty.
std::string TileOwner(const grpc::ClientContext& ctx, const grpc::Status& status);

// "OUT_OF_RANGE" and so on.
const char* GrpcCodeName(grpc::StatusCode code);
// OK stays OK; otherwise "CALL: GRPC_CODE: the server's message", with the nearest code.
Status FromGrpc(const char* call, const grpc::Status& status);

}  // namespace vtim::client
