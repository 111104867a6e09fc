// Disk trouble under a real server process: a file that may not grow (RLIMIT_FSIZE,
// the same failed write as a full disk, and available to any user in CI), a
// database file that cannot be written, and a soil tile damaged by hand in the file.
// Writes fail with a status that names the cause, the log says it, reads go on,
// nothing acknowledged is lost, and a bad tile is quarantined while the rest serves.
#include <grp.h>
#include <gtest/gtest.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iterator>

#include "support/demo_database.h"
#include "support/raw_store.h"
#include "support/server_process.h"
#include "support/temp_dir.h"
#include "support/terrain_client.h"

namespace vtim {
namespace {

using testing::ServerProcess;
using testing::TempDir;

// Two tracks on soil tiles of their own: (15, 9) and (31, 15).
constexpr double kAX = 98.0, kAY = 60.0, kBX = 200.0, kBY = 100.0;

testing::Surface TrackA(v1::Terrain::Stub* s) { return testing::QuerySurface(s, kAX - 0.3, kAY - 0.3, kAX + 0.6, kAY + 0.3); }
testing::Surface TrackB(v1::Terrain::Stub* s) { return testing::QuerySurface(s, kBX - 0.3, kBY - 0.3, kBX + 0.6, kBY + 0.3); }

grpc::Status Roll(v1::Terrain::Stub* stub, const std::string& session, double x, double y, int steps,
                  v1::StepWheelsResponse* last = nullptr) {
  for (int k = 0; k < steps; ++k) {
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::StepWheelsResponse resp;
    grpc::Status s = stub->StepWheels(&ctx, testing::RollingStep(session, x + 0.01 * k, y), &resp);
    if (!s.ok()) return s;
    if (last) *last = resp;
  }
  return grpc::Status::OK;
}

// A demo file with `steps` steps of a wheel on track A made durable (the server stopped
// cleanly); the ground over the track then.
testing::Surface MakeDurableTrack(const std::string& db, int steps) {
  EXPECT_TRUE(testing::MakeDemoDatabase(db).ok());
  ServerProcess server(VTIM_SERVER_BIN, db);
  EXPECT_FALSE(server.address().empty()) << server.log();
  auto stub = testing::Connect(server.address());
  const std::string session = testing::OpenSession(stub.get(), "before the trouble");
  EXPECT_TRUE(Roll(stub.get(), session, kAX, kAY, steps).ok());
  const testing::Surface a = TrackA(stub.get());
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.log();
  return a;
}

// Whether user `uid` may run `binary` (its folders open to others): 0, or the errno.
int RunnableAs(uid_t uid, gid_t gid, const char* binary) {
  const pid_t child = fork();
  if (child == 0) {
    if (setgroups(0, nullptr) != 0 || setgid(gid) != 0 || setuid(uid) != 0) _exit(EPERM);
    _exit(access(binary, X_OK) == 0 ? 0 : errno);
  }
  int status = 0;
  waitpid(child, &status, 0);
  return WIFEXITED(status) ? WEXITSTATUS(status) : EINVAL;
}

void ExpectRefused(const grpc::Status& s, grpc::StatusCode code, const std::vector<std::string>& words) {
  EXPECT_EQ(s.error_code(), code) << s.error_message();
  for (const std::string& w : words) EXPECT_NE(s.error_message().find(w), std::string::npos) << s.error_message();
}

TEST(DiskFault, AFileThatMayNotGrowRefusesWritesNamingTheCauseAndLosesNothingAcknowledged) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  const testing::Surface a = MakeDurableTrack(db, 10);
  ASSERT_TRUE(a.status.ok());
  // Every file of the server may grow to 1 MiB: the next soil tile (1.6 MB) does not fit.
  testing::ServerProcessOptions o;
  o.file_size_limit = 1 << 20;
  o.args = {"--checkpoint-interval", "0"};
  ServerProcess server(VTIM_SERVER_BIN, db, o);
  ASSERT_FALSE(server.address().empty()) << server.log();
  auto stub = testing::Connect(server.address());
  const std::string session = testing::OpenSession(stub.get(), "on a full disk");
  v1::StepWheelsResponse last;
  ASSERT_TRUE(Roll(stub.get(), session, kBX, kBY, 5, &last).ok()) << "steps are applied in memory";
  EXPECT_EQ(last.step(), 15u) << "numbered on from the durable step 10";
  const testing::Surface b = TrackB(stub.get());
  v1::CheckpointResponse cp;
  const grpc::Status full = testing::Checkpoint(stub.get(), &cp);
  ExpectRefused(full, grpc::StatusCode::RESOURCE_EXHAUSTED, {"writing soil tiles", "File too large", "may not grow"});
  EXPECT_NE(server.WaitForLog("writing the soil state failed", std::chrono::seconds(5)), "") << server.log();
  EXPECT_NE(server.log().find("File too large"), std::string::npos);
  // Steps are refused, naming the cause; reads are served and show every acknowledged step.
  ExpectRefused(Roll(stub.get(), session, kBX, kBY, 1), grpc::StatusCode::RESOURCE_EXHAUSTED,
                {"steps are refused", "File too large"});
  grpc::ClientContext lctx;
  testing::SetDeadline(&lctx);
  v1::ApplyLoadsResponse lr;
  ExpectRefused(stub->ApplyLoads(&lctx, testing::LoadPatch(session, kBX, kBY + 1), &lr),
                grpc::StatusCode::RESOURCE_EXHAUSTED, {"File too large"});
  EXPECT_TRUE(TrackA(stub.get()) == a);
  EXPECT_TRUE(TrackB(stub.get()) == b);
  const testing::Region region = testing::ReadRegion(stub.get(), kBX - 1, kBY - 1, kBX + 1, kBY + 1);
  EXPECT_TRUE(region.status.ok() && !region.tiles.empty()) << region.status.error_message();
  v1::Stats stats;
  ASSERT_TRUE(testing::GetStats(stub.get(), &stats).ok());
  EXPECT_NE(stats.write_error().find("File too large"), std::string::npos) << stats.write_error();
  EXPECT_GE(stats.write_failures(), 1u);
  EXPECT_EQ(stats.durable_step(), 10u);
  EXPECT_EQ(stats.steps(), 15u) << "no refused step took a number";
  // The disk is freed: the next checkpoint writes everything acknowledged.
  const rlimit unlimited{RLIM_INFINITY, RLIM_INFINITY};
  ASSERT_EQ(prlimit(server.pid(), RLIMIT_FSIZE, &unlimited, nullptr), 0);
  ASSERT_TRUE(testing::Checkpoint(stub.get(), &cp).ok());
  EXPECT_EQ(cp.step(), 15u);
  EXPECT_NE(server.WaitForLog("written again", std::chrono::seconds(5)), "") << server.log();
  ASSERT_TRUE(Roll(stub.get(), session, kBX, kBY + 1, 1, &last).ok()) << "steps are accepted again";
  EXPECT_EQ(last.step(), 16u);
  server.Kill();  // no clean stop: what is in the file is what the checkpoints wrote
  ServerProcess again(VTIM_SERVER_BIN, db);
  ASSERT_FALSE(again.address().empty()) << again.log();
  auto stub2 = testing::Connect(again.address());
  EXPECT_TRUE(TrackA(stub2.get()) == a) << "the durable state before the full disk is intact";
  EXPECT_TRUE(TrackB(stub2.get()) == b) << "the steps acknowledged while the disk was full were written";
  ASSERT_TRUE(testing::GetStats(stub2.get(), &stats).ok());
  EXPECT_EQ(stats.durable_step(), 15u);
  testing::RawStore file(db);
  EXPECT_EQ(file.IntegrityCheck(), "ok");
}

TEST(DiskFault, ADatabaseThatCannotBeWrittenServesReadsRefusesWritesAndRecoversWhenWritable) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  const testing::Surface a = MakeDurableTrack(db, 10);
  ASSERT_TRUE(a.status.ok());
  // Root may write any file, so as root the server runs as nobody, owning the folder.
  testing::ServerProcessOptions o;
  o.args = {"--checkpoint-interval", "0.2"};
  if (geteuid() == 0) {
    if (const int e = RunnableAs(65534, 65534, VTIM_SERVER_BIN); e != 0) {
      GTEST_SKIP() << "as root the server must run as user nobody (65534) to meet a file it cannot write, and "
                   << "nobody cannot run " << VTIM_SERVER_BIN << ": " << std::strerror(e)
                   << " (give its folders o+x, or run the test as another user)";
    }
    o.uid = o.gid = 65534;
    for (const auto& p : {dir.path(), std::filesystem::path(db)}) ASSERT_EQ(chown(p.c_str(), 65534, 65534), 0);
  }
  ASSERT_EQ(chmod(db.c_str(), 0444), 0);
  ServerProcess server(VTIM_SERVER_BIN, db, o);
  ASSERT_FALSE(server.address().empty()) << server.log();
  EXPECT_NE(server.log().find("cannot be written (Permission denied)"), std::string::npos) << server.log();
  EXPECT_NE(server.log().find("serving reads only"), std::string::npos) << server.log();
  auto stub = testing::Connect(server.address());
  EXPECT_TRUE(TrackA(stub.get()) == a) << "reads are served";
  const testing::Region region = testing::ReadRegion(stub.get(), kAX - 1, kAY - 1, kAX + 1, kAY + 1);
  EXPECT_TRUE(region.status.ok() && !region.tiles.empty()) << region.status.error_message();
  const std::string session = testing::OpenSession(stub.get(), "read-only");
  ASSERT_FALSE(session.empty());
  const std::vector<std::string> cause = {"demo.sqlite cannot be written (Permission denied)"};
  ExpectRefused(Roll(stub.get(), session, kBX, kBY, 1), grpc::StatusCode::FAILED_PRECONDITION, cause);
  ExpectRefused(testing::Checkpoint(stub.get()), grpc::StatusCode::FAILED_PRECONDITION, cause);
  {
    v1::CreateSnapshotRequest req;
    req.set_terrain("demo");
    req.set_name("while read-only");
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::CreateSnapshotResponse resp;
    ExpectRefused(stub->CreateSnapshot(&ctx, req, &resp), grpc::StatusCode::FAILED_PRECONDITION, cause);
  }
  v1::Stats stats;
  ASSERT_TRUE(testing::GetStats(stub.get(), &stats).ok());
  EXPECT_NE(stats.write_error().find("Permission denied"), std::string::npos) << stats.write_error();
  EXPECT_EQ(stats.steps(), 10u);
  std::this_thread::sleep_for(std::chrono::milliseconds(600));  // a few periodic checkpoints fail
  // Writable again: the server opens the file again for writing and goes on.
  ASSERT_EQ(chmod(db.c_str(), 0644), 0);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  v1::CheckpointResponse cp;
  ASSERT_TRUE(testing::Checkpoint(stub.get(), &cp).ok());
  EXPECT_NE(server.WaitForLog("can be written again", std::chrono::seconds(5)), "") << server.log();
  EXPECT_NE(server.WaitForLog("checkpoints succeed again", std::chrono::seconds(5)), "") << server.log();
  const std::string log = server.log();
  size_t said = 0;
  for (size_t at = log.find("vtim-server: checkpoint failed"); at != std::string::npos;
       at = log.find("vtim-server: checkpoint failed", at + 1)) {
    ++said;
  }
  EXPECT_EQ(said, 1u) << "the periodic checkpoint says a failure once, not every 0.2 s:\n" << log;
  v1::StepWheelsResponse last;
  ASSERT_TRUE(Roll(stub.get(), session, kBX, kBY, 3, &last).ok());
  EXPECT_EQ(last.step(), 13u);
  const testing::Surface b = TrackB(stub.get());
  const grpc::Status written = testing::Checkpoint(stub.get(), &cp);
  ASSERT_TRUE(written.ok()) << written.error_message() << "\n" << server.log();
  EXPECT_EQ(cp.step(), 13u);
  server.Kill();
  ServerProcess again(VTIM_SERVER_BIN, db);
  ASSERT_FALSE(again.address().empty()) << again.log();
  auto stub2 = testing::Connect(again.address());
  EXPECT_TRUE(TrackA(stub2.get()) == a);
  EXPECT_TRUE(TrackB(stub2.get()) == b);
}

