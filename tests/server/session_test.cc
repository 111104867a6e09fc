// Sessions and steps on a real server over a real database: ruts made by one client
// are there for another and after a restart; bad steps are refused and change nothing.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <cmath>
#include <map>
#include <thread>

#include "demo_terrain.h"
#include "support/demo_database.h"
#include "support/temp_dir.h"
#include "vtim/db/store.h"
#include "vtim/server/server.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim {
namespace {

using testing::TempDir;

class SessionTest : public ::testing::Test {
 protected:
  void SetUp() override {
    db_ = dir_.File("demo.sqlite");
    ASSERT_TRUE(testing::MakeDemoDatabase(db_).ok());
    Start();
  }
  void TearDown() override { Stop(); }
  void Start() {
    ServerOptions o;
    o.db_path = db_;
    o.listen = "127.0.0.1:0";
    o.checkpoint_interval_s = 0;  // the tests call Checkpoint
    auto s = Server::Start(o);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    server_ = std::move(s).value();
    stub_ = v1::Terrain::NewStub(grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials()));
  }
  void Stop() {
    if (!server_) return;
    server_->Shutdown();
    server_->Wait();
    server_.reset();
  }
  // A coarse tire (12 rings x 72 elements) keeps each CPU step short.
  static v1::TireSpec CoarseTire() {
    v1::TireSpec t;
    t.set_preset("paper");
    t.set_rings(12);
    t.set_elements(72);
    t.set_radial_stiffness(400.0 * 5 * 2.5);
    return t;
  }
  std::string Open(int wheels = 1, double timeout = 30) {
    v1::OpenSessionRequest req;
    req.set_name("test vehicle");
    req.set_terrain("demo");
    req.set_idle_timeout_s(timeout);
    for (int i = 0; i < wheels; ++i) *req.add_wheels()->mutable_tire() = CoarseTire();
    v1::OpenSessionResponse resp;
    grpc::ClientContext ctx;
    grpc::Status s = stub_->OpenSession(&ctx, req, &resp);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return resp.session();
  }
  // A wheel resting 3 cm into the ground at (x, y) of the demo terrain.
  v1::StepWheelsRequest Resting(const std::string& session, double x, double y, double dt = 0.05) {
    v1::StepWheelsRequest req;
    req.set_session(session);
    req.set_dt(dt);
    v1::WheelState* w = req.add_wheels();
    w->set_x(x);
    w->set_y(y);
    w->set_z(Height(x, y) + 0.4572 - 0.03);
    w->set_qw(1);
    return req;
  }
  double Height(double x, double y, double* change = nullptr) {
    v1::QueryRequest q;
    q.set_terrain("demo");
    q.add_x(x);
    q.add_y(y);
    v1::QueryResponse r;
    grpc::ClientContext ctx;
    EXPECT_TRUE(stub_->Query(&ctx, q, &r).ok());
    if (change) *change = r.height_change(0);
    return r.height(0);
  }
  uint64_t Steps() {
    grpc::ClientContext ctx;
    v1::Stats s;
    EXPECT_TRUE(stub_->GetStats(&ctx, v1::GetStatsRequest(), &s).ok());
    return s.steps();
  }
  grpc::Status Step(const v1::StepWheelsRequest& req, v1::StepWheelsResponse* resp) {
    grpc::ClientContext ctx;
    return stub_->StepWheels(&ctx, req, resp);
  }

  TempDir dir_;
  std::string db_;
  std::unique_ptr<Server> server_;
  std::unique_ptr<v1::Terrain::Stub> stub_;
};

