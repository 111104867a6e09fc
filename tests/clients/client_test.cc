// libvtim_client (clients/cpp) against a real vtim-server process on loopback over a
// demo database: terrains and batched queries, unary and streamed steps that echo
// their sequence, surface loads and the rut they leave (Query and ReadRegion see it),
// the server's errors as Status values with its code and message, sessions closed by
// Close or by the destructor, and TLS with a CA file and a token file.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <thread>

#include "support/demo_database.h"
#include "support/process.h"
#include "support/tcp_proxy.h"
#include "support/pg_server.h"
#include "support/temp_dir.h"
#include "vtim/client/client.h"

namespace vtim {
namespace {

namespace vc = vtim::client;
using testing::ServerProcess;
using testing::TempDir;

// tools/import/demo_terrain.cc: DemoBaseHeight (the demo has no NURBS patch at y < 100).
double DemoHeight(double x, double y) {
  return 100.0 + 3.0 * std::sin(2 * M_PI * x / 180.0) * std::cos(2 * M_PI * y / 140.0) +
         1.5 * std::sin(2 * M_PI * (x + y) / 90.0) + 0.01 * x;
}

void WriteFile(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

vc::SessionOptions OneCoarseWheel() {
  vc::SessionOptions o;
  o.name = "client_test";
  o.terrain = "demo";
  vc::TireSpec tire;  // "paper", coarse: a quick CPU step
  tire.rings = 12;
  tire.elements = 72;
  tire.radial_stiffness = 5000;
  o.wheels = {{"wheel", tire}};
  return o;
}

class ClientTest : public ::testing::Test {
 protected:
  void SetUp() override {
    db_ = dir_.File("demo.sqlite");
    ASSERT_TRUE(testing::MakeDemoDatabase(db_).ok());
    server_ = std::make_unique<ServerProcess>(
        VTIM_SERVER_BIN, std::vector<std::string>{"--db", db_, "--backend", "cpu", "--checkpoint-interval", "0"});
    ASSERT_FALSE(server_->address().empty()) << "vtim-server did not start";
    StatusOr<std::unique_ptr<vc::Client>> c = vc::Client::Connect(server_->address());
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    client_ = std::move(c).value();
  }
  uint32_t OpenSessions() {
    StatusOr<vc::Stats> s = client_->GetStats();
    EXPECT_TRUE(s.ok()) << s.status().ToString();
    return s.ok() ? s->sessions : 0;
  }

  TempDir dir_;
  std::string db_;
  std::unique_ptr<ServerProcess> server_;
  std::unique_ptr<vc::Client> client_;
};

TEST_F(ClientTest, ListsTerrainsAndAnswersABatchOfPoints) {
  StatusOr<std::vector<vc::TerrainInfo>> terrains = client_->ListTerrains();
  ASSERT_TRUE(terrains.ok()) << terrains.status().ToString();
  ASSERT_EQ(terrains->size(), 1u);
  EXPECT_EQ((*terrains)[0].name, "demo");
  EXPECT_GT((*terrains)[0].extent.max_x, (*terrains)[0].extent.min_x);
  EXPECT_FALSE((*terrains)[0].layer_thickness.empty());

  const std::vector<double> x = {5, 100, 390}, y = {60, 70, 80};
  vc::QueryResult r;
  Status s = client_->Query("demo", x, y, vc::kQueryAll, &r);
  ASSERT_TRUE(s.ok()) << s.ToString();
  ASSERT_EQ(r.height.size(), 3u);
  ASSERT_EQ(r.uscs.size(), 3u);
  for (size_t i = 0; i < x.size(); ++i) {
    EXPECT_NEAR(r.height[i], DemoHeight(x[i], y[i]), 1e-3) << i;
    EXPECT_NEAR(r.rci[i], 40 + 120 * x[i] / 400, 0.2) << i;
    EXPECT_EQ(r.height_change[i], 0.0f) << i;
    EXPECT_GT(r.normal_z[i], 0.9f) << i;
    EXPECT_TRUE(r.uscs[i] == "CL" || r.uscs[i] == "SM") << r.uscs[i];
  }
  // Only the fields asked for.
  s = client_->Query("demo", x, y, vc::kQueryHeight, &r);
  ASSERT_TRUE(s.ok()) << s.ToString();
  EXPECT_EQ(r.height.size(), 3u);
  EXPECT_TRUE(r.rci.empty());
  EXPECT_TRUE(r.uscs.empty());
}

TEST_F(ClientTest, StepsUnaryAndStreamedEchoingTheSequence) {
  StatusOr<std::unique_ptr<vc::Session>> opened = client_->OpenSession(OneCoarseWheel());
  ASSERT_TRUE(opened.ok()) << opened.status().ToString();
  vc::Session& session = **opened;
  ASSERT_EQ(session.wheel_count(), 1u);
  EXPECT_EQ(session.elements()[0], 12u * 72u);
  EXPECT_FALSE(session.id().empty());

  vc::QueryResult ground;
  ASSERT_TRUE(client_->Query("demo", {60}, {40}, vc::kQueryHeight, &ground).ok());
  std::vector<vc::WheelState> wheel(1);
  wheel[0].x = 60, wheel[0].y = 40, wheel[0].z = ground.height[0] + 0.4572 - 0.03;  // 3 cm into the ground
  wheel[0].vx = 0.5, wheel[0].wy = 0.5 / 0.43;
  vc::StepResult r;
  Status s = session.Step(0.02, wheel, &r, 7);
  ASSERT_TRUE(s.ok()) << s.ToString();
  EXPECT_EQ(r.sequence, 7u);
  ASSERT_EQ(r.wheels.size(), 1u);
  EXPECT_GT(r.wheels[0].fz, 1000);  // the ground pushes the wheel up
  EXPECT_GT(r.wheels[0].contacts, 0u);
  EXPECT_GT(r.energy, 0);
  const uint64_t first = r.step;
  for (uint64_t k = 8; k <= 10; ++k) {
    wheel[0].x += 0.01;
    s = session.StreamStep(0.02, wheel, &r, k);
    ASSERT_TRUE(s.ok()) << s.ToString();
    EXPECT_EQ(r.sequence, k);
    EXPECT_EQ(r.step, first + (k - 7));  // the only client: one soil step per request, in order
    EXPECT_GT(r.wheels[0].fz, 1000);
  }
  // Without a sequence, the session numbers on from the last one sent.
  s = session.Step(0.02, wheel, &r);
  ASSERT_TRUE(s.ok()) << s.ToString();
  EXPECT_EQ(r.sequence, 11u);
  EXPECT_EQ(OpenSessions(), 1u);
  s = session.Close();
  EXPECT_TRUE(s.ok()) << s.ToString();
  EXPECT_EQ(OpenSessions(), 0u);
}

// A step with no sequence given is numbered 1, 2, 3, ... in its session, unary and
// streamed alike, and each session counts on its own.
TEST_F(ClientTest, StepsAreNumberedFromOneInEachSession) {
  StatusOr<std::unique_ptr<vc::Session>> a = client_->OpenSession(OneCoarseWheel());
  StatusOr<std::unique_ptr<vc::Session>> b = client_->OpenSession(OneCoarseWheel());
  ASSERT_TRUE(a.ok() && b.ok());
  std::vector<vc::WheelState> wheel(1);
  wheel[0].x = 60, wheel[0].y = 40, wheel[0].z = 200;  // in the air: a cheap step
  vc::StepResult r;
  for (uint64_t k = 1; k <= 4; ++k) {
    Status s = (k % 2) ? (*a)->Step(0.02, wheel, &r) : (*a)->StreamStep(0.02, wheel, &r);
    ASSERT_TRUE(s.ok()) << s.ToString();
    EXPECT_EQ(r.sequence, k);
  }
  ASSERT_TRUE((*b)->Step(0.02, wheel, &r).ok());
  EXPECT_EQ(r.sequence, 1u);
}

// A step the server refused took no number: the next one is sent with it (the server
// wants no gap). ApplyLoads is numbered in the same count (the server refuses an
// unnumbered step in a numbered session).
TEST_F(ClientTest, AFailedStepTakesNoNumberAndLoadsShareTheCount) {
  StatusOr<std::unique_ptr<vc::Session>> opened = client_->OpenSession(OneCoarseWheel());
  ASSERT_TRUE(opened.ok()) << opened.status().ToString();
  vc::Session& session = **opened;
  std::vector<vc::WheelState> wheel(1);
  wheel[0].x = 60, wheel[0].y = 40, wheel[0].z = 200;
  vc::StepResult r;
  ASSERT_TRUE(session.Step(0.02, wheel, &r).ok());
  EXPECT_EQ(r.sequence, 1u);
  Status s = session.Step(2.0, wheel, &r);  // dt beyond 1 s
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument) << s.ToString();
  s = session.Step(0.02, wheel, &r);
  ASSERT_TRUE(s.ok()) << s.ToString();
  EXPECT_EQ(r.sequence, 2u);
  vc::LoadsResult lr;
  s = session.ApplyLoads(0.01, {vc::SurfaceLoad{80, 50, 100, 0, 0, 0.01}}, &lr);
  ASSERT_TRUE(s.ok()) << s.ToString();
  EXPECT_EQ(lr.sequence, 3u);
  s = session.StreamStep(0.02, wheel, &r);
  ASSERT_TRUE(s.ok()) << s.ToString();
  EXPECT_EQ(r.sequence, 4u);
}

// The connection drops under a session (a proxy between client and server cuts every
// connection and refuses new ones for a while): the step fails UNAVAILABLE, is sent
// again with the same sequence once the server is reachable, and the server applies
// it once; with no retries allowed the same cut is an error.
TEST_F(ClientTest, AStepAfterUnavailableIsRetriedWithTheSameSequence) {
  const std::string address = server_->address();
  testing::TcpProxy proxy(std::stoi(address.substr(address.rfind(':') + 1)));
  ASSERT_NE(proxy.port(), 0);
  for (int retries : {3, 0}) {
    vc::ConnectOptions o;
    o.step_retries = retries;
    o.retry_backoff_s = 0.3;  // longer than the cut below
    StatusOr<std::unique_ptr<vc::Client>> c = vc::Client::Connect(proxy.address(), o);
    ASSERT_TRUE(c.ok()) << c.status().ToString();
    StatusOr<std::unique_ptr<vc::Session>> opened = (*c)->OpenSession(OneCoarseWheel());
    ASSERT_TRUE(opened.ok()) << opened.status().ToString();
    vc::Session& session = **opened;
    std::vector<vc::WheelState> wheel(1);
    wheel[0].x = 60, wheel[0].y = 40, wheel[0].z = 200;
    vc::StepResult r;
    ASSERT_TRUE(session.Step(0.02, wheel, &r).ok());
    ASSERT_TRUE(session.StreamStep(0.02, wheel, &r).ok());
    const uint64_t steps_before = client_->GetStats()->steps;
    for (bool stream : {false, true}) {
      proxy.Cut();
      std::thread restore([&] {
        std::this_thread::sleep_for(std::chrono::milliseconds(150));
        proxy.Restore();
      });
      Status s = stream ? session.StreamStep(0.02, wheel, &r) : session.Step(0.02, wheel, &r);
      restore.join();
      if (retries == 0) {
        EXPECT_EQ(s.code(), Status::Code::kIOError) << s.ToString();
        EXPECT_NE(s.message().find("UNAVAILABLE"), std::string::npos) << s.ToString();
        continue;
      }
      ASSERT_TRUE(s.ok()) << s.ToString();
      EXPECT_EQ(r.sequence, stream ? 4u : 3u);
    }
    if (retries == 0) continue;
    EXPECT_EQ(client_->GetStats()->steps, steps_before + 2);  // each retried step applied once
    EXPECT_TRUE(session.Close().ok());
  }
}

TEST_F(ClientTest, AppliedLoadsLeaveARutThatQueryAndReadRegionSee) {
  StatusOr<std::unique_ptr<vc::Session>> opened = client_->OpenSession({"plate", "demo", {}, 0});
  ASSERT_TRUE(opened.ok()) << opened.status().ToString();
  std::vector<vc::SurfaceLoad> loads;
  for (int i = 0; i < 4; ++i) {
    vc::SurfaceLoad l;
    l.x = 80.05 + 0.1 * (i % 2);
    l.y = 50.05 + 0.1 * (i / 2);
    l.area = 0.01;
    l.fz = 0.01 * 300e3;  // 300 kPa
    loads.push_back(l);
  }
  vc::LoadsResult r;
  for (int k = 0; k < 10; ++k) {
    Status s = (*opened)->ApplyLoads(0.05, loads, &r);
    ASSERT_TRUE(s.ok()) << s.ToString();
  }
  ASSERT_EQ(r.loads.size(), 4u);
  for (const vc::LoadOutput& l : r.loads) EXPECT_GT(l.sinkage, 1e-4);
  EXPECT_GT(r.max_sinkage, 1e-4);
  EXPECT_GT(r.vertical_energy + r.horizontal_energy, 0);

  vc::QueryResult q;
  ASSERT_TRUE(client_->Query("demo", {loads[0].x}, {loads[0].y}, vc::kQueryHeightChange, &q).ok());
  EXPECT_NEAR(q.height_change[0], -r.loads[0].sinkage, 0.2 * r.loads[0].sinkage);

  StatusOr<std::vector<vc::RegionTile>> tiles = client_->ReadRegion("demo", {79.5, 49.5, 80.7, 50.7});
  ASSERT_TRUE(tiles.ok()) << tiles.status().ToString();
  ASSERT_FALSE(tiles->empty());
  float deepest = 0;
  for (const vc::RegionTile& t : *tiles) {
    ASSERT_EQ(t.height_change.size(), size_t(t.columns_x) * t.columns_y);
    ASSERT_EQ(t.density.size(), size_t(t.columns_x) * t.columns_y * t.layers);
    for (float h : t.height_change) deepest = std::min(deepest, h);
  }
  EXPECT_NEAR(deepest, -r.max_sinkage, 0.2 * r.max_sinkage);

  StatusOr<uint64_t> durable = client_->Checkpoint();
  ASSERT_TRUE(durable.ok()) << durable.status().ToString();
  EXPECT_EQ(*durable, r.step);
}

TEST_F(ClientTest, ErrorsCarryTheServersCodeAndMessage) {
  vc::QueryResult q;
  Status s = client_->Query("demo", {-50}, {10}, vc::kQueryHeight, &q);
  EXPECT_EQ(s.code(), Status::Code::kOutOfRange) << s.ToString();
  EXPECT_EQ(s.message().rfind("Query: OUT_OF_RANGE: ", 0), 0u) << s.message();
  EXPECT_NE(s.message().find("outside"), std::string::npos) << s.message();

  s = client_->Query("nowhere", {1}, {1}, vc::kQueryHeight, &q);
  EXPECT_EQ(s.code(), Status::Code::kNotFound) << s.ToString();
  EXPECT_NE(s.message().find("nowhere"), std::string::npos) << s.message();

  StatusOr<std::unique_ptr<vc::Session>> opened = client_->OpenSession({"bad loads", "demo", {}, 0});
  ASSERT_TRUE(opened.ok()) << opened.status().ToString();
  vc::SurfaceLoad l;
  l.x = 80, l.y = 50, l.fz = 100, l.area = 0;
  vc::LoadsResult r;
  s = (*opened)->ApplyLoads(0.01, {l}, &r);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument) << s.ToString();
  EXPECT_NE(s.message().find("ApplyLoads: INVALID_ARGUMENT: loads[0].area must be in [1e-12, 1] m^2"), std::string::npos)
      << s.message();
  std::vector<vc::WheelState> none;
  vc::StepResult step;
  s = (*opened)->Step(2.0, none, &step);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument) << s.ToString();
  EXPECT_NE(s.message().find("dt"), std::string::npos) << s.message();
}

