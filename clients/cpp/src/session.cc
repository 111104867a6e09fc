// Session: one vehicle's steps (unary or on a stream), its loads, its close.
#include "channel.h"
#include "convert.h"

namespace vtim::client {

// The open StreamWheels call, and the messages a step reuses.
struct Session::Stream {
  std::unique_ptr<grpc::ClientContext> context;
  std::unique_ptr<grpc::ClientReaderWriter<v1::StepWheelsRequest, v1::StepWheelsResponse>> call;
};

namespace {

void FillStep(const std::string& id, double dt, const std::vector<WheelState>& wheels,
              std::optional<uint64_t> sequence, v1::StepWheelsRequest* req) {
  req->set_session(id);
  req->set_dt(dt);
  req->set_sequence(sequence.value_or(0));
  while (req->wheels_size() > int(wheels.size())) req->mutable_wheels()->RemoveLast();
  while (req->wheels_size() < int(wheels.size())) req->add_wheels();
  for (size_t i = 0; i < wheels.size(); ++i) ToProto(wheels[i], req->mutable_wheels(int(i)));
}

Status Closed(const char* call) { return Status::FailedPrecondition(std::string(call) + ": the session is closed"); }

}  // namespace

Session::Session(std::shared_ptr<Client::Channel> channel, std::string id, std::vector<uint32_t> elements)
    : channel_(std::move(channel)), id_(std::move(id)), elements_(std::move(elements)) {}

Session::~Session() {
  if (!closed_) Close();
}

Status Session::Step(double dt, const std::vector<WheelState>& wheels, StepResult* result,
                     std::optional<uint64_t> sequence) {
  if (closed_) return Closed("StepWheels");
  v1::StepWheelsRequest req;
  FillStep(id_, dt, wheels, sequence, &req);
  v1::StepWheelsResponse resp;
  auto ctx = channel_->Context();
  VTIM_RETURN_IF_ERROR(FromGrpc("StepWheels", channel_->stub->StepWheels(ctx.get(), req, &resp)));
  FromProto(resp, result);
  return Status::Ok();
}

Status Session::StreamStep(double dt, const std::vector<WheelState>& wheels, StepResult* result,
                           std::optional<uint64_t> sequence) {
  if (closed_) return Closed("StreamWheels");
  if (!stream_) {
    stream_ = std::make_unique<Stream>();
    stream_->context = std::make_unique<grpc::ClientContext>();
    stream_->call = channel_->stub->StreamWheels(stream_->context.get());
  }
  v1::StepWheelsRequest req;
  FillStep(id_, dt, wheels, sequence, &req);
  v1::StepWheelsResponse resp;
  if (stream_->call->Write(req) && stream_->call->Read(&resp)) {
    FromProto(resp, result);
    return Status::Ok();
  }
  // The server ended the stream: its status says why.
  Status s = EndStream();
  return s.ok() ? Status::IOError("StreamWheels: UNAVAILABLE: the server ended the stream") : s;
}

Status Session::ApplyLoads(double dt, const std::vector<SurfaceLoad>& loads, LoadsResult* result) {
  if (closed_) return Closed("ApplyLoads");
  v1::ApplyLoadsRequest req;
  req.set_session(id_);
  req.set_dt(dt);
  for (const SurfaceLoad& l : loads) ToProto(l, req.add_loads());
  v1::ApplyLoadsResponse resp;
  auto ctx = channel_->Context();
  VTIM_RETURN_IF_ERROR(FromGrpc("ApplyLoads", channel_->stub->ApplyLoads(ctx.get(), req, &resp)));
  FromProto(resp, result);
  return Status::Ok();
}

Status Session::EndStream() {
  if (!stream_) return Status::Ok();
  stream_->call->WritesDone();
  Status s = FromGrpc("StreamWheels", stream_->call->Finish());
  stream_.reset();
  return s;
}

Status Session::Close() {
  if (closed_) return Closed("CloseSession");
  Status s = EndStream();
  v1::CloseSessionRequest req;
  req.set_session(id_);
  v1::CloseSessionResponse resp;
  auto ctx = channel_->Context();
  Status c = FromGrpc("CloseSession", channel_->stub->CloseSession(ctx.get(), req, &resp));
  closed_ = true;
  return s.ok() ? c : s;
}

}  // namespace vtim::client
