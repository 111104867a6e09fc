// Request messages into the server's handlers. The first byte of an input picks a
// method of vtim.v1.Terrain, the rest is parsed as that method's request message, and
// the real TerrainService handler answers it in-process, over a real database made
// once per process in a temporary folder (a small synthetic terrain with a NURBS
// patch, a soil grid and a snapshot). Unary handlers are called directly; ReadRegion
// and StreamWheels, which need gRPC's stream objects, through an in-process channel
// to a gRPC server that holds the same service.
//
// Every call must return a status, in time (a call through the channel that passes
// its deadline aborts), and an answer of the promised shape with finite numbers. A
// request whose `session` is empty goes to the session this target keeps open (two
// small wheels), so that steps and loads reach the engine; sessions an input opens
// are closed after it. At exit the database must pass SQLite's integrity check.
#include <google/protobuf/stubs/logging.h>
#include <grpcpp/grpcpp.h>

#include <cmath>
#include <cstdlib>
#include <memory>

#include "fuzz_support.h"
#include "sessions.h"
#include "support/synthetic.h"
#include "support/temp_dir.h"
#include "terrain_import.h"
#include "terrain_service.h"
#include "vtim/db/store.h"
#include "vtim/tile/nurbs_patch.h"

namespace vtim::fuzz {
namespace {

constexpr const char* kTerrain = "fuzz";  // the seeds name it
constexpr int kFixtureWheels = 2;
constexpr auto kCallDeadline = std::chrono::seconds(8);  // below libFuzzer's -timeout=10

enum Method : uint8_t {
  kListTerrains, kGetTerrainInfo, kQuery, kGetStats, kOpenSession, kCloseSession, kStepWheels, kStreamWheels,
  kApplyLoads, kCheckpoint, kCreateSnapshot, kListSnapshots, kResetToSnapshot, kReadRegion, kMethods
};

// A bicubic bump of 4 m, 10 cm high, over local [6, 10] x [6, 10].
NurbsPatch Bump() {
  NurbsPatch p;
  const int n = 5;
  p.header = NurbsPatchHeader{3, 3, n, n, 6.0f, 6.0f, 10.0f, 10.0f};
  const std::vector<float> knots = {0, 0, 0, 0, 0.5f, 1, 1, 1, 1};
  p.data = knots;
  p.data.insert(p.data.end(), knots.begin(), knots.end());
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      p.data.push_back(i == 2 && j == 2 ? 0.1f : 0.0f);
      p.data.push_back(1.0f);
    }
  }
  return p;
}

// 20 m x 20 m at 0.5 m (tiles of 16 cells), origin (1000, 2000), z_reference 50;
// soil columns of 0.1 m, 12 layers of 5 cm.
Status MakeDatabase(const std::string& path) {
  StoreOptions o;
  o.create_if_missing = true;
  StatusOr<std::unique_ptr<Store>> store = Store::Open(path, o);
  if (!store.ok()) return store.status();
  TerrainInfo info = testing::MakeInfo(kTerrain, 41, 41, 0.5);
  const TerrainRasters rasters =
      testing::MakeRasters(info.grid, [](double x, double y) { return 0.3 * std::sin(0.4 * x) + 0.02 * y; });
  VTIM_RETURN_IF_ERROR(tools::WriteNewTerrain(store->get(), &info, rasters));
  VTIM_RETURN_IF_ERROR((*store)->SetSoilGrid(info.grid.terrain, 0.1, std::vector<double>(12, 0.05)));
  NurbsPatch bump = Bump();
  VTIM_RETURN_IF_ERROR((*store)->AddNurbsPatch(info.grid.terrain, &bump));
  return (*store)->CreateSnapshot(info.grid.terrain, "seeded");
}

bool Finite(double v) { return std::isfinite(v); }

// The server's parts, as vtim::Server assembles them, without a listening port.
class Fixture {
 public:
  Fixture() {
    db_ = dir_.File("fuzz.sqlite");
    Status s = MakeDatabase(db_);
    if (!s.ok()) Fail("making the database: " + s.ToString());
    StatusOr<std::unique_ptr<Store>> store = Store::Open(db_);
    if (!store.ok()) Fail("opening the database: " + store.status().ToString());
    store_ = std::move(store).value();
    EngineOptions eo;
    eo.max_query_points = 4096;
    eo.step_threads = 1;
    StatusOr<std::unique_ptr<Engine>> engine = MakeEngine(Backend::kCpu, store_.get(), eo);
    if (!engine.ok()) Fail("making the engine: " + engine.status().ToString());
    engine_ = std::move(engine).value();
    Store* st = store_.get();
    sessions_ = std::make_unique<SessionTable>(
        [st](const std::vector<SessionRecord>& records) { return st->RecordSessions(records); });
    service_ = std::make_unique<TerrainService>(engine_.get(), sessions_.get(), eo.max_query_points,
                                                64);  // --max-inflight-steps' default
    grpc::ServerBuilder builder;
    builder.RegisterService(service_.get());
    server_ = builder.BuildAndStart();
    if (!server_) Fail("starting the in-process gRPC server");
    stub_ = v1::Terrain::NewStub(server_->InProcessChannel(grpc::ChannelArguments()));
    EnsureSession();
  }

