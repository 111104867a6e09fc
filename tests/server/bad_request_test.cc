// A catalogue of bad requests to every call that takes input (the Query cases of
// server_test.cc's BadQueriesAreRefusedNamingTheFieldAndTheServerGoesOn and the step
// cases of session_test.cc are not repeated): NaN and infinities, negative, tiny and
// huge dt, empty and oversized batches, wrong array lengths, unknown ids, coordinates
// far outside, a vehicle of 10,000 wheels. Each must be refused with its code and a
// message naming the field (and the bound), and leave the terrain as it was: the
// ground, the soil state, the step count and the sessions are compared after each.
#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <limits>

#include "support/demo_database.h"
#include "support/temp_dir.h"
#include "support/terrain_client.h"
#include "vtim/server/server.h"

namespace vtim {
namespace {

using testing::TempDir;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

struct Case {
  std::string what;
  std::function<grpc::Status()> call;
  grpc::StatusCode code;
  std::vector<std::string> words;  // each must be in the message
};

class BadRequestTest : public ::testing::Test {
 protected:
  void SetUp() override {
    db_ = dir_.File("demo.sqlite");
    ASSERT_TRUE(testing::MakeDemoDatabase(db_).ok());
    ServerOptions o;
    o.db_path = db_;
    o.listen = "127.0.0.1:0";
    o.checkpoint_interval_s = 0;
    auto s = Server::Start(o);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    server_ = std::move(s).value();
    stub_ = testing::Connect(server_->address());
    wheel_ = testing::OpenSession(stub_.get(), "one wheel");
    loads_ = testing::OpenSession(stub_.get(), "loads", 0);
    // Ground with ruts, so that "unchanged" means something.
    for (int k = 0; k < 5; ++k) ASSERT_TRUE(Step(Good(k)).ok());
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::ApplyLoadsResponse r;
    ASSERT_TRUE(stub_->ApplyLoads(&ctx, testing::LoadPatch(loads_, 101, 61), &r).ok());
    before_ = Now();
  }
  void TearDown() override {
    server_->Shutdown();
    server_->Wait();
  }

  v1::StepWheelsRequest Good(int k = 0) { return testing::RollingStep(wheel_, 100 + 0.01 * k, 60); }
  grpc::Status Step(const v1::StepWheelsRequest& req) {
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::StepWheelsResponse resp;
    return stub_->StepWheels(&ctx, req, &resp);
  }
  grpc::Status Loads(const v1::ApplyLoadsRequest& req) {
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::ApplyLoadsResponse resp;
    return stub_->ApplyLoads(&ctx, req, &resp);
  }
  grpc::Status Open(const v1::OpenSessionRequest& req) {
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::OpenSessionResponse resp;
    return stub_->OpenSession(&ctx, req, &resp);
  }
  grpc::Status Query(const v1::QueryRequest& req) {
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::QueryResponse resp;
    return stub_->Query(&ctx, req, &resp);
  }
  grpc::Status Region(double x0, double y0, double x1, double y1, uint32_t fields = 0,
                      const std::string& terrain = "demo", int* tiles = nullptr) {
    v1::ReadRegionRequest req;
    req.set_terrain(terrain);
    req.set_fields(fields);
    req.mutable_box()->set_min_x(x0);
    req.mutable_box()->set_min_y(y0);
    req.mutable_box()->set_max_x(x1);
    req.mutable_box()->set_max_y(y1);
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    auto reader = stub_->ReadRegion(&ctx, req);
    v1::RegionTile t;
    int n = 0;
    while (reader->Read(&t)) ++n;
    if (tiles) *tiles = n;
    return reader->Finish();
  }
  v1::OpenSessionRequest Vehicle(int wheels) {
    v1::OpenSessionRequest req;
    req.set_terrain("demo");
    for (int i = 0; i < wheels; ++i) *req.add_wheels()->mutable_tire() = testing::CoarseTire();
    return req;
  }
  v1::ApplyLoadsRequest OneLoad(double x = 100, double y = 60) {
    v1::ApplyLoadsRequest req = testing::LoadPatch(loads_, x, y);
    req.mutable_loads()->DeleteSubrange(1, req.loads_size() - 1);
    return req;
  }

