// Session: one vehicle's steps (unary or on a stream), its loads, its close.
#include <chrono>
#include <thread>

#include "channel.h"
#include "convert.h"

namespace vtim::client {

// The open StreamWheels call, and the messages a step reuses.
struct Session::Stream {
  std::unique_ptr<grpc::ClientContext> context;
  std::unique_ptr<grpc::ClientReaderWriter<v1::StepWheelsRequest, v1::StepWheelsResponse>> call;
};

namespace {

void FillStep(const std::string& id, double dt, const std::vector<WheelState>& wheels, uint64_t sequence,
              v1::StepWheelsRequest* req) {
  req->set_session(id);
  req->set_dt(dt);
  req->set_sequence(sequence);
  while (req->wheels_size() > int(wheels.size())) req->mutable_wheels()->RemoveLast();
  while (req->wheels_size() < int(wheels.size())) req->add_wheels();
  for (size_t i = 0; i < wheels.size(); ++i) ToProto(wheels[i], req->mutable_wheels(int(i)));
}

Status Closed(const char* call) { return Status::FailedPrecondition(std::string(call) + ": the session is closed"); }

}  // namespace

Session::Session(std::shared_ptr<Client::Channel> channel, std::string id, std::vector<uint32_t> elements,
                 SessionOptions options)
    : channel_(std::move(channel)), id_(std::move(id)), elements_(std::move(elements)), options_(std::move(options)) {}

const std::string& Session::address() const { return channel_->address; }

Status Session::MoveTo(const std::string& owner) {
  StatusOr<std::shared_ptr<Client::Channel>> there = OpenChannel(owner, channel_->options);
  if (!there.ok()) return there.status().WithContext("moving the session to the owner of its ground");
  v1::OpenSessionResponse resp;
  auto ctx = (*there)->Context();
  VTIM_RETURN_IF_ERROR(FromGrpc("OpenSession", (*there)->stub->OpenSession(ctx.get(), ToProto(options_), &resp))
                           .WithContext("moving the session to " + owner));
  // The old session ends (its steps stay in the soil); a failure there changes nothing.
  EndStream();
  v1::CloseSessionRequest close;
  close.set_session(id_);
  v1::CloseSessionResponse closed;
  auto close_ctx = channel_->Context();
  channel_->stub->CloseSession(close_ctx.get(), close, &closed);
  channel_ = std::move(there).value();
  id_ = resp.session();
  std::vector<uint32_t> elements(resp.elements().begin(), resp.elements().end());
  elements.resize(options_.wheels.size());
  elements_ = std::move(elements);
  ++moves_;
  return Status::Ok();
}

Session::~Session() {
  if (!closed_) Close();
}

uint64_t Session::NextSequence(std::optional<uint64_t> sequence) {
  last_sequence_ = sequence.value_or(last_sequence_ + 1);
  return last_sequence_;
}

// A step that failed took no number (the server applies nothing for a refused step;
// one lost to UNAVAILABLE is resent with its number next time, which the server
// answers from its record if it had applied it): the count goes back.
Status Session::Numbered(uint64_t previous, Status s) {
  if (!s.ok()) last_sequence_ = previous;
  return s;
}

namespace {

// Waits before retry `attempt` (1, 2, ...): backoff, 2 backoff, 4 backoff, ..., then
// for the channel to connect again (at most call_timeout_s; gRPC would otherwise fail
// the retry at once while it waits out its own reconnect backoff).
void Backoff(const Client::Channel& channel, int attempt) {
  std::this_thread::sleep_for(
      std::chrono::microseconds(int64_t(channel.retry_backoff_s * 1e6 * double(1 << (attempt - 1)))));
  channel.channel->WaitForConnected(std::chrono::system_clock::now() +
                                    std::chrono::microseconds(int64_t(channel.call_timeout_s * 1e6)));
}


// A unary numbered call and its retries. A refusal that names the owner of the
// ground moves the session there (move(owner)) and sends the call again, at most
// follow_owner times; UNAVAILABLE (the request may or may not have reached the
// server) sends it again with the same number, so that a server with exactly-once
// steps applies it once, at most step_retries times. channel() is the session's
// channel of the moment (a move replaces it); send(channel, context) makes the call.
template <typename ChannelOf, typename Send, typename Move>
Status CallNumbered(const char* method, ChannelOf channel, Send send, Move move) {
  for (int attempt = 0, moves = 0;; ++attempt) {
    const Client::Channel& c = channel();
    auto ctx = c.Context();
    const grpc::Status g = send(c, ctx.get());
    if (g.ok()) return Status::Ok();
    if (const std::string owner = TileOwner(*ctx, g); !owner.empty() && moves < c.options.follow_owner) {
      ++moves;
      --attempt;
      VTIM_RETURN_IF_ERROR(move(owner));
      continue;
    }
    if (g.error_code() != grpc::StatusCode::UNAVAILABLE || attempt >= c.step_retries) return FromGrpc(method, g);
    Backoff(c, attempt + 1);
  }
}

}  // namespace

Status Session::Step(double dt, const std::vector<WheelState>& wheels, StepResult* result,
                     std::optional<uint64_t> sequence) {
  if (closed_) return Closed("StepWheels");
  const uint64_t previous = last_sequence_;
  v1::StepWheelsRequest req;
  FillStep(id_, dt, wheels, NextSequence(sequence), &req);
  v1::StepWheelsResponse resp;
  Status s = CallNumbered(
      "StepWheels", [&]() -> const Client::Channel& { return *channel_; },
      [&](const Client::Channel& c, grpc::ClientContext* ctx) { return c.stub->StepWheels(ctx, req, &resp); },
      [&](const std::string& owner) {
        VTIM_RETURN_IF_ERROR(MoveTo(owner));
        req.set_session(id_);
        return Status::Ok();
      });
  if (!s.ok()) return Numbered(previous, std::move(s));
  FromProto(resp, result);
  return Status::Ok();
}

// One request and its response on the session's stream (opened here when there is
// none). A failed stream is ended, with its status.
Status Session::StreamOnce(const void* request, StepResult* result) {
  const auto& req = *static_cast<const v1::StepWheelsRequest*>(request);
  if (!stream_) {
    stream_ = std::make_unique<Stream>();
    stream_->context = std::make_unique<grpc::ClientContext>();
    stream_->call = channel_->stub->StreamWheels(stream_->context.get());
  }
  v1::StepWheelsResponse resp;
  if (stream_->call->Write(req) && stream_->call->Read(&resp)) {
    FromProto(resp, result);
    return Status::Ok();
  }
  // The server ended the stream: its status says why (and who owns the ground).
  Status s = EndStream();
  return s.ok() ? Status::IOError("StreamWheels: UNAVAILABLE: the server ended the stream") : s;
}

Status Session::StreamStep(double dt, const std::vector<WheelState>& wheels, StepResult* result,
                           std::optional<uint64_t> sequence) {
  if (closed_) return Closed("StreamWheels");
  const uint64_t previous = last_sequence_;
  v1::StepWheelsRequest req;
  FillStep(id_, dt, wheels, NextSequence(sequence), &req);
  for (int attempt = 0, moves = 0;; ++attempt) {
    Status s = StreamOnce(&req, result);
    if (!s.ok() && !stream_owner_.empty() && moves < channel_->options.follow_owner) {
      ++moves;
      --attempt;
      const std::string owner = stream_owner_;
      if (Status moved = MoveTo(owner); !moved.ok()) return Numbered(previous, moved);
      req.set_session(id_);
      continue;
    }
    // A stream that failed UNAVAILABLE is ended; the step goes again on a new one.
    if (s.ok() || s.message().find("StreamWheels: UNAVAILABLE") != 0 || attempt >= channel_->step_retries) {
      return Numbered(previous, std::move(s));
    }
    Backoff(*channel_, attempt + 1);
  }
}

Status Session::ApplyLoads(double dt, const std::vector<SurfaceLoad>& loads, LoadsResult* result,
                           std::optional<uint64_t> sequence) {
  if (closed_) return Closed("ApplyLoads");
  const uint64_t previous = last_sequence_;
  v1::ApplyLoadsRequest req;
  req.set_session(id_);
  req.set_dt(dt);
  req.set_sequence(NextSequence(sequence));
  for (const SurfaceLoad& l : loads) ToProto(l, req.add_loads());
  v1::ApplyLoadsResponse resp;
  Status s = CallNumbered(
      "ApplyLoads", [&]() -> const Client::Channel& { return *channel_; },
      [&](const Client::Channel& c, grpc::ClientContext* ctx) { return c.stub->ApplyLoads(ctx, req, &resp); },
      [&](const std::string& owner) {
        VTIM_RETURN_IF_ERROR(MoveTo(owner));
        req.set_session(id_);
        return Status::Ok();
      });
  if (!s.ok()) return Numbered(previous, std::move(s));
  FromProto(resp, result);
  return Status::Ok();
}

Status Session::EndStream() {
  stream_owner_.clear();
  if (!stream_) return Status::Ok();
  stream_->call->WritesDone();
  const grpc::Status g = stream_->call->Finish();
  stream_owner_ = TileOwner(*stream_->context, g);
  Status s = FromGrpc("StreamWheels", g);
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
