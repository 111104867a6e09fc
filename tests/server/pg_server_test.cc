// vtim-server and vtim-import on a PostgreSQL database (a server the test starts):
// the demo imported into it is served, ruts made through the server are checkpointed
// into it and survive a kill -9, and a second server on the same database is refused
// naming the first, whose advisory lock ends with its connection.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "support/pg_server.h"
#include "support/commands.h"
#include "support/server_process.h"
#include "support/terrain_client.h"
#include "vtim/db/store.h"

namespace vtim {
namespace {

using testing::ServerProcess;
using testing::RunCommand;

TEST(PostgresServer, ServesAnImportedTerrainAndItsCheckpointedRutsSurviveAKill) {
  VTIM_REQUIRE_POSTGRES(pg);
  const std::string uri = pg->NewDatabaseUri("serve");
  const auto [code, output] = RunCommand(std::string(VTIM_IMPORT_BIN) + " demo --db '" + uri + "'");
  ASSERT_EQ(code, 0) << output;

  testing::Surface rutted;
  {
    ServerProcess first(VTIM_SERVER_BIN, uri);
    ASSERT_FALSE(first.address().empty()) << first.log();
    auto stub = testing::Connect(first.address());
    const testing::Surface pristine = testing::QuerySurface(stub.get(), 100, 100, 100.5, 100.2);
    ASSERT_TRUE(pristine.status.ok()) << pristine.status.error_message();
    const std::string session = testing::OpenSession(stub.get(), "pg");
    ASSERT_FALSE(session.empty());
    for (int i = 0; i < 5; ++i) {
      grpc::ClientContext ctx;
      testing::SetDeadline(&ctx);
      v1::ApplyLoadsResponse resp;
      grpc::Status s = stub->ApplyLoads(&ctx, testing::LoadPatch(session, 100.1, 100.05), &resp);
      ASSERT_TRUE(s.ok()) << s.error_message();
    }
    v1::CheckpointResponse cp;
    grpc::Status c = testing::Checkpoint(stub.get(), &cp);
    ASSERT_TRUE(c.ok()) << c.error_message();
    rutted = testing::QuerySurface(stub.get(), 100, 100, 100.5, 100.2);
    ASSERT_TRUE(rutted.status.ok());
    ASSERT_FALSE(rutted == pristine) << "the loads left no rut";

    // A second server on the database is refused, naming the first.
    ServerProcess second(VTIM_SERVER_BIN, uri);
    EXPECT_TRUE(second.address().empty()) << "a second server listens on " << second.address();
    EXPECT_EQ(second.WaitExit(), 1) << second.log();
    EXPECT_NE(second.log().find("another writer has this database"), std::string::npos) << second.log();
    EXPECT_NE(second.log().find("pid " + std::to_string(first.pid())), std::string::npos) << second.log();
    // A reader sees the checkpoint beside the running server.
    StoreOptions ro;
    ro.read_only = true;
    StatusOr<std::unique_ptr<Store>> reader = Store::Open(uri, ro);
    ASSERT_TRUE(reader.ok()) << reader.status().ToString();
    StatusOr<TerrainInfo> demo = (*reader)->FindTerrain("demo");
    ASSERT_TRUE(demo.ok());
    EXPECT_GT(*(*reader)->CountSoilStateTiles(demo->grid.terrain), 0);
    EXPECT_GT(*(*reader)->DurableStep(), 0u);
    EXPECT_TRUE((*reader)->CheckIntegrity().ok());
    first.Kill();  // kill -9: PostgreSQL ends its connection, and the lock with it
  }
  ServerProcess again(VTIM_SERVER_BIN, uri);
  ASSERT_FALSE(again.address().empty()) << again.log();
  auto stub = testing::Connect(again.address());
  const testing::Surface after = testing::QuerySurface(stub.get(), 100, 100, 100.5, 100.2);
  ASSERT_TRUE(after.status.ok());
  EXPECT_TRUE(after == rutted) << "the checkpointed ruts came back from PostgreSQL";
}

}  // namespace
}  // namespace vtim