TEST_F(SessionTest, ARutDrivenAcrossTheTerrainStaysForAnotherClientAndAfterARestart) {
  // A two-wheel axle rolls 0.8 m east at 2 m/s, 2 cm per 10 ms step.
  v1::OpenSessionRequest open;
  open.set_name("axle");
  open.set_terrain("demo");
  *open.add_wheels()->mutable_tire() = CoarseTire();
  *open.add_wheels()->mutable_tire() = CoarseTire();
  v1::OpenSessionResponse opened;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->OpenSession(&ctx, open, &opened).ok());
  }
  v1::StepWheelsResponse resp;
  for (int k = 0; k < 40; ++k) {
    v1::StepWheelsRequest req;
    req.set_session(opened.session());
    req.set_dt(0.01);
    for (double y : {40.0, 41.8}) {
      const double x = 60 + 0.02 * k;
      v1::WheelState* w = req.add_wheels();
      w->set_x(x);
      w->set_y(y);
      w->set_z(tools::DemoBaseHeight(x, y) + 0.4572 - 0.03);
      w->set_qw(1);
      w->set_vx(2.0);
      w->set_wy(2.0 / 0.43);
    }
    ASSERT_TRUE(Step(req, &resp).ok());
    EXPECT_EQ(resp.step(), uint64_t(k + 1));
  }
  ASSERT_EQ(resp.wheels_size(), 2);
  EXPECT_GT(resp.wheels(0).fz(), 500.0);
  EXPECT_GT(resp.wheels(1).sinkage(), 0.0);
  EXPECT_GT(resp.wheels(0).contacts(), 0u);
  EXPECT_GT(resp.energy(), 0.0);
  // A second client sees both ruts along the whole track.
  auto other = v1::Terrain::NewStub(grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials()));
  v1::QueryRequest q;
  q.set_terrain("demo");
  for (double x : {60.1, 60.4, 60.7}) {
    for (double y : {40.0, 41.8, 45.0}) {
      q.add_x(x);
      q.add_y(y);
    }
  }
  v1::QueryResponse r;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(other->Query(&ctx, q, &r).ok());
  }
  for (int i = 0; i < q.x_size(); ++i) {
    if (q.y(i) == 45.0) {
      EXPECT_EQ(r.height_change(i), 0.0f) << "beside the track";
    } else {
      EXPECT_LT(r.height_change(i), -1e-4f) << "in the rut at " << q.x(i) << ", " << q.y(i);
    }
    EXPECT_NEAR(r.height(i), r.undisturbed_height(i) + r.height_change(i), 1e-6);
  }
  // Checkpoint, restart: the ruts are in the database.
  grpc::ClientContext cctx;
  v1::CheckpointResponse cp;
  ASSERT_TRUE(stub_->Checkpoint(&cctx, v1::CheckpointRequest(), &cp).ok());
  EXPECT_EQ(cp.step(), 40u);
  EXPECT_GT(cp.tiles_written(), 0u);
  Stop();
  Start();
  v1::QueryResponse again;
  grpc::ClientContext ctx;
  ASSERT_TRUE(stub_->Query(&ctx, q, &again).ok());
  for (int i = 0; i < q.x_size(); ++i) EXPECT_FLOAT_EQ(again.height_change(i), r.height_change(i));
}

TEST_F(SessionTest, ACleanShutdownKeepsStepsWithoutACheckpoint) {
  const std::string session = Open();
  v1::StepWheelsResponse resp;
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(Step(Resting(session, 80, 80), &resp).ok());
  double change = 0;
  Height(80, 80, &change);
  ASSERT_LT(change, 0.0);
  Stop();  // no Checkpoint call: the shutdown writes the dirty tiles
  Start();
  double after = 0;
  Height(80, 80, &after);
  EXPECT_FLOAT_EQ(float(after), float(change));
}

TEST_F(SessionTest, StreamingStepsAnswerEachMessageInOrder) {
  const std::string session = Open();
  grpc::ClientContext ctx;
  auto stream = stub_->StreamWheels(&ctx);
  for (uint64_t k = 1; k <= 20; ++k) {
    v1::StepWheelsRequest req = Resting(session, 100, 100, 0.01);
    req.set_sequence(k);
    ASSERT_TRUE(stream->Write(req));
    v1::StepWheelsResponse resp;
    ASSERT_TRUE(stream->Read(&resp));
    EXPECT_EQ(resp.sequence(), k);
    EXPECT_EQ(resp.step(), k);
    EXPECT_GT(resp.wheels(0).fz(), 0.0);
  }
  stream->WritesDone();
  EXPECT_TRUE(stream->Finish().ok());
}