std::string FileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>());
}

// Every write call of a read-only server, each refused with FAILED_PRECONDITION and `cause`.
void ExpectWritesRefused(v1::Terrain::Stub* stub, const std::string& session, const std::string& cause) {
  ExpectRefused(Roll(stub, session, kBX, kBY, 1), grpc::StatusCode::FAILED_PRECONDITION, {cause});
  ExpectRefused(testing::Checkpoint(stub), grpc::StatusCode::FAILED_PRECONDITION, {cause});
  {
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::ApplyLoadsResponse lr;
    ExpectRefused(stub->ApplyLoads(&ctx, testing::LoadPatch(session, kBX, kBY + 1), &lr),
                  grpc::StatusCode::FAILED_PRECONDITION, {cause});
  }
  {
    v1::CreateSnapshotRequest req;
    req.set_terrain("demo");
    req.set_name("while read-only");
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::CreateSnapshotResponse resp;
    ExpectRefused(stub->CreateSnapshot(&ctx, req, &resp), grpc::StatusCode::FAILED_PRECONDITION, {cause});
  }
  {
    v1::ResetToSnapshotRequest req;
    req.set_terrain("demo");
    req.set_name("pristine");
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::ResetToSnapshotResponse resp;
    ExpectRefused(stub->ResetToSnapshot(&ctx, req, &resp), grpc::StatusCode::FAILED_PRECONDITION, {cause});
  }
}

