#include "client.h"

#include <chrono>

namespace vtim::drive {
namespace {

constexpr int kCallTimeoutS = 30;  // s, for every unary call (a CPU step of a heavy vehicle is well under it)

std::unique_ptr<grpc::ClientContext> Context() {
  auto c = std::make_unique<grpc::ClientContext>();
  c->set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(kCallTimeoutS));
  return c;
}

}  // namespace

const char* GrpcCodeName(grpc::StatusCode code) {
  switch (code) {
    case grpc::StatusCode::OK: return "OK";
    case grpc::StatusCode::CANCELLED: return "CANCELLED";
    case grpc::StatusCode::UNKNOWN: return "UNKNOWN";
    case grpc::StatusCode::INVALID_ARGUMENT: return "INVALID_ARGUMENT";
    case grpc::StatusCode::DEADLINE_EXCEEDED: return "DEADLINE_EXCEEDED";
    case grpc::StatusCode::NOT_FOUND: return "NOT_FOUND";
    case grpc::StatusCode::ALREADY_EXISTS: return "ALREADY_EXISTS";
    case grpc::StatusCode::PERMISSION_DENIED: return "PERMISSION_DENIED";
    case grpc::StatusCode::RESOURCE_EXHAUSTED: return "RESOURCE_EXHAUSTED";
    case grpc::StatusCode::FAILED_PRECONDITION: return "FAILED_PRECONDITION";
    case grpc::StatusCode::ABORTED: return "ABORTED";
    case grpc::StatusCode::OUT_OF_RANGE: return "OUT_OF_RANGE";
    case grpc::StatusCode::UNIMPLEMENTED: return "UNIMPLEMENTED";
    case grpc::StatusCode::INTERNAL: return "INTERNAL";
    case grpc::StatusCode::UNAVAILABLE: return "UNAVAILABLE";
    case grpc::StatusCode::DATA_LOSS: return "DATA_LOSS";
    case grpc::StatusCode::UNAUTHENTICATED: return "UNAUTHENTICATED";
    default: return "UNKNOWN";
  }
}

Status FromGrpc(const char* call, const grpc::Status& status) {
  if (status.ok()) return Status::Ok();
  return Status::IOError(std::string(call) + ": " + GrpcCodeName(status.error_code()) + ": " + status.error_message());
}

TerrainClient::TerrainClient(std::shared_ptr<grpc::Channel> channel)
    : channel_(std::move(channel)), stub_(v1::Terrain::NewStub(channel_)) {}

TerrainClient::~TerrainClient() {
  if (stream_) {
    stream_context_->TryCancel();
    stream_->Finish();
  }
}

StatusOr<std::unique_ptr<TerrainClient>> TerrainClient::Connect(const std::string& address, const Transport& transport,
                                                                 double timeout_s) {
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  std::shared_ptr<grpc::ChannelCredentials> credentials = grpc::InsecureChannelCredentials();
  if (!transport.ca_pem.empty()) {
    grpc::SslCredentialsOptions tls;
    tls.pem_root_certs = transport.ca_pem;
    tls.pem_cert_chain = transport.client_cert_pem;
    tls.pem_private_key = transport.client_key_pem;
    credentials = grpc::SslCredentials(tls);
    if (!transport.token.empty()) {
      credentials = grpc::CompositeChannelCredentials(credentials, grpc::AccessTokenCredentials(transport.token));
    }
  }
  auto channel = grpc::CreateCustomChannel(address, credentials, args);
  // Ready, or a failure (connection refused: nothing listens there) ends the wait
  // before the deadline.
  const auto deadline = std::chrono::system_clock::now() + std::chrono::milliseconds(int64_t(timeout_s * 1000));
  for (grpc_connectivity_state state = channel->GetState(true);; state = channel->GetState(true)) {
    if (state == GRPC_CHANNEL_READY) return std::unique_ptr<TerrainClient>(new TerrainClient(channel));
    const bool failed = state == GRPC_CHANNEL_TRANSIENT_FAILURE || state == GRPC_CHANNEL_SHUTDOWN;
    if (failed || !channel->WaitForStateChange(state, deadline)) {
      return Status::IOError("cannot reach vtim-server at " + address + " (UNAVAILABLE: " +
                             (failed ? std::string("the connection failed") : "no answer within " + std::to_string(int(timeout_s)) + " s") +
                             "); is it running, is --server right, and does it serve " +
                             (transport.ca_pem.empty() ? "plaintext (without --ca)?" : "TLS with a certificate --ca trusts?"));
    }
  }
}