  // Stops everything as vtim::Server does, then checks the file.
  ~Fixture() {
    stub_.reset();
    server_->Shutdown();
    server_->Wait();
    Status s = engine_->Checkpoint();
    if (!s.ok()) Fail("final checkpoint: " + s.ToString());
    sessions_->CloseAll("fuzzing stopped");
    s = sessions_->Persist();
    if (!s.ok()) Fail("recording sessions: " + s.ToString());
    server_.reset();
    service_.reset();
    sessions_.reset();
    engine_.reset();
    store_.reset();
    StatusOr<std::unique_ptr<Store>> store = Store::Open(db_);
    if (!store.ok()) Fail("reopening the database: " + store.status().ToString());
    s = (*store)->CheckIntegrity();
    if (!s.ok()) Fail("the database fails its integrity check: " + s.ToString());
    std::fprintf(stderr, "vtim fuzz: %s passes PRAGMA integrity_check\n", db_.c_str());
  }

  // The session requests with an empty `session` go to.
  const std::string& EnsureSession() {
    if (!session_.empty() && sessions_->Touch(session_).ok()) return session_;
    v1::OpenSessionRequest req;
    req.set_name("fuzz fixture");
    req.set_terrain(kTerrain);
    req.set_idle_timeout_s(3600);
    for (int i = 0; i < kFixtureWheels; ++i) {
      v1::TireSpec* t = req.add_wheels()->mutable_tire();
      t->set_rings(2);
      t->set_elements(16);
    }
    v1::OpenSessionResponse resp;
    grpc::ServerContext ctx;
    grpc::Status s = service_->OpenSession(&ctx, &req, &resp);
    if (!s.ok()) Fail("opening the fixture's session: " + s.error_message());
    session_ = resp.session();
    return session_;
  }

  void Run(Method method, const uint8_t* data, size_t size);

 private:
  template <typename Request>
  bool Parse(const uint8_t* data, size_t size, Request* req) {
    return req->ParseFromArray(data, int(size));
  }
  template <typename Request>
  void DefaultSession(Request* req) {
    if (req->session().empty()) req->set_session(EnsureSession());
  }
  void CheckStep(const v1::StepWheelsRequest& req, const v1::StepWheelsResponse& resp);
  void CheckLoads(const v1::ApplyLoadsRequest& req, const v1::ApplyLoadsResponse& resp);

  testing::TempDir dir_;
  std::string db_;
  std::unique_ptr<Store> store_;
  std::unique_ptr<Engine> engine_;
  std::unique_ptr<SessionTable> sessions_;
  std::unique_ptr<TerrainService> service_;
  std::unique_ptr<grpc::Server> server_;
  std::unique_ptr<v1::Terrain::Stub> stub_;
  std::string session_;
};

// A status from a handler: a code gRPC defines, and OK or a message.
void CheckStatus(const grpc::Status& s, const char* method) {
  const int code = int(s.error_code());
  if (code < 0 || code > int(grpc::StatusCode::UNAUTHENTICATED)) {
    Fail(std::string(method) + ": status code " + std::to_string(code));
  }
  if (s.error_code() == grpc::StatusCode::DEADLINE_EXCEEDED) Fail(std::string(method) + ": the call hung");
  if (s.error_code() == grpc::StatusCode::INTERNAL || s.error_code() == grpc::StatusCode::UNKNOWN) {
    Fail(std::string(method) + ": " + s.error_message() + " (INTERNAL or UNKNOWN: a bug, not a refusal)");
  }
  if (!s.ok() && s.error_message().empty()) Fail(std::string(method) + ": refused without a message");
}