TEST(DiskFault, ServedReadOnlyAsAskedItAnswersReadsRefusesWritesAndLeavesTheFileAsItWas) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  const testing::Surface a = MakeDurableTrack(db, 10);
  ASSERT_TRUE(a.status.ok());
  const std::string bytes = FileBytes(db);
  testing::ServerProcessOptions o;
  o.args = {"--read-only", "--checkpoint-interval", "0.2"};
  ServerProcess reader(VTIM_SERVER_BIN, db, o);
  ASSERT_FALSE(reader.address().empty()) << reader.log();
  EXPECT_NE(reader.log().find("serving reads only"), std::string::npos) << reader.log();
  // It takes no writer lock: a second read-only server and the writer start beside it.
  ServerProcess another(VTIM_SERVER_BIN, db, o);
  ASSERT_FALSE(another.address().empty()) << another.log();
  auto stub = testing::Connect(reader.address());
  EXPECT_TRUE(TrackA(stub.get()) == a) << "reads are served";
  const testing::Region region = testing::ReadRegion(stub.get(), kAX - 1, kAY - 1, kAX + 1, kAY + 1);
  EXPECT_TRUE(region.status.ok() && !region.tiles.empty()) << region.status.error_message();
  const std::string session = testing::OpenSession(stub.get(), "read-only");
  ASSERT_FALSE(session.empty());
  ExpectWritesRefused(stub.get(), session, "demo.sqlite is open read-only (as asked)");
  v1::Stats stats;
  ASSERT_TRUE(testing::GetStats(stub.get(), &stats).ok());
  EXPECT_EQ(stats.steps(), 10u);
  EXPECT_EQ(reader.Stop(SIGTERM), 0) << reader.log();
  for (const char* quiet : {"final checkpoint failed", "recording sessions failed", "checkpoint failed: "}) {
    EXPECT_EQ(reader.log().find(quiet), std::string::npos) << "nothing to write, no failure to say:\n" << reader.log();
  }
  EXPECT_EQ(another.Stop(SIGTERM), 0) << another.log();
  EXPECT_TRUE(FileBytes(db) == bytes) << "a read-only server changed the file";
  ServerProcess writer(VTIM_SERVER_BIN, db);
  ASSERT_FALSE(writer.address().empty()) << writer.log();
  auto wstub = testing::Connect(writer.address());
  EXPECT_TRUE(Roll(wstub.get(), testing::OpenSession(wstub.get(), "writer"), kBX, kBY, 1).ok());
}

