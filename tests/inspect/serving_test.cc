// vtim-inspect beside a running vtim-server: it reads what the last checkpoint wrote,
// and the sessions the server recorded, while the server holds the file open.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include "demo_terrain.h"
#include "inspect_support.h"
#include "raw_soil.h"
#include "support/demo_database.h"
#include "support/temp_dir.h"
#include "vtim/server/server.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim {
namespace {

TEST(InspectBesideAServer, ItReadsTheLastCheckpointAndTheRecordedSessionsWhileTheServerRuns) {
  testing::TempDir dir;
  const std::string db = dir.File("served.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  ServerOptions o;
  o.db_path = db;
  o.listen = "127.0.0.1:0";
  o.checkpoint_interval_s = 0;  // the test checkpoints
  auto started = Server::Start(o);
  ASSERT_TRUE(started.ok()) << started.status().ToString();
  std::unique_ptr<Server> server = std::move(started).value();
  auto stub = v1::Terrain::NewStub(grpc::CreateChannel(server->address(), grpc::InsecureChannelCredentials()));

  v1::OpenSessionRequest open;
  open.set_name("inspected truck");
  open.set_terrain("demo");
  v1::TireSpec* tire = open.add_wheels()->mutable_tire();
  tire->set_preset("paper");
  tire->set_rings(12);
  tire->set_elements(72);
  tire->set_radial_stiffness(5000);
  v1::OpenSessionResponse session;
  {
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->OpenSession(&ctx, open, &session).ok());
  }
  const double x = 120, y = 60;
  double energy = 0;
  for (int k = 0; k < 6; ++k) {
    v1::StepWheelsRequest req;
    req.set_session(session.session());
    req.set_dt(0.05);
    v1::WheelState* w = req.add_wheels();
    w->set_x(x);
    w->set_y(y);
    w->set_z(tools::DemoBaseHeight(x, y) + 0.4572 - 0.03);
    w->set_qw(1);
    v1::StepWheelsResponse resp;
    grpc::ClientContext ctx;
    ASSERT_TRUE(stub->StepWheels(&ctx, req, &resp).ok());
    energy += resp.energy();
  }
  {
    grpc::ClientContext ctx;
    v1::CheckpointResponse cp;
    ASSERT_TRUE(stub->Checkpoint(&ctx, v1::CheckpointRequest(), &cp).ok());
  }
  const testing::CommandResult r = testing::Inspect("summary --db " + db + " --terrain demo", dir.path().string());
  ASSERT_EQ(r.code, 0) << r.err;
  const testing::RawColumn deepest = testing::ReadRawState(db, "demo").Deepest();
  const std::vector<double> rut = testing::NumbersAfter(r.out, "  rut depth:", 3);
  ASSERT_EQ(rut.size(), 3u) << r.out;
  EXPECT_NEAR(rut[0], -deepest.change, 1e-4 * -deepest.change);
  EXPECT_LT(std::hypot(rut[1] - x, rut[2] - y), 0.5) << "under the wheel";
  const std::vector<double> sessions = testing::NumbersAfter(r.out, "  sessions:", 3);
  ASSERT_EQ(sessions.size(), 3u) << r.out;
  EXPECT_EQ(sessions[0], 1);
  EXPECT_EQ(sessions[1], 6);
  EXPECT_NEAR(sessions[2], energy, 1e-5 * energy);
  EXPECT_NE(r.out.find("session " + session.session() + " 'inspected truck'"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("open, 1 wheels, 6 steps"), std::string::npos) << r.out;
  // A map while the server still serves: the server goes on stepping afterwards.
  const testing::CommandResult m = testing::Inspect(
      "map --db " + db + " --terrain demo --layer dz --out " + dir.File("served.png"), dir.path().string());
  EXPECT_EQ(m.code, 0) << m.err;
  {
    v1::StepWheelsRequest req;
    req.set_session(session.session());
    req.set_dt(0.05);
    v1::WheelState* w = req.add_wheels();
    w->set_x(x);
    w->set_y(y);
    w->set_z(tools::DemoBaseHeight(x, y) + 0.4572 - 0.03);
    w->set_qw(1);
    v1::StepWheelsResponse resp;
    grpc::ClientContext ctx;
    EXPECT_TRUE(stub->StepWheels(&ctx, req, &resp).ok());
  }
  server->Shutdown();
  server->Wait();
  server.reset();
  const testing::CommandResult after = testing::Inspect("summary --db " + db + " --terrain demo", dir.path().string());
  ASSERT_EQ(after.code, 0) << after.err;
  EXPECT_NE(after.out.find("server stopped"), std::string::npos) << after.out;
  EXPECT_NE(after.out.find("1 wheels, 7 steps"), std::string::npos) << after.out;
}

}  // namespace
}  // namespace vtim