TEST_F(SessionTest, ApplyLoadsCompactsTheSoilUnderThem) {
  const std::string session = Open(0);
  v1::ApplyLoadsRequest req;
  req.set_session(session);
  req.set_dt(0.1);
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 4; ++i) {
      v1::SurfaceLoad* l = req.add_loads();
      l->set_x(150 + 0.05 * i);
      l->set_y(50 + 0.05 * j);
      l->set_area(0.0025);
      l->set_fz(0.0025 * 400e3);
    }
  }
  v1::ApplyLoadsResponse resp;
  for (int k = 0; k < 10; ++k) {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->ApplyLoads(&ctx, req, &resp).ok());
  }
  ASSERT_EQ(resp.loads_size(), 16);
  EXPECT_GT(resp.loads(5).sinkage(), 0.0);
  EXPECT_GT(resp.compacted_volume(), 0.0);
  double change = 0;
  Height(150.075, 50.075, &change);
  EXPECT_LT(change, -1e-4);
}

TEST_F(SessionTest, BadStepsAreRefusedNamingTheFieldAndChangeNothing) {
  const std::string session = Open();
  v1::StepWheelsResponse resp;
  auto refused = [&](v1::StepWheelsRequest req, grpc::StatusCode code, const std::string& words) {
    grpc::Status s = Step(req, &resp);
    EXPECT_EQ(s.error_code(), code) << s.error_message();
    EXPECT_NE(s.error_message().find(words), std::string::npos) << s.error_message();
  };
  v1::StepWheelsRequest req = Resting(session, 60, 60);
  req.set_dt(std::nan(""));
  refused(req, grpc::StatusCode::INVALID_ARGUMENT, "dt");
  req.set_dt(0);
  refused(req, grpc::StatusCode::INVALID_ARGUMENT, "dt");
  req.set_dt(-0.01);
  refused(req, grpc::StatusCode::INVALID_ARGUMENT, "dt");
  req.set_dt(50);
  refused(req, grpc::StatusCode::INVALID_ARGUMENT, "(0, 1]");
  req = Resting(session, 60, 60);
  req.set_session("nobody");
  refused(req, grpc::StatusCode::NOT_FOUND, "session");
  req = Resting(session, 60, 60);
  req.add_wheels()->set_qw(1);
  refused(req, grpc::StatusCode::INVALID_ARGUMENT, "2 given, the session has 1");
  req = Resting(session, 60, 60);
  req.mutable_wheels(0)->set_x(INFINITY);
  refused(req, grpc::StatusCode::INVALID_ARGUMENT, "wheels[0]");
  req = Resting(session, 60, 60);
  req.mutable_wheels(0)->set_qw(0);
  refused(req, grpc::StatusCode::INVALID_ARGUMENT, "quaternion");
  req = Resting(session, 60, 60);
  req.mutable_wheels(0)->set_x(5000);
  refused(req, grpc::StatusCode::OUT_OF_RANGE, "outside terrain 'demo'");
  EXPECT_EQ(Steps(), 0u) << "no refused step was applied";
  double change = 0;
  Height(60, 60, &change);
  EXPECT_EQ(change, 0.0);

  // Opening: too many wheels, a bad tire, an unknown terrain.
  v1::OpenSessionRequest open;
  open.set_terrain("demo");
  for (int i = 0; i < 65; ++i) open.add_wheels();
  v1::OpenSessionResponse o;
  grpc::ClientContext c1;
  EXPECT_EQ(stub_->OpenSession(&c1, open, &o).error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  open.clear_wheels();
  open.add_wheels()->mutable_tire()->set_radius(-1);
  grpc::ClientContext c2;
  grpc::Status s = stub_->OpenSession(&c2, open, &o);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("wheels[0].tire: radius"), std::string::npos) << s.error_message();
  open.clear_wheels();
  open.set_terrain("mars");
  grpc::ClientContext c3;
  EXPECT_EQ(stub_->OpenSession(&c3, open, &o).error_code(), grpc::StatusCode::NOT_FOUND);

  // Loads: too many, outside, and a bad field.
  v1::ApplyLoadsRequest loads;
  loads.set_session(session);
  loads.set_dt(0.01);
  v1::SurfaceLoad* l = loads.add_loads();
  l->set_x(60);
  l->set_y(60);
  l->set_area(0.01);
  l->set_fz(-5);
  v1::ApplyLoadsResponse lr;
  grpc::ClientContext c4;
  s = stub_->ApplyLoads(&c4, loads, &lr);
  EXPECT_EQ(s.error_code(), grpc::StatusCode::INVALID_ARGUMENT);
  EXPECT_NE(s.error_message().find("loads[0].fz"), std::string::npos) << s.error_message();
  l->set_fz(100);
  l->set_x(-40);
  grpc::ClientContext c5;
  EXPECT_EQ(stub_->ApplyLoads(&c5, loads, &lr).error_code(), grpc::StatusCode::OUT_OF_RANGE);
  EXPECT_EQ(Steps(), 0u);
}