TEST(DiskFault, AFileInAFolderThatCannotBeWrittenIsServedReadOnlyNamingTheFolder) {
  TempDir dir;
  const std::filesystem::path folder = std::filesystem::path(dir.path()) / "read-only";
  std::filesystem::create_directory(folder);
  const std::string db = (folder / "demo.sqlite").string();
  const testing::Surface a = MakeDurableTrack(db, 10);
  ASSERT_TRUE(a.status.ok());
  std::filesystem::remove(db + ".lock");  // what a copy of the file into the folder would be
  ASSERT_FALSE(std::filesystem::exists(db + "-wal") || std::filesystem::exists(db + "-shm"))
      << "a clean stop leaves no -wal and -shm";
  const std::string bytes = FileBytes(db);
  // The file may be written, its folder not: SQLite cannot make demo.sqlite-wal there.
  // Root may write any folder, so as root the server runs as nobody, owning the file.
  testing::ServerProcessOptions o;
  o.args = {"--checkpoint-interval", "0.2"};
  if (geteuid() == 0) {
    if (const int e = RunnableAs(65534, 65534, VTIM_SERVER_BIN); e != 0) {
      GTEST_SKIP() << "as root the server must run as user nobody (65534) to meet a folder it cannot write: "
                   << std::strerror(e);
    }
    o.uid = o.gid = 65534;
    ASSERT_EQ(chown(db.c_str(), 65534, 65534), 0);
    ASSERT_EQ(chmod(dir.path().c_str(), 0755), 0);
  }
  ASSERT_EQ(chmod(folder.c_str(), 0555), 0);
  ServerProcess server(VTIM_SERVER_BIN, db, o);
  ASSERT_FALSE(server.address().empty()) << server.log();
  const std::string cause = "demo.sqlite cannot be written: its folder " + folder.string() +
                            " cannot be written (Permission denied)";
  EXPECT_NE(server.log().find(cause), std::string::npos) << server.log();
  EXPECT_NE(server.log().find("serving reads only"), std::string::npos) << server.log();
  auto stub = testing::Connect(server.address());
  EXPECT_TRUE(TrackA(stub.get()) == a) << "reads are served";
  const std::string session = testing::OpenSession(stub.get(), "read-only folder");
  ASSERT_FALSE(session.empty());
  ExpectWritesRefused(stub.get(), session, cause);
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.log();
  EXPECT_TRUE(FileBytes(db) == bytes);
  ASSERT_EQ(chmod(folder.c_str(), 0755), 0);
  // Writable again: served and written as ever.
  ServerProcess again(VTIM_SERVER_BIN, db);
  ASSERT_FALSE(again.address().empty()) << again.log();
  auto stub2 = testing::Connect(again.address());
  EXPECT_TRUE(TrackA(stub2.get()) == a);
  EXPECT_TRUE(Roll(stub2.get(), testing::OpenSession(stub2.get(), "writable"), kBX, kBY, 1).ok());
}