  // Everything a refused request must leave as it was.
  struct State {
    testing::Surface ground;
    testing::Region soil;
    uint64_t steps = 0;
    uint32_t sessions = 0;
    int snapshots = 0;
  };
  State Now() {
    State s;
    s.ground = testing::QuerySurface(stub_.get(), 99.6, 59.6, 101.4, 61.4);
    s.soil = testing::ReadRegion(stub_.get(), 99, 59, 102, 62);
    v1::Stats stats;
    EXPECT_TRUE(testing::GetStats(stub_.get(), &stats).ok());
    s.steps = stats.steps();
    s.sessions = stats.sessions();
    v1::ListSnapshotsRequest list;
    list.set_terrain("demo");
    v1::ListSnapshotsResponse lr;
    grpc::ClientContext ctx;
    EXPECT_TRUE(stub_->ListSnapshots(&ctx, list, &lr).ok());
    s.snapshots = lr.snapshots_size();
    return s;
  }
  void Run(const std::vector<Case>& cases) {
    for (const Case& c : cases) {
      SCOPED_TRACE(c.what);
      const grpc::Status s = c.call();
      EXPECT_EQ(s.error_code(), c.code) << c.what << ": " << s.error_message();
      for (const std::string& w : c.words) {
        EXPECT_NE(s.error_message().find(w), std::string::npos) << c.what << ": '" << s.error_message() << "'";
      }
      const State now = Now();
      EXPECT_TRUE(now.ground.status.ok() && now.soil.status.ok());
      EXPECT_TRUE(now.ground == before_.ground) << c.what << " changed the ground";
      EXPECT_TRUE(now.soil == before_.soil) << c.what << " changed the soil state";
      EXPECT_EQ(now.steps, before_.steps) << c.what << " took a step number";
      EXPECT_EQ(now.sessions, before_.sessions) << c.what << " opened or closed a session";
      EXPECT_EQ(now.snapshots, before_.snapshots) << c.what << " made a snapshot";
    }
  }