TEST_F(SessionTest, ResetToASnapshotBringsItsRutBackForEveryone) {
  const std::string session = Open();
  v1::StepWheelsResponse resp;
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(Step(Resting(session, 60, 40), &resp).ok());
  double at_snapshot = 0;
  Height(60, 40, &at_snapshot);
  ASSERT_LT(at_snapshot, 0.0);
  v1::CreateSnapshotRequest create;
  create.set_terrain("demo");
  create.set_name("after five steps");
  v1::CreateSnapshotResponse cr;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->CreateSnapshot(&ctx, create, &cr).ok());
  }
  {
    grpc::ClientContext ctx;
    EXPECT_EQ(stub_->CreateSnapshot(&ctx, create, &cr).error_code(), grpc::StatusCode::ALREADY_EXISTS);
  }
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(Step(Resting(session, 60, 40), &resp).ok());
  double deeper = 0;
  Height(60, 40, &deeper);
  ASSERT_LT(deeper, at_snapshot);
  v1::ResetToSnapshotRequest reset;
  reset.set_terrain("demo");
  reset.set_name("after five steps");
  v1::ResetToSnapshotResponse rr;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->ResetToSnapshot(&ctx, reset, &rr).ok());
  }
  double back = 0;
  Height(60, 40, &back);
  EXPECT_FLOAT_EQ(float(back), float(at_snapshot));
  reset.set_name("pristine");
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->ResetToSnapshot(&ctx, reset, &rr).ok());
  }
  Height(60, 40, &back);
  EXPECT_EQ(back, 0.0);
  // The reset is in the database: a restarted server agrees.
  Stop();
  Start();
  Height(60, 40, &back);
  EXPECT_EQ(back, 0.0);
  v1::ListSnapshotsRequest list;
  list.set_terrain("demo");
  v1::ListSnapshotsResponse lr;
  grpc::ClientContext ctx;
  ASSERT_TRUE(stub_->ListSnapshots(&ctx, list, &lr).ok());
  ASSERT_EQ(lr.snapshots_size(), 2);
  EXPECT_EQ(lr.snapshots(0).name(), "pristine");
  EXPECT_EQ(lr.snapshots(1).name(), "after five steps");
  reset.set_name("no such snapshot");
  grpc::ClientContext c2;
  EXPECT_EQ(stub_->ResetToSnapshot(&c2, reset, &rr).error_code(), grpc::StatusCode::NOT_FOUND);
}

