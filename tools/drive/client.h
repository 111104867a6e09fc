// TerrainClient: vtim-drive's side of the public gRPC API (proto/vtim/v1/terrain.proto):
// the terrain's extent, heights under the wheels, one session, and its steps either
// on one StreamWheels stream (one request and one response per step, in order) or as
// unary StepWheels calls; plaintext or TLS with a bearer token. A failed call becomes a Status whose message reads
// "Call: GRPC_CODE: the server's message".
// Thread safety: none; one simulation loop owns it.
#pragma once

#include <grpcpp/grpcpp.h>

#include <memory>
#include <string>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim::drive {

// "OUT_OF_RANGE" and so on.
const char* GrpcCodeName(grpc::StatusCode code);
// "Call: GRPC_CODE: message" as an error Status (OK stays OK).
Status FromGrpc(const char* call, const grpc::Status& status);

// How to reach the server: plaintext, or TLS (with a token and a client certificate
// where the server asks for them; docs/API.md, "Security").
struct Transport {
  std::string ca_pem;           // PEM CA certificates; empty: plaintext
  std::string token;            // sent as "authorization: Bearer TOKEN" with every call (TLS only)
  std::string client_cert_pem;  // for mutual TLS, with client_key_pem
  std::string client_key_pem;
};

class TerrainClient {
 public:
  // Connects to HOST:PORT, waiting up to `timeout_s` for the channel.
  static StatusOr<std::unique_ptr<TerrainClient>> Connect(const std::string& address, const Transport& transport,
                                                          double timeout_s);
  ~TerrainClient();  // ends a stream still open (the session stays; see Close)

  StatusOr<v1::TerrainInfo> GetTerrainInfo(const std::string& terrain);
  // Deformed heights (world z, m) at the points.
  StatusOr<std::vector<double>> Heights(const std::string& terrain, const std::vector<double>& x,
                                        const std::vector<double>& y);
  // Opens the session; its id is then session().
  Status OpenSession(const v1::OpenSessionRequest& request);
  const std::string& session() const { return session_; }
  // One step. `request`'s session is set here. streaming: on the session's stream.
  Status Step(v1::StepWheelsRequest* request, bool streaming, v1::StepWheelsResponse* response);
  // Ends the stream (if any) and closes the session; the first failure is returned.
  Status Close();
  StatusOr<v1::Stats> GetStats();

 private:
  explicit TerrainClient(std::shared_ptr<grpc::Channel> channel);
  Status EndStream();

  std::shared_ptr<grpc::Channel> channel_;
  std::unique_ptr<v1::Terrain::Stub> stub_;
  std::string session_;
  std::unique_ptr<grpc::ClientContext> stream_context_;
  std::unique_ptr<grpc::ClientReaderWriter<v1::StepWheelsRequest, v1::StepWheelsResponse>> stream_;
};

}  // namespace vtim::drive