TEST(DiskFault, ASoilTileFailingItsChecksumIsReportedAndQuarantinedWhileTheRestServes) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  testing::Surface b;
  {
    ServerProcess server(VTIM_SERVER_BIN, db);
    ASSERT_FALSE(server.address().empty()) << server.log();
    auto stub = testing::Connect(server.address());
    const std::string session = testing::OpenSession(stub.get(), "two tracks");
    ASSERT_TRUE(Roll(stub.get(), session, kAX, kAY, 5).ok());
    ASSERT_TRUE(Roll(stub.get(), session, kBX, kBY, 5).ok());
    b = TrackB(stub.get());
    EXPECT_EQ(server.Stop(SIGTERM), 0);
  }
  std::string damaged;
  {
    testing::RawStore file(db);
    ASSERT_TRUE(file.CorruptSoilTile(15, 9)) << file.error();
    damaged = file.SoilTileHex(15, 9);
    ASSERT_FALSE(damaged.empty());
  }
  ServerProcess server(VTIM_SERVER_BIN, db);
  ASSERT_FALSE(server.address().empty()) << server.log();
  auto stub = testing::Connect(server.address());
  // The bad tile: reported with its terrain and tile, in the status and the log.
  const testing::Surface bad = TrackA(stub.get());
  ExpectRefused(bad.status, grpc::StatusCode::DATA_LOSS, {"terrain 'demo' tile (15, 9)", "checksum", "quarantined"});
  EXPECT_NE(server.WaitForLog("quarantined soil tile (15, 9) of terrain 'demo'", std::chrono::seconds(5)), "")
      << server.log();
  ExpectRefused(TrackA(stub.get()).status, grpc::StatusCode::DATA_LOSS, {"soil tile (15, 9)", "is quarantined"});
  const std::string session = testing::OpenSession(stub.get(), "after the damage");
  ExpectRefused(Roll(stub.get(), session, kAX, kAY, 1), grpc::StatusCode::DATA_LOSS, {"(15, 9)"});
  ExpectRefused(testing::ReadRegion(stub.get(), kAX - 1, kAY - 1, kAX + 1, kAY + 1).status, grpc::StatusCode::DATA_LOSS,
                {"(15, 9)"});
  v1::Stats stats;
  ASSERT_TRUE(testing::GetStats(stub.get(), &stats).ok());
  ASSERT_EQ(stats.quarantined_tiles_size(), 1);
  EXPECT_EQ(stats.quarantined_tiles(0).terrain(), "demo");
  EXPECT_EQ(stats.quarantined_tiles(0).kind(), "soil");
  EXPECT_EQ(stats.quarantined_tiles(0).tx(), 15);
  EXPECT_EQ(stats.quarantined_tiles(0).ty(), 9);
  EXPECT_NE(stats.quarantined_tiles(0).reason().find("checksum mismatch"), std::string::npos);
  EXPECT_EQ(stats.steps(), 10u) << "the refused step took no number";
  // The rest of the terrain: read and stepped as before, and checkpointed.
  EXPECT_TRUE(TrackB(stub.get()) == b);
  ASSERT_TRUE(Roll(stub.get(), session, kBX, kBY, 3).ok());
  v1::CheckpointResponse cp;
  ASSERT_TRUE(testing::Checkpoint(stub.get(), &cp).ok());
  EXPECT_EQ(cp.step(), 13u);
  EXPECT_GE(cp.tiles_written(), 1u);
  EXPECT_EQ(server.Stop(SIGTERM), 0);
  {
    testing::RawStore file(db);
    EXPECT_EQ(file.SoilTileHex(15, 9), damaged) << "the quarantined tile was not overwritten";
    EXPECT_EQ(file.IntegrityCheck(), "ok");
  }
  // The way out: a reset to a snapshot replaces the tile.
  ServerProcess again(VTIM_SERVER_BIN, db);
  ASSERT_FALSE(again.address().empty()) << again.log();
  auto stub2 = testing::Connect(again.address());
  EXPECT_EQ(TrackA(stub2.get()).status.error_code(), grpc::StatusCode::DATA_LOSS);
  v1::ResetToSnapshotRequest reset;
  reset.set_terrain("demo");
  reset.set_name("pristine");
  grpc::ClientContext ctx;
  testing::SetDeadline(&ctx);
  v1::ResetToSnapshotResponse rr;
  ASSERT_TRUE(stub2->ResetToSnapshot(&ctx, reset, &rr).ok());
  const testing::Surface clean = TrackA(stub2.get());
  ASSERT_TRUE(clean.status.ok()) << clean.status.error_message();
  for (float c : clean.change) EXPECT_EQ(c, 0.0f);
  ASSERT_TRUE(testing::GetStats(stub2.get(), &stats).ok());
  EXPECT_EQ(stats.quarantined_tiles_size(), 0);
}

}  // namespace
}  // namespace vtim