TEST_F(SessionTest, ReadRegionStreamsTheSoilStateWhereLoadsHaveBeen) {
  const std::string session = Open();
  v1::StepWheelsResponse resp;
  for (int k = 0; k < 5; ++k) ASSERT_TRUE(Step(Resting(session, 60, 40), &resp).ok());
  v1::ReadRegionRequest req;
  req.set_terrain("demo");
  req.mutable_box()->set_min_x(59);
  req.mutable_box()->set_min_y(39);
  req.mutable_box()->set_max_x(61);
  req.mutable_box()->set_max_y(41);
  grpc::ClientContext ctx;
  auto reader = stub_->ReadRegion(&ctx, req);
  v1::RegionTile tile;
  int tiles = 0;
  size_t columns = 0;
  float deepest = 0, densest = 0;
  double energy = 0;
  while (reader->Read(&tile)) {
    ++tiles;
    const size_t n = size_t(tile.columns_x()) * tile.columns_y();
    ASSERT_EQ(size_t(tile.height_change_size()), n);
    ASSERT_EQ(size_t(tile.density_size()), n * tile.layers());
    EXPECT_EQ(tile.layers(), uint32_t(tools::kDemoLayers));
    columns += n;
    for (float h : tile.height_change()) deepest = std::min(deepest, h);
    for (float d : tile.density()) densest = std::max(densest, d);
    for (float e : tile.energy()) energy += e;
  }
  ASSERT_TRUE(reader->Finish().ok());
  EXPECT_GE(tiles, 1);
  EXPECT_EQ(columns, 20u * 20u);  // 2 m x 2 m at 10 cm
  double change = 0;
  Height(60, 40, &change);
  EXPECT_LE(deepest, change + 1e-7);  // the query interpolates between columns
  EXPECT_LT(deepest, 0.0f);
  EXPECT_GT(densest, 1000.0f);
  EXPECT_GT(energy, 0.0);
  // Far from the wheel: nothing to send.
  req.mutable_box()->set_min_x(300);
  req.mutable_box()->set_max_x(301);
  grpc::ClientContext c2;
  auto empty = stub_->ReadRegion(&c2, req);
  EXPECT_FALSE(empty->Read(&tile));
  EXPECT_TRUE(empty->Finish().ok());
  req.mutable_box()->set_max_x(NAN);
  grpc::ClientContext c3;
  auto bad = stub_->ReadRegion(&c3, req);
  EXPECT_FALSE(bad->Read(&tile));
  EXPECT_EQ(bad->Finish().error_code(), grpc::StatusCode::INVALID_ARGUMENT);
}

TEST_F(SessionTest, AnIdleSessionExpiresAndClosedOnesAreGone) {
  const std::string idle = Open(1, 0.3);
  std::this_thread::sleep_for(std::chrono::milliseconds(900));
  v1::StepWheelsResponse resp;
  EXPECT_EQ(Step(Resting(idle, 60, 60), &resp).error_code(), grpc::StatusCode::NOT_FOUND);
  const std::string closed = Open();
  v1::CloseSessionRequest c;
  c.set_session(closed);
  v1::CloseSessionResponse cr;
  grpc::ClientContext ctx;
  ASSERT_TRUE(stub_->CloseSession(&ctx, c, &cr).ok());
  EXPECT_EQ(Step(Resting(closed, 60, 60), &resp).error_code(), grpc::StatusCode::NOT_FOUND);
}

// The session table of the database, read beside the running server (read-only).
std::map<std::string, SessionRecord> RecordedSessions(const std::string& db) {
  StoreOptions ro;
  ro.read_only = true;
  std::map<std::string, SessionRecord> out;
  StatusOr<std::unique_ptr<Store>> store = Store::Open(db, ro);
  EXPECT_TRUE(store.ok()) << store.status().ToString();
  if (!store.ok()) return out;
  StatusOr<TerrainInfo> demo = (*store)->FindTerrain("demo");
  std::vector<SessionRecord> list;
  EXPECT_TRUE((*store)->ListSessions(demo->grid.terrain, &list).ok());
  for (const SessionRecord& r : list) out[r.id] = r;
  return out;
}