StatusOr<v1::TerrainInfo> TerrainClient::GetTerrainInfo(const std::string& terrain) {
  v1::GetTerrainInfoRequest req;
  req.set_terrain(terrain);
  v1::TerrainInfo info;
  auto ctx = Context();
  Status s = FromGrpc("GetTerrainInfo", stub_->GetTerrainInfo(ctx.get(), req, &info));
  if (!s.ok()) return s;
  return info;
}

StatusOr<std::vector<double>> TerrainClient::Heights(const std::string& terrain, const std::vector<double>& x,
                                                     const std::vector<double>& y) {
  v1::QueryRequest req;
  req.set_terrain(terrain);
  req.set_fields(v1::QUERY_FIELD_HEIGHT);
  req.mutable_x()->Assign(x.begin(), x.end());
  req.mutable_y()->Assign(y.begin(), y.end());
  v1::QueryResponse resp;
  auto ctx = Context();
  Status s = FromGrpc("Query", stub_->Query(ctx.get(), req, &resp));
  if (!s.ok()) return s;
  return std::vector<double>(resp.height().begin(), resp.height().end());
}

Status TerrainClient::OpenSession(const v1::OpenSessionRequest& request) {
  v1::OpenSessionResponse resp;
  auto ctx = Context();
  Status s = FromGrpc("OpenSession", stub_->OpenSession(ctx.get(), request, &resp));
  if (!s.ok()) return s;
  session_ = resp.session();
  return Status::Ok();
}

Status TerrainClient::Step(v1::StepWheelsRequest* request, bool streaming, v1::StepWheelsResponse* response) {
  request->set_session(session_);
  if (!streaming) {
    auto ctx = Context();
    return FromGrpc("StepWheels", stub_->StepWheels(ctx.get(), *request, response));
  }
  if (!stream_) {
    stream_context_ = std::make_unique<grpc::ClientContext>();
    stream_ = stub_->StreamWheels(stream_context_.get());
  }
  if (stream_->Write(*request) && stream_->Read(response)) return Status::Ok();
  // The server ended the stream: its status says why.
  stream_->WritesDone();
  Status s = FromGrpc("StreamWheels", stream_->Finish());
  stream_.reset();
  stream_context_.reset();
  return s.ok() ? Status::IOError("StreamWheels: the server ended the stream") : s;
}

Status TerrainClient::EndStream() {
  if (!stream_) return Status::Ok();
  stream_->WritesDone();
  Status s = FromGrpc("StreamWheels", stream_->Finish());
  stream_.reset();
  stream_context_.reset();
  return s;
}

Status TerrainClient::Close() {
  Status s = EndStream();
  if (session_.empty()) return s;
  v1::CloseSessionRequest req;
  req.set_session(session_);
  v1::CloseSessionResponse resp;
  auto ctx = Context();
  Status c = FromGrpc("CloseSession", stub_->CloseSession(ctx.get(), req, &resp));
  session_.clear();
  return s.ok() ? c : s;
}

StatusOr<v1::Stats> TerrainClient::GetStats() {
  v1::Stats stats;
  auto ctx = Context();
  Status s = FromGrpc("GetStats", stub_->GetStats(ctx.get(), v1::GetStatsRequest(), &stats));
  if (!s.ok()) return s;
  return stats;
}

}  // namespace vtim::drive