TEST_F(ClientTest, AClosedSessionRefusesCallsAndADroppedOneIsClosed) {
  {
    StatusOr<std::unique_ptr<vc::Session>> opened = client_->OpenSession(OneCoarseWheel());
    ASSERT_TRUE(opened.ok()) << opened.status().ToString();
    EXPECT_EQ(OpenSessions(), 1u);
    ASSERT_TRUE((*opened)->Close().ok());
    vc::StepResult r;
    Status s = (*opened)->Step(0.01, std::vector<vc::WheelState>(1), &r);
    EXPECT_EQ(s.code(), Status::Code::kFailedPrecondition) << s.ToString();
    EXPECT_EQ((*opened)->Close().code(), Status::Code::kFailedPrecondition);
  }
  {
    StatusOr<std::unique_ptr<vc::Session>> opened = client_->OpenSession(OneCoarseWheel());
    ASSERT_TRUE(opened.ok()) << opened.status().ToString();
    EXPECT_EQ(OpenSessions(), 1u);
  }  // destroyed without Close
  EXPECT_EQ(OpenSessions(), 0u);
  // A session outlives its client: it holds the channel.
  StatusOr<std::unique_ptr<vc::Session>> opened = client_->OpenSession(OneCoarseWheel());
  ASSERT_TRUE(opened.ok());
  client_.reset();
  EXPECT_TRUE((*opened)->Close().ok());
}