void Fixture::CheckStep(const v1::StepWheelsRequest& req, const v1::StepWheelsResponse& resp) {
  if (resp.wheels_size() != req.wheels_size() || resp.sequence() != req.sequence()) {
    Fail("StepWheels: an answer of " + std::to_string(resp.wheels_size()) + " wheels to " +
         std::to_string(req.wheels_size()));
  }
  for (const v1::WheelOutput& w : resp.wheels()) {
    for (double v : {w.fx(), w.fy(), w.fz(), w.mx(), w.my(), w.mz(), w.sinkage(), w.contact_area(),
                     w.slip_velocity(), w.energy(), w.power()}) {
      if (!Finite(v)) Fail("StepWheels: a wheel output that is not finite");
    }
  }
  if (!Finite(resp.energy()) || !Finite(resp.power())) Fail("StepWheels: energy or power not finite");
}

void Fixture::CheckLoads(const v1::ApplyLoadsRequest& req, const v1::ApplyLoadsResponse& resp) {
  if (resp.loads_size() != req.loads_size()) Fail("ApplyLoads: not one answer per load");
  for (const v1::LoadOutput& l : resp.loads()) {
    for (double v : {l.sinkage(), l.vertical_energy(), l.horizontal_energy(), l.power(), l.shear_force(),
                     l.bulldozing_force()}) {
      if (!Finite(v)) Fail("ApplyLoads: a load output that is not finite");
    }
  }
  for (double v : {resp.vertical_energy(), resp.horizontal_energy(), resp.power(), resp.compacted_volume(),
                   resp.bulldozed_volume(), resp.max_sinkage(), resp.max_stress()}) {
    if (!Finite(v)) Fail("ApplyLoads: a total that is not finite");
  }
}

