// Client: connecting (plaintext or TLS), and the calls that need no session.
#include <fstream>
#include <sstream>

#include "channel.h"
#include "convert.h"

namespace vtim::client {
namespace {

constexpr int kMaxReceiveBytes = 64 << 20;  // a ReadRegion tile or a 100,000-point Query fits

// Reads `file` into *text unless *text is given already. `what` names the option.
Status ReadFileInto(const char* what, const std::string& file, std::string* text, bool first_line) {
  if (file.empty() || !text->empty()) return Status::Ok();
  std::ifstream in(file, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  *text = s.str();
  if (first_line) *text = text->substr(0, text->find_first_of("\r\n"));
  if (!in || text->empty()) return Status::InvalidArgument(std::string(what) + " " + file + ": cannot read the file, or it is empty");
  return Status::Ok();
}

}  // namespace

Client::Client(std::shared_ptr<Channel> channel) : channel_(std::move(channel)) {}
Client::~Client() = default;

StatusOr<std::unique_ptr<Client>> Client::Connect(const std::string& address, const ConnectOptions& options) {
  StatusOr<std::shared_ptr<Channel>> channel = OpenChannel(address, options);
  if (!channel.ok()) return channel.status();
  return std::unique_ptr<Client>(new Client(std::move(channel).value()));
}

StatusOr<std::shared_ptr<Client::Channel>> OpenChannel(const std::string& address, const ConnectOptions& options) {
  ConnectOptions o = options;
  VTIM_RETURN_IF_ERROR(ReadFileInto("ca_file", o.ca_file, &o.ca_pem, false));
  VTIM_RETURN_IF_ERROR(ReadFileInto("token_file", o.token_file, &o.token, true));
  VTIM_RETURN_IF_ERROR(ReadFileInto("client_cert_file", o.client_cert_file, &o.client_cert_pem, false));
  VTIM_RETURN_IF_ERROR(ReadFileInto("client_key_file", o.client_key_file, &o.client_key_pem, false));
  const bool tls = !o.ca_pem.empty();
  if (!tls && !o.token.empty()) {
    return Status::InvalidArgument("a token needs TLS (ca_pem or ca_file): tokens are never sent in plaintext");
  }
  if (!(o.call_timeout_s > 0) || !(o.connect_timeout_s > 0)) {
    return Status::InvalidArgument("connect_timeout_s and call_timeout_s must be > 0 s");
  }
  if (o.step_retries < 0 || o.step_retries > 100 || !(o.retry_backoff_s >= 0) || o.retry_backoff_s > 60) {
    return Status::InvalidArgument("step_retries must be in [0, 100] and retry_backoff_s in [0, 60] s");
  }
  if (o.follow_owner < 0 || o.follow_owner > 100) return Status::InvalidArgument("follow_owner must be in [0, 100]");
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(kMaxReceiveBytes);
  // A server that comes back is found within a second (gRPC's default waits up to 2 min).
  args.SetInt(GRPC_ARG_INITIAL_RECONNECT_BACKOFF_MS, 100);
  args.SetInt(GRPC_ARG_MIN_RECONNECT_BACKOFF_MS, 100);
  args.SetInt(GRPC_ARG_MAX_RECONNECT_BACKOFF_MS, 1000);
  std::shared_ptr<grpc::ChannelCredentials> credentials = grpc::InsecureChannelCredentials();
  if (tls) {
    grpc::SslCredentialsOptions ssl;
    ssl.pem_root_certs = o.ca_pem;
    ssl.pem_cert_chain = o.client_cert_pem;
    ssl.pem_private_key = o.client_key_pem;
    credentials = grpc::SslCredentials(ssl);
    if (!o.token.empty()) {
      credentials = grpc::CompositeChannelCredentials(credentials, grpc::AccessTokenCredentials(o.token));
    }
  }
  auto channel = std::make_shared<Client::Channel>();
  channel->address = address;
  channel->options = o;
  channel->channel = grpc::CreateCustomChannel(address, credentials, args);
  channel->stub = v1::Terrain::NewStub(channel->channel);
  channel->call_timeout_s = o.call_timeout_s;
  channel->step_retries = o.step_retries;
  channel->retry_backoff_s = o.retry_backoff_s;
  // Ready, or a failure (connection refused: nothing listens there) ends the wait
  // before the deadline.
  const auto deadline =
      std::chrono::system_clock::now() + std::chrono::milliseconds(int64_t(o.connect_timeout_s * 1000));
  grpc::Channel& c = *channel->channel;
  for (grpc_connectivity_state state = c.GetState(true);; state = c.GetState(true)) {
    if (state == GRPC_CHANNEL_READY) return channel;
    const bool failed = state == GRPC_CHANNEL_TRANSIENT_FAILURE || state == GRPC_CHANNEL_SHUTDOWN;
    if (failed || !c.WaitForStateChange(state, deadline)) {
      std::ostringstream wait;
      wait << "no answer within " << o.connect_timeout_s << " s";
      return Status::IOError("cannot reach vtim-server at " + address + " (UNAVAILABLE: " +
                             (failed ? std::string("the connection failed") : wait.str()) +
                             "); is it running there, and does it serve " +
                             (tls ? "TLS with a certificate the CA signed?" : "plaintext (no CA was given)?"));
    }
  }
}

StatusOr<std::vector<TerrainInfo>> Client::ListTerrains() {
  v1::ListTerrainsResponse resp;
  auto ctx = channel_->Context();
  VTIM_RETURN_IF_ERROR(FromGrpc("ListTerrains", channel_->stub->ListTerrains(ctx.get(), {}, &resp)));
  std::vector<TerrainInfo> out;
  for (const v1::TerrainInfo& t : resp.terrains()) out.push_back(FromProto(t));
  return out;
}

StatusOr<TerrainInfo> Client::GetTerrainInfo(const std::string& terrain) {
  v1::GetTerrainInfoRequest req;
  req.set_terrain(terrain);
  v1::TerrainInfo info;
  auto ctx = channel_->Context();
  VTIM_RETURN_IF_ERROR(FromGrpc("GetTerrainInfo", channel_->stub->GetTerrainInfo(ctx.get(), req, &info)));
  return FromProto(info);
}

Status Client::Query(const std::string& terrain, const std::vector<double>& x, const std::vector<double>& y,
                     uint32_t fields, QueryResult* result) {
  v1::QueryRequest req;
  req.set_terrain(terrain);
  req.set_fields(fields);
  req.mutable_x()->Assign(x.begin(), x.end());
  req.mutable_y()->Assign(y.begin(), y.end());
  v1::QueryResponse resp;
  auto ctx = channel_->Context();
  VTIM_RETURN_IF_ERROR(FromGrpc("Query", channel_->stub->Query(ctx.get(), req, &resp)));
  FromProto(resp, result);
  return Status::Ok();
}

StatusOr<Stats> Client::GetStats() {
  v1::Stats s;
  auto ctx = channel_->Context();
  VTIM_RETURN_IF_ERROR(FromGrpc("GetStats", channel_->stub->GetStats(ctx.get(), {}, &s)));
  Stats out;
  out.backend = s.backend();
  out.steps = s.steps();
  out.sessions = s.sessions();
  out.durable_step = s.durable_step();
  out.write_error = s.write_error();
  return out;
}

StatusOr<std::vector<RegionTile>> Client::ReadRegion(const std::string& terrain, const Extent& box, uint32_t fields) {
  v1::ReadRegionRequest req;
  req.set_terrain(terrain);
  req.set_fields(fields);
  v1::Extent* b = req.mutable_box();
  b->set_min_x(box.min_x);
  b->set_min_y(box.min_y);
  b->set_max_x(box.max_x);
  b->set_max_y(box.max_y);
  auto ctx = channel_->Context();
  auto reader = channel_->stub->ReadRegion(ctx.get(), req);
  std::vector<RegionTile> out;
  v1::RegionTile tile;
  while (reader->Read(&tile)) out.push_back(FromProto(tile));
  VTIM_RETURN_IF_ERROR(FromGrpc("ReadRegion", reader->Finish()));
  return out;
}

StatusOr<uint64_t> Client::Checkpoint() {
  v1::CheckpointResponse resp;
  auto ctx = channel_->Context();
  VTIM_RETURN_IF_ERROR(FromGrpc("Checkpoint", channel_->stub->Checkpoint(ctx.get(), {}, &resp)));
  return uint64_t(resp.step());
}

Status Client::CreateSnapshot(const std::string& terrain, const std::string& name) {
  v1::CreateSnapshotRequest req;
  req.set_terrain(terrain);
  req.set_name(name);
  v1::CreateSnapshotResponse resp;
  auto ctx = channel_->Context();
  return FromGrpc("CreateSnapshot", channel_->stub->CreateSnapshot(ctx.get(), req, &resp));
}

StatusOr<std::vector<Snapshot>> Client::ListSnapshots(const std::string& terrain) {
  v1::ListSnapshotsRequest req;
  req.set_terrain(terrain);
  v1::ListSnapshotsResponse resp;
  auto ctx = channel_->Context();
  VTIM_RETURN_IF_ERROR(FromGrpc("ListSnapshots", channel_->stub->ListSnapshots(ctx.get(), req, &resp)));
  std::vector<Snapshot> out;
  for (const v1::Snapshot& s : resp.snapshots()) out.push_back({s.name(), s.version(), s.created_utc()});
  return out;
}

Status Client::ResetToSnapshot(const std::string& terrain, const std::string& name) {
  v1::ResetToSnapshotRequest req;
  req.set_terrain(terrain);
  req.set_name(name);
  v1::ResetToSnapshotResponse resp;
  auto ctx = channel_->Context();
  return FromGrpc("ResetToSnapshot", channel_->stub->ResetToSnapshot(ctx.get(), req, &resp));
}

StatusOr<std::unique_ptr<Session>> Client::OpenSession(const SessionOptions& options) {
  v1::OpenSessionResponse resp;
  auto ctx = channel_->Context();
  VTIM_RETURN_IF_ERROR(FromGrpc("OpenSession", channel_->stub->OpenSession(ctx.get(), ToProto(options), &resp)));
  std::vector<uint32_t> elements(resp.elements().begin(), resp.elements().end());
  elements.resize(options.wheels.size());
  return std::unique_ptr<Session>(new Session(channel_, resp.session(), std::move(elements), options));
}

}  // namespace vtim::client