TEST(ClientConnectTest, NothingListeningFailsAtOnceNamingTheAddress) {
  const auto start = std::chrono::steady_clock::now();
  StatusOr<std::unique_ptr<vc::Client>> c = vc::Client::Connect("127.0.0.1:1");
  EXPECT_EQ(c.status().code(), Status::Code::kIOError);
  EXPECT_EQ(c.status().message().rfind("cannot reach vtim-server at 127.0.0.1:1 (UNAVAILABLE", 0), 0u)
      << c.status().message();
  EXPECT_LT(std::chrono::steady_clock::now() - start, std::chrono::seconds(5));
}

TEST(ClientConnectTest, BadConnectOptionsAreRefusedByName) {
  vc::ConnectOptions o;
  o.token = "secret";
  StatusOr<std::unique_ptr<vc::Client>> c = vc::Client::Connect("127.0.0.1:1", o);
  EXPECT_EQ(c.status().code(), Status::Code::kInvalidArgument);
  EXPECT_NE(c.status().message().find("a token needs TLS"), std::string::npos) << c.status().message();
  o = {};
  o.ca_file = "/nonexistent/ca.pem";
  c = vc::Client::Connect("127.0.0.1:1", o);
  EXPECT_EQ(c.status().code(), Status::Code::kInvalidArgument);
  EXPECT_NE(c.status().message().find("ca_file /nonexistent/ca.pem"), std::string::npos) << c.status().message();
}