  TempDir dir_;
  std::string db_;
  std::unique_ptr<Server> server_;
  std::unique_ptr<v1::Terrain::Stub> stub_;
  std::string wheel_, loads_;
  State before_;
};

TEST_F(BadRequestTest, BadStepsAreRefusedNamingTheFieldAndChangeNothing) {
  auto with = [&](std::function<void(v1::StepWheelsRequest&)> change) {
    return [this, change] {
      v1::StepWheelsRequest req = Good();
      change(req);
      return Step(req);
    };
  };
  auto wheel = [&](std::function<void(v1::WheelState&)> change) {
    return with([change](v1::StepWheelsRequest& r) { change(*r.mutable_wheels(0)); });
  };
  const auto INVALID = grpc::StatusCode::INVALID_ARGUMENT;
  Run({
      {"dt +inf", with([](auto& r) { r.set_dt(kInf); }), INVALID, {"dt = inf s", "(0, 1] s"}},
      {"dt -inf", with([](auto& r) { r.set_dt(-kInf); }), INVALID, {"dt = -inf s"}},
      {"dt huge", with([](auto& r) { r.set_dt(1e300); }), INVALID, {"dt = 1e+300 s", "(0, 1] s"}},
      {"dt below float32", with([](auto& r) { r.set_dt(1e-300); }), INVALID, {"dt = 1e-300 s"}},
      {"dt just above 1 s", with([](auto& r) { r.set_dt(1.0000001); }), INVALID, {"(0, 1] s"}},
      {"empty session id", with([](auto& r) { r.clear_session(); }), grpc::StatusCode::NOT_FOUND, {"session"}},
      {"a session id not UTF-8", with([](auto& r) { r.set_session("s\x80"); }), INVALID,
       {"session: not UTF-8 text (byte 1 of 2)"}},
      {"no wheels for a one-wheel session", with([](auto& r) { r.clear_wheels(); }), INVALID,
       {"wheels: 0 given, the session has 1"}},
      {"10,000 wheels for a one-wheel session",
       with([](auto& r) {
         for (int i = 0; i < 9999; ++i) *r.add_wheels() = r.wheels(0);
       }),
       INVALID, {"wheels: 10000 given, the session has 1"}},
      {"wheels for a session of none",
       with([this](auto& r) { r.set_session(loads_); }), INVALID, {"wheels: 1 given, the session has 0"}},
      {"NaN y", wheel([](auto& w) { w.set_y(kNaN); }), INVALID, {"wheels[0]: every field must be finite"}},
      {"inf vz", wheel([](auto& w) { w.set_vz(kInf); }), INVALID, {"wheels[0]: every field must be finite"}},
      {"NaN quaternion", wheel([](auto& w) { w.set_qx(kNaN); }), INVALID, {"wheels[0]"}},
      {"huge quaternion", wheel([](auto& w) { w.set_qw(1e300); }), INVALID, {"wheels[0]", "quaternion", "(0.5, 2)"}},
      {"speed of sound", wheel([](auto& w) { w.set_vx(340); }), INVALID, {"wheels[0]", "300 m/s"}},
      {"spinning", wheel([](auto& w) { w.set_wy(2000); }), INVALID, {"wheels[0]", "1000 rad/s"}},
      {"a centre 1e12 m east", wheel([](auto& w) { w.set_x(1e12); }), grpc::StatusCode::OUT_OF_RANGE,
       {"wheels[0]", "outside terrain 'demo'"}},
      {"a centre at -1e300", wheel([](auto& w) { w.set_y(-1e300); }), grpc::StatusCode::OUT_OF_RANGE,
       {"wheels[0]", "outside terrain 'demo'"}},
      {"a stream whose first message is bad",
       [this] {
         grpc::ClientContext ctx;
         testing::SetDeadline(&ctx);
         auto stream = stub_->StreamWheels(&ctx);
         v1::StepWheelsRequest req = Good();
         req.set_dt(kNaN);
         stream->Write(req);
         stream->WritesDone();
         v1::StepWheelsResponse resp;
         while (stream->Read(&resp)) {
         }
         return stream->Finish();
       },
       INVALID, {"dt = nan s"}},
  });
}

TEST_F(BadRequestTest, BadLoadsAreRefusedNamingTheFieldAndChangeNothing) {
  auto with = [&](std::function<void(v1::ApplyLoadsRequest&)> change) {
    return [this, change] {
      v1::ApplyLoadsRequest req = OneLoad();
      change(req);
      return Loads(req);
    };
  };
  auto load = [&](int i, std::function<void(v1::SurfaceLoad&)> change) {
    return with([i, change](v1::ApplyLoadsRequest& r) {
      while (r.loads_size() <= i) *r.add_loads() = r.loads(0);
      change(*r.mutable_loads(i));
    });
  };
  const auto INVALID = grpc::StatusCode::INVALID_ARGUMENT;
  Run({
      {"a session id not UTF-8", with([](auto& r) { r.set_session(std::string("\0\xC1\x81", 3)); }), INVALID,
       {"session: not UTF-8 text (byte 1 of 3)"}},
      {"dt NaN", with([](auto& r) { r.set_dt(kNaN); }), INVALID, {"dt = nan s"}},
      {"dt negative", with([](auto& r) { r.set_dt(-1); }), INVALID, {"dt = -1 s"}},
      {"100,001 loads",
       with([](auto& r) {
         for (int i = 0; i < 100000; ++i) *r.add_loads() = r.loads(0);
       }),
       INVALID, {"loads: 100001 loads exceed the limit of 100000"}},
      {"unknown session", with([](auto& r) { r.set_session("nobody"); }), grpc::StatusCode::NOT_FOUND,
       {"session: no open session 'nobody'"}},
      {"NaN x", load(0, [](auto& l) { l.set_x(kNaN); }), INVALID, {"loads[0]: x and y must be finite"}},
      {"inf y of the third", load(2, [](auto& l) { l.set_y(kInf); }), INVALID, {"loads[2]: x and y must be finite"}},
      {"NaN fz", load(0, [](auto& l) { l.set_fz(kNaN); }), INVALID, {"loads[0].fz is not finite"}},
      {"fz beyond float32", load(1, [](auto& l) { l.set_fz(1e300); }), INVALID, {"loads[1].fz is not finite"}},
      {"inf shear", load(0, [](auto& l) { l.set_shear_x(-kInf); }), INVALID, {"loads[0].shear_x is not finite"}},
      {"negative fz", load(0, [](auto& l) { l.set_fz(-5); }), INVALID, {"loads[0].fz must be >= 0 N"}},
      {"fz of 20 MN", load(0, [](auto& l) { l.set_fz(2e7); }), INVALID, {"loads[0].forces must be below 1e7 N"}},
      {"zero area", load(0, [](auto& l) { l.set_area(0); }), INVALID, {"loads[0].area must be in [1e-12, 1] m^2"}},
      {"a denormal area", load(0, [](auto& l) { l.set_area(5.877471754111438e-41); }), INVALID, {"loads[0].area"}},
      {"area of 2 m^2", load(0, [](auto& l) { l.set_area(2); }), INVALID, {"loads[0].area"}},
      {"a load at x = 1e30", load(0, [](auto& l) { l.set_x(1e30); }), grpc::StatusCode::OUT_OF_RANGE,
       {"loads[0]", "outside terrain 'demo'"}},
      {"a load 40 m west of the terrain", load(1, [](auto& l) { l.set_x(-40); }), grpc::StatusCode::OUT_OF_RANGE,
       {"loads[1]", "outside terrain 'demo'"}},
      {"loads over 206 m x 206 m in one region",
       with([](auto& r) {
         r.clear_loads();
         for (int j = 0; j < 230; ++j) {
           for (int i = 0; i < 230; ++i) {
             v1::SurfaceLoad* l = r.add_loads();
             l->set_x(20 + 0.9 * i);  // under 1 m apart: one group
             l->set_y(20 + 0.9 * j);
             l->set_area(0.01);
             l->set_fz(100);
           }
         }
       }),
       grpc::StatusCode::RESOURCE_EXHAUSTED, {"the loads span 2072 x 2072 soil columns", "at most 5e7 soil nodes"}},
  });
}

TEST_F(BadRequestTest, BadSessionsRegionsSnapshotsAndQueriesAreRefusedNamingTheFieldAndChangeNothing) {
  auto open = [&](std::function<void(v1::OpenSessionRequest&)> change, int wheels = 1) {
    return [this, change, wheels] {
      v1::OpenSessionRequest req = Vehicle(wheels);
      change(req);
      return Open(req);
    };
  };
  auto tire = [&](std::function<void(v1::TireSpec&)> change) {
    return open([change](v1::OpenSessionRequest& r) { change(*r.mutable_wheels(0)->mutable_tire()); });
  };
  auto query = [&](std::function<void(v1::QueryRequest&)> change) {
    return [this, change] {
      v1::QueryRequest req;
      req.set_terrain("demo");
      req.add_x(100);
      req.add_y(60);
      change(req);
      return Query(req);
    };
  };
  auto snapshot = [&](const std::string& terrain, const std::string& name) {
    return [this, terrain, name] {
      v1::CreateSnapshotRequest req;
      req.set_terrain(terrain);
      req.set_name(name);
      grpc::ClientContext ctx;
      testing::SetDeadline(&ctx);
      v1::CreateSnapshotResponse resp;
      return stub_->CreateSnapshot(&ctx, req, &resp);
    };
  };
  auto reset = [&](const std::string& terrain, const std::string& name) {
    return [this, terrain, name] {
      v1::ResetToSnapshotRequest req;
      req.set_terrain(terrain);
      req.set_name(name);
      grpc::ClientContext ctx;
      testing::SetDeadline(&ctx);
      v1::ResetToSnapshotResponse resp;
      return stub_->ResetToSnapshot(&ctx, req, &resp);
    };
  };
  const auto INVALID = grpc::StatusCode::INVALID_ARGUMENT;
  const auto NOT_FOUND = grpc::StatusCode::NOT_FOUND;
  Run({
      {"a vehicle of 10,000 wheels", open([](auto&) {}, 10000), INVALID,
       {"wheels: 10000 wheels exceed the limit of 64"}},
      {"65 wheels", open([](auto&) {}, 65), INVALID, {"wheels: 65 wheels exceed the limit of 64"}},
      {"six wheels of 200,000 elements",
       open(
           [](auto& r) {
             for (auto& w : *r.mutable_wheels()) {
               w.mutable_tire()->set_rings(200);
               w.mutable_tire()->set_elements(1000);
             }
           },
           6),
       INVALID, {"wheels: the tires have 1200000 elements in all, over the limit of 1000000 per session"}},
      {"a tire radius NaN", tire([](auto& t) { t.set_radius(kNaN); }), INVALID, {"wheels[0].tire: radius"}},
      {"a tire of 1e9 rings", tire([](auto& t) { t.set_rings(1000000000); }), INVALID, {"wheels[0].tire: rings"}},
      {"a tire stiffness inf", tire([](auto& t) { t.set_radial_stiffness(kInf); }), INVALID, {"wheels[0].tire"}},
      {"an unknown preset", tire([](auto& t) { t.set_preset("truck"); }), INVALID, {"preset 'truck'"}},
      {"idle timeout NaN", open([](auto& r) { r.set_idle_timeout_s(kNaN); }), INVALID, {"idle_timeout_s"}},
      {"idle timeout negative", open([](auto& r) { r.set_idle_timeout_s(-1); }), INVALID, {"idle_timeout_s"}},
      {"idle timeout of a year", open([](auto& r) { r.set_idle_timeout_s(3e7); }), INVALID, {"(0, 3600] s"}},
      {"a name of 129 characters", open([](auto& r) { r.set_name(std::string(129, 'n')); }), INVALID,
       {"name: at most 128 bytes"}},
      {"no terrain", open([](auto& r) { r.clear_terrain(); }), INVALID, {"terrain: a terrain name is required"}},
      {"an unknown terrain", open([](auto& r) { r.set_terrain("mars"); }), NOT_FOUND, {"no terrain named 'mars'"}},
      {"a session id of 4,000 characters, quoted short",
       [this] {
         v1::CloseSessionRequest req;
         req.set_session(std::string(4000, 'z'));
         grpc::ClientContext ctx;
         v1::CloseSessionResponse resp;
         const grpc::Status s = stub_->CloseSession(&ctx, req, &resp);
         // The message quotes 64 of its bytes and says how long it was.
         if (s.error_message().size() > 160) return grpc::Status(grpc::StatusCode::UNKNOWN, "too long a message");
         return s;
       },
       NOT_FOUND, {"session: no open session '" + std::string(64, 'z') + "...' (4000 bytes)"}},
      {"closing an unknown session",
       [this] {
         v1::CloseSessionRequest req;
         req.set_session("nobody");
         grpc::ClientContext ctx;
         v1::CloseSessionResponse resp;
         return stub_->CloseSession(&ctx, req, &resp);
       },
       NOT_FOUND, {"session: no open session 'nobody'"}},
      {"a query at x = 1e300", query([](auto& q) { q.set_x(0, 1e300); }), grpc::StatusCode::OUT_OF_RANGE,
       {"point 0", "outside terrain 'demo'"}},
      {"a query at y = -inf", query([](auto& q) { q.set_y(0, -kInf); }), INVALID, {"y[0] = -inf", "finite"}},
      {"a query with y longer than x", query([](auto& q) { q.add_y(1); }), INVALID,
       {"x has 1 values and y has 2"}},
      {"a region box NaN", [this] { return Region(kNaN, 59, 101, 61); }, INVALID, {"box"}},
      {"a region box min > max", [this] { return Region(101, 59, 99, 61); }, INVALID, {"box", "min <= max"}},
      {"a region box infinite", [this] { return Region(-kInf, 59, 101, 61); }, INVALID, {"box"}},
      {"a region of unknown fields", [this] { return Region(99, 59, 101, 61, 16); }, INVALID, {"fields"}},
      {"a region of an unknown terrain", [this] { return Region(99, 59, 101, 61, 0, "mars"); }, NOT_FOUND,
       {"no terrain named 'mars'"}},
      {"a snapshot without a name", snapshot("demo", ""), INVALID, {"name: 1 to 128 bytes"}},
      {"a snapshot name with a newline", snapshot("demo", "a\nb"), INVALID,
       {"name: no control characters (byte 1 of 'a\\x0ab')"}},
      {"a snapshot name of 129 characters", snapshot("demo", std::string(129, 's')), INVALID, {"name"}},
      {"a second 'pristine'", snapshot("demo", "pristine"), grpc::StatusCode::ALREADY_EXISTS,
       {"a snapshot named 'pristine' exists"}},
      {"a snapshot of an unknown terrain", snapshot("mars", "x"), NOT_FOUND, {"no terrain named 'mars'"}},
      {"a reset to an unknown snapshot", reset("demo", "yesterday"), NOT_FOUND, {"no snapshot named 'yesterday'"}},
      {"a reset without a terrain", reset("", "pristine"), INVALID, {"terrain"}},
      // Text that is not UTF-8 (a lone continuation byte, an overlong '/', a surrogate):
      // INVALID_ARGUMENT naming the field, not the parser's empty INTERNAL.
      {"a session name not UTF-8", open([](auto& r) { r.set_name("car \x80"); }), INVALID,
       {"name: not UTF-8 text (byte 4 of 5)"}},
      {"a query's terrain not UTF-8", query([](auto& q) { q.set_terrain("de\xC0\xAFmo"); }), INVALID,
       {"terrain: not UTF-8 text (byte 2 of 6)"}},
      {"a tire preset not UTF-8", tire([](auto& t) { t.set_preset("\xED\xA0\x80"); }), INVALID,
       {"wheels[0].tire.preset: not UTF-8 text (byte 0 of 3)"}},
      {"a snapshot name not UTF-8", snapshot("demo", "\xFF"), INVALID, {"name: not UTF-8 text"}},
      {"a region's terrain not UTF-8", [this] { return Region(99, 59, 101, 61, 0, "\xC3"); }, INVALID,
       {"terrain: not UTF-8 text (byte 0 of 1)"}},
      {"a close of a session id not UTF-8",
       [this] {
         v1::CloseSessionRequest req;
         req.set_session("\xF5\x80\x80\x80");
         grpc::ClientContext ctx;
         v1::CloseSessionResponse resp;
         return stub_->CloseSession(&ctx, req, &resp);
       },
       INVALID, {"session: not UTF-8 text"}},
      {"terrain info without a name",
       [this] {
         grpc::ClientContext ctx;
         v1::TerrainInfo info;
         return stub_->GetTerrainInfo(&ctx, v1::GetTerrainInfoRequest(), &info);
       },
       INVALID, {"terrain: a terrain name is required"}},
  });
}

TEST_F(BadRequestTest, EmptyBatchesAndBoxesFarOutsideAreAnsweredAndChangeNoSoil) {
  // Empty and far-away requests are not errors: an empty answer; an empty ApplyLoads
  // is a step with no loads (it takes a number and changes no soil).
  v1::QueryRequest none;
  none.set_terrain("demo");
  EXPECT_TRUE(Query(none).ok());
  int tiles = -1;
  EXPECT_TRUE(Region(1e6, 1e6, 1e6 + 1, 1e6 + 1, 0, "demo", &tiles).ok());
  EXPECT_EQ(tiles, 0);
  EXPECT_TRUE(Region(-1e300, -1e300, 1e300, 1e300, 0, "demo", &tiles).ok()) << "a box over everything is cut to the terrain";
  EXPECT_GE(tiles, 1);
  v1::ApplyLoadsRequest empty = OneLoad();
  empty.clear_loads();
  grpc::ClientContext ctx;
  testing::SetDeadline(&ctx);
  v1::ApplyLoadsResponse resp;
  ASSERT_TRUE(stub_->ApplyLoads(&ctx, empty, &resp).ok());
  EXPECT_EQ(resp.step(), before_.steps + 1);
  const State now = Now();
  EXPECT_TRUE(now.ground == before_.ground);
  EXPECT_TRUE(now.soil == before_.soil);
}

}  // namespace
}  // namespace vtim