TEST_F(SessionTest, SessionsAreRecordedAtCheckpointsWhenTheyCloseOrExpireAndWhenTheServerStops) {
  // A one-wheel session: three steps, then a checkpoint records it as open.
  const std::string driven = Open();
  double energy = 0;
  v1::StepWheelsResponse resp;
  for (int k = 0; k < 3; ++k) {
    ASSERT_TRUE(Step(Resting(driven, 70, 70), &resp).ok());
    energy += resp.energy();
  }
  ASSERT_GT(energy, 0.0);
  EXPECT_TRUE(RecordedSessions(db_).empty()) << "nothing is written before a checkpoint";
  {
    grpc::ClientContext ctx;
    v1::CheckpointResponse cp;
    ASSERT_TRUE(stub_->Checkpoint(&ctx, v1::CheckpointRequest(), &cp).ok());
  }
  std::map<std::string, SessionRecord> r = RecordedSessions(db_);
  ASSERT_EQ(r.count(driven), 1u);
  EXPECT_EQ(r[driven].client_name, "test vehicle");
  EXPECT_EQ(r[driven].wheels, 1);
  EXPECT_EQ(r[driven].steps, 3);
  EXPECT_NEAR(r[driven].energy, energy, 1e-9 * energy);
  EXPECT_EQ(r[driven].opened_utc.size(), 20u) << r[driven].opened_utc;  // 2026-12-12T13:22:02Z
  EXPECT_TRUE(r[driven].closed_utc.empty());
  EXPECT_TRUE(r[driven].end_reason.empty());

  // One more step, then CloseSession writes the record at once, closed.
  ASSERT_TRUE(Step(Resting(driven, 70, 70), &resp).ok());
  energy += resp.energy();
  {
    v1::CloseSessionRequest c;
    c.set_session(driven);
    v1::CloseSessionResponse cr;
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->CloseSession(&ctx, c, &cr).ok());
  }
  r = RecordedSessions(db_);
  EXPECT_EQ(r[driven].steps, 4);
  EXPECT_NEAR(r[driven].energy, energy, 1e-9 * energy);
  EXPECT_EQ(r[driven].end_reason, "closed");
  EXPECT_GE(r[driven].closed_utc, r[driven].opened_utc);

  // A session of ApplyLoads steps that expires: its record is written when it does.
  const std::string idle = Open(0, 0.3);
  v1::ApplyLoadsRequest req;
  req.set_session(idle);
  req.set_dt(0.1);
  v1::SurfaceLoad* l = req.add_loads();
  l->set_x(90);
  l->set_y(90);
  l->set_area(0.01);
  l->set_fz(0.01 * 300e3);
  v1::ApplyLoadsResponse applied;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub_->ApplyLoads(&ctx, req, &applied).ok());
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(900));
  r = RecordedSessions(db_);
  ASSERT_EQ(r.count(idle), 1u);
  EXPECT_EQ(r[idle].end_reason, "expired");
  EXPECT_EQ(r[idle].steps, 1);
  EXPECT_EQ(r[idle].wheels, 0);
  EXPECT_NEAR(r[idle].energy, applied.vertical_energy() + applied.horizontal_energy(), 1e-9);

  // A session open when the server stops is recorded as ended by the stop.
  const std::string open = Open(2);
  Stop();
  r = RecordedSessions(db_);
  ASSERT_EQ(r.size(), 3u);
  EXPECT_EQ(r[open].end_reason, "server stopped");
  EXPECT_EQ(r[open].steps, 0);
  EXPECT_EQ(r[open].wheels, 2);
  EXPECT_FALSE(r[open].closed_utc.empty());
}

}  // namespace
}  // namespace vtim
