// One writer per database, one server per address: a second server, or an import,
// on a database that a server serves is refused naming the file and the process
// that holds it; a second server on a port in use is refused; the first server goes
// on serving, and readers (vtim-inspect's read-only store) still read.
#include <gtest/gtest.h>

#include <cstdio>
#include <string>

#include "support/demo_database.h"
#include "support/commands.h"
#include "support/server_process.h"
#include "support/temp_dir.h"
#include "support/terrain_client.h"
#include "vtim/db/store.h"

namespace vtim {
namespace {

using testing::ServerProcess;
using testing::RunCommand;
using testing::TempDir;

TEST(OneWriter, ASecondServerOrAnImportOnAServedDatabaseIsRefusedNamingTheHolder) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  ServerProcess first(VTIM_SERVER_BIN, db);
  ASSERT_FALSE(first.address().empty()) << first.log();
  const std::string holder = "vtim-server (pid " + std::to_string(first.pid()) + ")";

  // A second server on the same file does not start.
  ServerProcess second(VTIM_SERVER_BIN, db);
  ASSERT_TRUE(second.address().empty()) << "a second server listens on " << second.address();  // (and is killed)
  EXPECT_EQ(second.WaitExit(), 1) << second.log();
  EXPECT_NE(second.log().find(db + " is in use by " + holder), std::string::npos) << second.log();

  // An import into it is refused too, and writes nothing.
  const auto [code, output] = RunCommand(std::string(VTIM_IMPORT_BIN) + " demo --db " + db + " --terrain second");
  EXPECT_EQ(code, 1) << output;
  EXPECT_NE(output.find("is in use by " + holder), std::string::npos) << output;

  // So does a writable store in this process; a read-only one opens and reads.
  EXPECT_EQ(Store::Open(db).status().code(), Status::Code::kFailedPrecondition);
  StoreOptions read_only;
  read_only.read_only = true;
  StatusOr<std::unique_ptr<Store>> reader = Store::Open(db, read_only);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  std::vector<TerrainInfo> terrains;
  ASSERT_TRUE((*reader)->ListTerrains(&terrains).ok());
  EXPECT_EQ(terrains.size(), 1u) << "the import added no terrain";

  // The first server still serves; once it has stopped, the file can be written again.
  auto stub = testing::Connect(first.address());
  EXPECT_FALSE(testing::QuerySurface(stub.get(), 100, 100, 100.5, 100).height.empty());
  EXPECT_EQ(first.Stop(SIGTERM), 0) << first.log();
  EXPECT_TRUE(Store::Open(db).ok()) << "the lock went with the server";
}

// A killed server leaves no lock behind: the kernel drops it with the process.
TEST(OneWriter, AKilledServersLockGoesWithIt) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  {
    ServerProcess first(VTIM_SERVER_BIN, db);
    ASSERT_FALSE(first.address().empty()) << first.log();
    first.Kill();
  }
  ServerProcess again(VTIM_SERVER_BIN, db);
  EXPECT_FALSE(again.address().empty()) << again.log();
}

// One server an address: gRPC's SO_REUSEPORT would let a second bind the same port
// (and take new connections at random); it is refused instead.
TEST(OneWriter, ASecondServerOnAPortInUseRefusesToStart) {
  TempDir dir;
  const std::string a = dir.File("a.sqlite"), b = dir.File("b.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(a).ok());
  ASSERT_TRUE(testing::MakeDemoDatabase(b).ok());
  ServerProcess first(VTIM_SERVER_BIN, a);
  ASSERT_FALSE(first.address().empty()) << first.log();
  testing::ServerProcessOptions same;
  same.listen = first.address();
  ServerProcess second(VTIM_SERVER_BIN, b, same);
  ASSERT_TRUE(second.address().empty()) << "a second server listens on " << second.address();  // (and is killed)
  EXPECT_EQ(second.WaitExit(), 1) << second.log();
  EXPECT_NE(second.log().find("address in use"), std::string::npos) << second.log();
  auto stub = testing::Connect(first.address());
  EXPECT_FALSE(testing::QuerySurface(stub.get(), 100, 100, 100.5, 100).height.empty());
}

}  // namespace
}  // namespace vtim