void Fixture::Run(Method method, const uint8_t* data, size_t size) {
  grpc::ServerContext ctx;
  switch (method) {
    case kListTerrains: {
      v1::ListTerrainsRequest req;
      v1::ListTerrainsResponse resp;
      if (!Parse(data, size, &req)) return;
      CheckStatus(service_->ListTerrains(&ctx, &req, &resp), "ListTerrains");
      return;
    }
    case kGetTerrainInfo: {
      v1::GetTerrainInfoRequest req;
      v1::TerrainInfo resp;
      if (!Parse(data, size, &req)) return;
      CheckStatus(service_->GetTerrainInfo(&ctx, &req, &resp), "GetTerrainInfo");
      return;
    }
    case kQuery: {
      v1::QueryRequest req;
      v1::QueryResponse resp;
      if (!Parse(data, size, &req)) return;
      const grpc::Status s = service_->Query(&ctx, &req, &resp);
      CheckStatus(s, "Query");
      if (!s.ok()) return;
      const uint32_t fields = req.fields() == 0 ? kQueryAll : req.fields();
      const int n = req.x_size();
      auto expect = [&](uint32_t bit, int got, const char* what) {
        if (got != ((fields & bit) ? n : 0)) Fail(std::string("Query: ") + what + " has " + std::to_string(got) +
                                                  " values for " + std::to_string(n) + " points");
      };
      expect(kQueryHeight, resp.height_size(), "height");
      expect(kQueryUndisturbedHeight, resp.undisturbed_height_size(), "undisturbed_height");
      expect(kQueryHeightChange, resp.height_change_size(), "height_change");
      expect(kQueryNormal, resp.normal_z_size(), "normal_z");
      expect(kQueryRci, resp.rci_size(), "rci");
      expect(kQueryUscs, resp.uscs_size(), "uscs");
      expect(kQueryGroundFilled, resp.ground_filled_size(), "ground_filled");
      for (double h : resp.height()) {
        if (!Finite(h)) Fail("Query: a height that is not finite");
      }
      return;
    }
    case kGetStats: {
      v1::GetStatsRequest req;
      v1::Stats resp;
      if (!Parse(data, size, &req)) return;
      CheckStatus(service_->GetStats(&ctx, &req, &resp), "GetStats");
      return;
    }
    case kOpenSession: {
      v1::OpenSessionRequest req;
      v1::OpenSessionResponse resp;
      if (!Parse(data, size, &req)) return;
      const grpc::Status s = service_->OpenSession(&ctx, &req, &resp);
      CheckStatus(s, "OpenSession");
      if (!s.ok()) return;
      if (resp.elements_size() != req.wheels_size()) Fail("OpenSession: not one element count per wheel");
      if (!sessions_->Close(resp.session()).ok()) Fail("OpenSession: its session cannot be closed");
      return;
    }
    case kCloseSession: {
      v1::CloseSessionRequest req;
      v1::CloseSessionResponse resp;
      if (!Parse(data, size, &req)) return;
      DefaultSession(&req);
      CheckStatus(service_->CloseSession(&ctx, &req, &resp), "CloseSession");
      return;
    }
    case kStepWheels: {
      v1::StepWheelsRequest req;
      v1::StepWheelsResponse resp;
      if (!Parse(data, size, &req)) return;
      DefaultSession(&req);
      const grpc::Status s = service_->StepWheels(&ctx, &req, &resp);
      CheckStatus(s, "StepWheels");
      if (s.ok()) CheckStep(req, resp);
      return;
    }
    case kStreamWheels: {  // the request twice, then the end of the stream
      v1::StepWheelsRequest req;
      if (!Parse(data, size, &req)) return;
      DefaultSession(&req);
      grpc::ClientContext cctx;
      cctx.set_deadline(std::chrono::system_clock::now() + kCallDeadline);
      auto stream = stub_->StreamWheels(&cctx);
      for (int k = 0; k < 2; ++k) {
        if (!stream->Write(req)) break;
        v1::StepWheelsResponse resp;
        if (!stream->Read(&resp)) break;
        CheckStep(req, resp);
      }
      stream->WritesDone();
      v1::StepWheelsResponse extra;
      while (stream->Read(&extra)) CheckStep(req, extra);
      CheckStatus(stream->Finish(), "StreamWheels");
      return;
    }
    case kApplyLoads: {
      v1::ApplyLoadsRequest req;
      v1::ApplyLoadsResponse resp;
      if (!Parse(data, size, &req)) return;
      DefaultSession(&req);
      const grpc::Status s = service_->ApplyLoads(&ctx, &req, &resp);
      CheckStatus(s, "ApplyLoads");
      if (s.ok()) CheckLoads(req, resp);
      return;
    }
    case kCheckpoint: {
      v1::CheckpointRequest req;
      v1::CheckpointResponse resp;
      if (!Parse(data, size, &req)) return;
      CheckStatus(service_->Checkpoint(&ctx, &req, &resp), "Checkpoint");
      return;
    }
    case kCreateSnapshot: {
      v1::CreateSnapshotRequest req;
      v1::CreateSnapshotResponse resp;
      if (!Parse(data, size, &req)) return;
      CheckStatus(service_->CreateSnapshot(&ctx, &req, &resp), "CreateSnapshot");
      return;
    }
    case kListSnapshots: {
      v1::ListSnapshotsRequest req;
      v1::ListSnapshotsResponse resp;
      if (!Parse(data, size, &req)) return;
      CheckStatus(service_->ListSnapshots(&ctx, &req, &resp), "ListSnapshots");
      return;
    }
    case kResetToSnapshot: {
      v1::ResetToSnapshotRequest req;
      v1::ResetToSnapshotResponse resp;
      if (!Parse(data, size, &req)) return;
      CheckStatus(service_->ResetToSnapshot(&ctx, &req, &resp), "ResetToSnapshot");
      return;
    }
    case kReadRegion: {
      v1::ReadRegionRequest req;
      if (!Parse(data, size, &req)) return;
      grpc::ClientContext cctx;
      cctx.set_deadline(std::chrono::system_clock::now() + kCallDeadline);
      auto reader = stub_->ReadRegion(&cctx, req);
      v1::RegionTile tile;
      while (reader->Read(&tile)) {
        const size_t cells = size_t(tile.columns_x()) * tile.columns_y();
        if ((tile.height_change_size() != 0 && size_t(tile.height_change_size()) != cells) ||
            (tile.berm_size() != 0 && size_t(tile.berm_size()) != cells)) {
          Fail("ReadRegion: a tile whose arrays do not match its columns and layers");
        }
      }
      CheckStatus(reader->Finish(), "ReadRegion");
      return;
    }
    case kMethods:
      return;
  }
}

Fixture* fixture = nullptr;

void StopFixture() {
  delete fixture;
  fixture = nullptr;
}

}  // namespace
}  // namespace vtim::fuzz

extern "C" int LLVMFuzzerInitialize(int*, char***) {
  // Parsing mutated bytes logs every string field that is not UTF-8; the fuzzer's
  // output is for findings.
  google::protobuf::SetLogHandler([](google::protobuf::LogLevel, const char*, int, const std::string&) {});
  vtim::fuzz::fixture = new vtim::fuzz::Fixture();
  std::atexit(vtim::fuzz::StopFixture);
  return 0;
}

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace vtim::fuzz;
  if (size == 0) return 0;
  fixture->Run(Method(data[0] % kMethods), data + 1, size - 1);
  return 0;
}