TEST(ClientTlsTest, ConnectsWithACaFileAndATokenFile) {
  TempDir dir;
  const std::string d = dir.path().string() + "/";
  const std::string key = "-newkey ec -pkeyopt ec_paramgen_curve:prime256v1 -noenc";
  WriteFile(d + "server.ext", "subjectAltName=IP:127.0.0.1,DNS:localhost\n");
  for (const std::string& c :
       {"openssl req -x509 " + key + " -keyout " + d + "ca.key -out " + d + "ca.pem -days 1 -subj /CN=ca",
        "openssl req " + key + " -keyout " + d + "server.key -out " + d + "server.csr -subj /CN=localhost",
        "openssl x509 -req -in " + d + "server.csr -CA " + d + "ca.pem -CAkey " + d + "ca.key -CAcreateserial -out " +
            d + "server.pem -days 1 -extfile " + d + "server.ext"}) {
    ASSERT_EQ(std::system((c + " >>" + d + "openssl.log 2>&1").c_str()), 0) << c;
  }
  const std::string token = "client-lib-Zx9Cv7Bn5Mq3";
  WriteFile(d + "tokens.txt", "write " + token + "\n");
  WriteFile(d + "my.token", token + "\n");
  const std::string db = d + "demo.sqlite";
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  ServerProcess server(VTIM_SERVER_BIN, {"--db", db, "--backend", "cpu", "--checkpoint-interval", "0", "--tls-cert",
                                         d + "server.pem", "--tls-key", d + "server.key", "--tokens", d + "tokens.txt"});
  ASSERT_FALSE(server.address().empty()) << "vtim-server did not start";

  vc::ConnectOptions o;
  o.ca_file = d + "ca.pem";
  o.token_file = d + "my.token";
  StatusOr<std::unique_ptr<vc::Client>> c = vc::Client::Connect(server.address(), o);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  StatusOr<std::vector<vc::TerrainInfo>> terrains = (*c)->ListTerrains();
  ASSERT_TRUE(terrains.ok()) << terrains.status().ToString();
  EXPECT_EQ(terrains->size(), 1u);
  StatusOr<std::unique_ptr<vc::Session>> opened = (*c)->OpenSession(OneCoarseWheel());
  EXPECT_TRUE(opened.ok()) << opened.status().ToString();

  o.token_file.clear();  // TLS without a token: the server refuses every call
  c = vc::Client::Connect(server.address(), o);
  ASSERT_TRUE(c.ok()) << c.status().ToString();
  terrains = (*c)->ListTerrains();
  EXPECT_EQ(terrains.status().code(), Status::Code::kIOError);
  EXPECT_NE(terrains.status().message().find("ListTerrains: UNAUTHENTICATED"), std::string::npos)
      << terrains.status().message();
}


