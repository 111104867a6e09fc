// The server's memory budget (--memory-budget-mb, EngineOptions::memory_budget_bytes):
// tile caches that alone pass it stop the start; sessions and a step's soil regions
// beyond what is left are refused with RESOURCE_EXHAUSTED naming the budget, before
// any work, and the terrain stays as it was; memory given back is used again.
#include <gtest/gtest.h>

#include <string>
#include <vector>

#include "support/demo_database.h"
#include "support/temp_dir.h"
#include "support/terrain_client.h"
#include "vtim/server/server.h"

namespace vtim {
namespace {

using testing::TempDir;

ServerOptions Budgeted(const std::string& db, uint64_t mib) {
  ServerOptions o;
  o.db_path = db;
  o.listen = "127.0.0.1:0";
  o.checkpoint_interval_s = 0;
  o.engine.cache_tiles = 256;
  o.engine.soil_cache_tiles = 16;
  o.engine.memory_budget_bytes = mib << 20;
  return o;
}

void ExpectWords(const std::string& message, const std::vector<std::string>& words) {
  for (const std::string& w : words) EXPECT_NE(message.find(w), std::string::npos) << "'" << message << "'";
}

TEST(MemoryBudget, TileCachesThatAlonePassTheBudgetStopTheStartNamingBoth) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  ServerOptions o = Budgeted(db, 16);
  o.engine.cache_tiles = 1024;  // 38 MiB of surface slots
  auto s = Server::Start(o);
  ASSERT_FALSE(s.ok());
  EXPECT_EQ(s.status().code(), Status::Code::kResourceExhausted);
  ExpectWords(s.status().message(), {"the tile caches (--cache-tiles 1024: 38.0 MiB; --soil-cache-tiles 16",
                                     "memory budget of 16.0 MiB (--memory-budget-mb)"});
}

TEST(MemoryBudget, SessionsAndRegionsBeyondTheBudgetAreRefusedBeforeAnyWorkAndMemoryGivenBackIsUsedAgain) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  auto started = Server::Start(Budgeted(db, 96));
  ASSERT_TRUE(started.ok()) << started.status().ToString();
  std::unique_ptr<Server> server = std::move(started).value();
  auto stub = testing::Connect(server->address());
  const std::string loads = testing::OpenSession(stub.get(), "loads", 0);
  ASSERT_FALSE(loads.empty());

  // Vehicles of 64 paper tires (691,200 elements, 13.2 MiB each) until the budget is spent.
  auto vehicle = [&](grpc::Status* status) {
    v1::OpenSessionRequest req;
    req.set_terrain("demo");
    for (int i = 0; i < 64; ++i) req.add_wheels()->mutable_tire()->set_preset("paper");
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::OpenSessionResponse resp;
    *status = stub->OpenSession(&ctx, req, &resp);
    return resp.session();
  };
  std::vector<std::string> open;
  grpc::Status refused;
  for (int k = 0; k < 16; ++k) {
    grpc::Status s;
    const std::string id = vehicle(&s);
    if (!s.ok()) {
      refused = s;
      break;
    }
    open.push_back(id);
  }
  ASSERT_GE(open.size(), 1u);
  ASSERT_LT(open.size(), 16u) << "96 MiB holds fewer than 16 sessions of 13 MiB";
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << refused.error_message();
  ExpectWords(refused.error_message(), {"a session of 691200 tire elements needs 13.2 MiB", "left of the server's",
                                        "memory budget of 96.0 MiB (--memory-budget-mb)"});
  v1::Stats stats;
  ASSERT_TRUE(testing::GetStats(stub.get(), &stats).ok());
  EXPECT_EQ(stats.sessions(), open.size() + 1) << "the refused session was not opened";

  // One ApplyLoads over 40 m x 40 m: 4e5 columns of 12 layers, far past what is left.
  const testing::Region before = testing::ReadRegion(stub.get(), 99, 59, 102, 62);
  ASSERT_TRUE(before.status.ok());
  v1::ApplyLoadsRequest wide;
  wide.set_session(loads);
  wide.set_dt(0.05);
  for (int j = 0; j <= 40; ++j) {
    for (int i = 0; i <= 40; ++i) {
      v1::SurfaceLoad* l = wide.add_loads();
      l->set_x(80 + i);
      l->set_y(40 + j);
      l->set_area(0.01);
      l->set_fz(0.01 * 100e3);
    }
  }
  {
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::ApplyLoadsResponse resp;
    const grpc::Status s = stub->ApplyLoads(&ctx, wide, &resp);
    EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
    ExpectWords(s.error_message(), {"the step's soil regions", "soil nodes)", "memory budget of 96.0 MiB"});
  }
  ASSERT_TRUE(testing::GetStats(stub.get(), &stats).ok());
  EXPECT_EQ(stats.steps(), 0u) << "the refused loads took no step";
  const testing::Region after = testing::ReadRegion(stub.get(), 99, 59, 102, 62);
  EXPECT_TRUE(after == before) << "the refused loads changed the soil";

  // A small patch fits; a closed vehicle's memory opens another.
  {
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::ApplyLoadsResponse resp;
    EXPECT_TRUE(stub->ApplyLoads(&ctx, testing::LoadPatch(loads, 100, 60), &resp).ok());
  }
  {
    v1::CloseSessionRequest req;
    req.set_session(open.back());
    grpc::ClientContext ctx;
    v1::CloseSessionResponse resp;
    ASSERT_TRUE(stub->CloseSession(&ctx, req, &resp).ok());
  }
  grpc::Status again;
  EXPECT_FALSE(vehicle(&again).empty()) << again.error_message();
  server->Shutdown();
  server->Wait();
}

}  // namespace
}  // namespace vtim