// Several servers on one PostgreSQL terrain: a step on ground another server owns is
// refused there with ABORTED naming the owner; the Session follows it, opening a
// session on the owner and sending the step there with its number.
std::vector<vc::SurfaceLoad> Patch(double x, double y) {
  std::vector<vc::SurfaceLoad> loads;
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 4; ++i) {
      vc::SurfaceLoad l;
      l.x = x + 0.05 * i;
      l.y = y + 0.05 * j;
      l.area = 0.0025;
      l.fz = 0.0025 * 400e3;
      loads.push_back(l);
    }
  }
  return loads;
}

TEST(ClientSharedTest, AStepOnAnotherServersGroundFollowsItsOwner) {
  VTIM_REQUIRE_POSTGRES(pg);
  const std::string uri = pg->NewDatabaseUri("client");
  ASSERT_TRUE(testing::MakeDemoDatabase(uri).ok());
  const std::vector<std::string> shared = {"--db", uri, "--backend", "cpu", "--shared", "--checkpoint-interval", "0.25",
                                           "--tile-idle-release", "60"};
  ServerProcess a(VTIM_SERVER_BIN, shared), b(VTIM_SERVER_BIN, shared);
  ASSERT_FALSE(a.address().empty());
  ASSERT_FALSE(b.address().empty());
  StatusOr<std::unique_ptr<vc::Client>> ca = vc::Client::Connect(a.address());
  ASSERT_TRUE(ca.ok()) << ca.status().ToString();
  vc::SessionOptions no_wheels = OneCoarseWheel();
  no_wheels.wheels.clear();
  StatusOr<std::unique_ptr<vc::Session>> on_a = (*ca)->OpenSession(no_wheels);
  ASSERT_TRUE(on_a.ok()) << on_a.status().ToString();
  vc::LoadsResult r;
  ASSERT_TRUE((*on_a)->ApplyLoads(0.05, Patch(100.1, 100.05), &r).ok());  // A owns that ground now

  // Not followed (follow_owner 0): the ABORTED, naming A.
  vc::ConnectOptions stay;
  stay.follow_owner = 0;
  StatusOr<std::unique_ptr<vc::Client>> cb_stay = vc::Client::Connect(b.address(), stay);
  ASSERT_TRUE(cb_stay.ok());
  StatusOr<std::unique_ptr<vc::Session>> stays = (*cb_stay)->OpenSession(no_wheels);
  ASSERT_TRUE(stays.ok());
  const Status refused = (*stays)->ApplyLoads(0.05, Patch(100.1, 100.05), &r);
  EXPECT_EQ(refused.code(), Status::Code::kAborted) << refused.ToString();
  EXPECT_NE(refused.message().find("ApplyLoads: ABORTED: tile ("), std::string::npos) << refused.ToString();
  EXPECT_NE(refused.message().find("is owned by vtim-server " + a.address()), std::string::npos) << refused.ToString();
  EXPECT_EQ((*stays)->address(), b.address());

  // Followed (the default): the session moves to A, the step applied there once with
  // its number, and the next one goes there directly.
  StatusOr<std::unique_ptr<vc::Client>> cb = vc::Client::Connect(b.address());
  ASSERT_TRUE(cb.ok());
  StatusOr<std::unique_ptr<vc::Session>> moving = (*cb)->OpenSession(no_wheels);
  ASSERT_TRUE(moving.ok());
  const std::string first_id = (*moving)->id();
  ASSERT_TRUE((*moving)->ApplyLoads(0.05, Patch(140.1, 140.05), &r).ok());  // B's own ground
  EXPECT_EQ(r.sequence, 1u);
  const Status followed = (*moving)->ApplyLoads(0.05, Patch(100.1, 100.05), &r);
  ASSERT_TRUE(followed.ok()) << followed.ToString();
  EXPECT_EQ(r.sequence, 2u);
  EXPECT_EQ((*moving)->address(), a.address());
  EXPECT_EQ((*moving)->moves(), 1);
  EXPECT_NE((*moving)->id(), first_id);
  ASSERT_TRUE((*moving)->ApplyLoads(0.05, Patch(100.2, 100.05), &r).ok());
  EXPECT_EQ(r.sequence, 3u);
  EXPECT_EQ((*moving)->moves(), 1);
  // A holds the moved session beside its own; on B the old one was closed (the one
  // that stayed is left).
  StatusOr<vc::Stats> stats = (*ca)->GetStats();
  ASSERT_TRUE(stats.ok());
  EXPECT_EQ(stats->sessions, 2u) << "the moved session and A's own";
  stats = (*cb)->GetStats();
  ASSERT_TRUE(stats.ok());
  EXPECT_EQ(stats->sessions, 1u) << "the session that moved was not closed on B";
  EXPECT_TRUE((*moving)->Close().ok());
}

}  // namespace
}  // namespace vtim
