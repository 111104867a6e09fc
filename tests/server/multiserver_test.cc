// Several vtim-servers on one PostgreSQL terrain (docs/ARCHITECTURE.md, "Several
// servers, one terrain"), real server processes on loopback over a PostgreSQL the
// test starts: a step that needs a tile another server owns is refused (ABORTED,
// the owner's address in the message and the trailing metadata vtim-tile-owner)
// and applied nothing; ruts made through one server are seen through another within
// a checkpoint interval; idle tiles move to the next server that steps them; step
// numbers are unique across servers. And the issue's drive: three servers, vehicles
// whose ground moves between them, one server killed with kill -9 mid-drive: no
// acknowledged checkpoint lost, no step applied twice, the database's integrity
// checks clean, and the final ruts those of the same drives through one server.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <memory>
#include <set>
#include <string>
#include <thread>
#include <vector>

#include "support/pg_server.h"
#include "support/commands.h"
#include "support/server_process.h"
#include "support/temp_dir.h"
#include "support/terrain_client.h"
#include "vtim/db/store.h"

namespace vtim {
namespace {

using testing::ServerProcess;
using testing::RunCommand;
using testing::FreePort;
using testing::ServerProcessOptions;

// Checkpoints every 0.25 s, so other servers see ruts within that; tiles idle for
// 0.5 s go back.
constexpr double kInterval = 0.25, kIdleRelease = 0.5;
ServerProcessOptions Shared() {
  ServerProcessOptions o;
  o.args = {"--shared", "--checkpoint-interval", std::to_string(kInterval), "--tile-idle-release",
            std::to_string(kIdleRelease), "--step-threads", "1"};
  return o;
}

std::string OwnerMetadata(const grpc::ClientContext& ctx) {
  const auto& trailing = ctx.GetServerTrailingMetadata();
  auto it = trailing.find("vtim-tile-owner");
  return it == trailing.end() ? "" : std::string(it->second.data(), it->second.size());
}

grpc::Status Apply(v1::Terrain::Stub* stub, const v1::ApplyLoadsRequest& req, v1::ApplyLoadsResponse* resp,
                   std::string* owner = nullptr) {
  grpc::ClientContext ctx;
  testing::SetDeadline(&ctx);
  grpc::Status s = stub->ApplyLoads(&ctx, req, resp);
  if (owner) *owner = OwnerMetadata(ctx);
  return s;
}

// Polls until the surface through `stub` equals `want` (another server's ruts come
// within a checkpoint interval, two counting the owner's); false after `seconds`.
bool SeesWithin(v1::Terrain::Stub* stub, const testing::Surface& want, double x0, double y0, double x1, double y1,
                double seconds) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::duration<double>(seconds);
  do {
    if (testing::QuerySurface(stub, x0, y0, x1, y1) == want) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  } while (std::chrono::steady_clock::now() < until);
  return false;
}

TEST(SharedServers, AStepOnAnotherServersTileIsRefusedNamingItAndRutsAreSeenEverywhere) {
  VTIM_REQUIRE_POSTGRES(pg);
  const std::string uri = pg->NewDatabaseUri("shared");
  const auto [code, output] = RunCommand(std::string(VTIM_IMPORT_BIN) + " demo --db '" + uri + "'");
  ASSERT_EQ(code, 0) << output;
  ServerProcess a(VTIM_SERVER_BIN, uri, Shared());
  ASSERT_FALSE(a.address().empty()) << a.log();
  ServerProcess b(VTIM_SERVER_BIN, uri, Shared());
  ASSERT_FALSE(b.address().empty()) << "a second shared server starts beside the first: " << b.log();
  auto sa = testing::Connect(a.address()), sb = testing::Connect(b.address());
  const std::string on_a = testing::OpenSession(sa.get(), "a", 0), on_b = testing::OpenSession(sb.get(), "b", 0);
  ASSERT_FALSE(on_a.empty());
  ASSERT_FALSE(on_b.empty());
  const testing::Surface pristine = testing::QuerySurface(sb.get(), 100, 100, 100.5, 100.2);

  v1::ApplyLoadsResponse r;
  ASSERT_TRUE(Apply(sa.get(), testing::LoadPatch(on_a, 100.1, 100.05), &r).ok());
  const uint64_t step_a = r.step();

  // B may not write A's tile: ABORTED names the tile, the terrain and A's address,
  // which the metadata carries too; nothing was applied.
  v1::ApplyLoadsRequest there = testing::LoadPatch(on_b, 100.1, 100.05);
  there.set_sequence(1);
  std::string owner;
  grpc::Status refused = Apply(sb.get(), there, &r, &owner);
  ASSERT_EQ(refused.error_code(), grpc::StatusCode::ABORTED) << refused.error_message();
  EXPECT_NE(refused.error_message().find("of terrain 'demo' is owned by vtim-server " + a.address()), std::string::npos)
      << refused.error_message();
  EXPECT_NE(refused.error_message().find("tile ("), std::string::npos) << refused.error_message();
  EXPECT_EQ(owner, a.address());
  // The refused numbered step took no number: sent again (later) with 1 it is applied.
  EXPECT_EQ(testing::QuerySurface(sb.get(), 100, 100, 100.5, 100.2).change, pristine.change)
      << "a refused step changed nothing, and B had no rut of its own to show";

  // Ruts made through A are seen through B within a checkpoint interval.
  const testing::Surface through_a = testing::QuerySurface(sa.get(), 100, 100, 100.5, 100.2);
  ASSERT_FALSE(through_a == pristine);
  EXPECT_TRUE(SeesWithin(sb.get(), through_a, 100, 100, 100.5, 100.2, 4 * kInterval + 2))
      << "B never saw A's rut";

  // Ground far away is B's to step; its step number is of another block than A's.
  const std::string far = testing::OpenSession(sb.get(), "b far", 0);
  ASSERT_TRUE(Apply(sb.get(), testing::LoadPatch(far, 140.1, 140.05), &r).ok());
  EXPECT_NE(r.step(), step_a + 1) << "B numbered its step from A's numbers";
  EXPECT_NE(r.step() / 4096, step_a / 4096) << "steps " << step_a << " and " << r.step() << " share a block";

  // A steps its tile again: B's copy is now older than the database's checkpoint.
  ASSERT_TRUE(Apply(sa.get(), testing::LoadPatch(on_a, 100.1, 100.05), &r).ok());
  // Once A's tile has been idle for --tile-idle-release, A gives it back, written,
  // and B's step (the one refused, numbered 1 again) builds on A's ruts as the
  // database holds them, not on B's older copy.
  std::this_thread::sleep_for(std::chrono::duration<double>(kIdleRelease + 3 * kInterval));
  v1::ApplyLoadsRequest retry = testing::LoadPatch(on_b, 100.1, 100.05);
  retry.set_sequence(1);
  const grpc::Status moved = Apply(sb.get(), retry, &r);
  ASSERT_TRUE(moved.ok()) << "the tile did not move to B: " << moved.error_message() << "\n" << a.log();
  // The same two steps through one server leave the same ground (B read A's checkpoint).
  const testing::Surface through_b = testing::QuerySurface(sb.get(), 100, 100, 100.5, 100.2);
  {
    testing::TempDir dir;
    const std::string file = dir.path().string() + "/one.sqlite";
    ASSERT_EQ(RunCommand(std::string(VTIM_IMPORT_BIN) + " demo --db " + file).first, 0);
    ServerProcess one(VTIM_SERVER_BIN, file);
    auto so = testing::Connect(one.address());
    const std::string s = testing::OpenSession(so.get(), "one", 0);
    for (int i = 0; i < 3; ++i) ASSERT_TRUE(Apply(so.get(), testing::LoadPatch(s, 100.1, 100.05), &r).ok());
    EXPECT_TRUE(testing::QuerySurface(so.get(), 100, 100, 100.5, 100.2) == through_b)
        << "three steps through two servers differ from the same three through one";
  }
  EXPECT_TRUE(SeesWithin(sa.get(), through_b, 100, 100, 100.5, 100.2, 4 * kInterval + 2)) << "A never saw B's rut";

  // Snapshots need every server's tiles at one instant: refused while shared.
  grpc::ClientContext ctx;
  testing::SetDeadline(&ctx);
  v1::CreateSnapshotRequest snap;
  snap.set_terrain("demo");
  snap.set_name("x");
  v1::CreateSnapshotResponse snapped;
  EXPECT_EQ(sa->CreateSnapshot(&ctx, snap, &snapped).error_code(), grpc::StatusCode::FAILED_PRECONDITION);

  // A lone server is refused while shared ones run, and --shared needs PostgreSQL.
  ServerProcess lone(VTIM_SERVER_BIN, uri);
  EXPECT_TRUE(lone.address().empty()) << lone.log();
  EXPECT_EQ(lone.WaitExit(), 1) << lone.log();
  testing::TempDir dir;
  ServerProcess on_file(VTIM_SERVER_BIN, dir.path().string() + "/x.sqlite", Shared());
  EXPECT_EQ(on_file.WaitExit(), 1) << on_file.log();
  EXPECT_NE(on_file.log().find("--shared needs a PostgreSQL --db"), std::string::npos) << on_file.log();
}

// The Python client follows the owner as the C++ one does (tests/clients/client_test.cc):
// tests/python/follow_owner_test.py on two shared servers, A owning the ground.
TEST(SharedServers, ThePythonClientFollowsTheOwner) {
  VTIM_REQUIRE_POSTGRES(pg);
  const std::string uri = pg->NewDatabaseUri("python");
  ASSERT_EQ(RunCommand(std::string(VTIM_IMPORT_BIN) + " demo --db '" + uri + "'").first, 0);
  ServerProcessOptions o;  // A keeps its ground through the test
  o.args = {"--shared", "--checkpoint-interval", std::to_string(kInterval), "--tile-idle-release", "60"};
  ServerProcess a(VTIM_SERVER_BIN, uri, o), b(VTIM_SERVER_BIN, uri, o);
  ASSERT_FALSE(a.address().empty()) << a.log();
  ASSERT_FALSE(b.address().empty()) << b.log();
  auto sa = testing::Connect(a.address());
  const std::string session = testing::OpenSession(sa.get(), "a", 0);
  v1::ApplyLoadsResponse r;
  ASSERT_TRUE(Apply(sa.get(), testing::LoadPatch(session, 100.1, 100.05), &r).ok());
  const auto [code, output] =
      RunCommand(std::string(VTIM_DEBIAN_PYTHON) + " " + VTIM_TESTS_DIR + "/python/follow_owner_test.py --package " +
                 VTIM_PYTHON_PACKAGE + " --a " + a.address() + " --b " + b.address());
  EXPECT_EQ(code, 0) << output;
}

// A shared server's connection is its tiles' ownership: once PostgreSQL ended it,
// another server may own them, so this one writes nothing more and exits (status 3).
TEST(SharedServers, AServerWhoseConnectionEndedExits) {
  VTIM_REQUIRE_POSTGRES(pg);
  const std::string uri = pg->NewDatabaseUri("ended");
  ASSERT_EQ(RunCommand(std::string(VTIM_IMPORT_BIN) + " demo --db '" + uri + "'").first, 0);
  ServerProcess a(VTIM_SERVER_BIN, uri, Shared());
  ASSERT_FALSE(a.address().empty()) << a.log();
  auto sa = testing::Connect(a.address());
  const std::string session = testing::OpenSession(sa.get(), "a", 0);
  v1::ApplyLoadsResponse r;
  ASSERT_TRUE(Apply(sa.get(), testing::LoadPatch(session, 100.1, 100.05), &r).ok());
  // Its application_name carries its address: that is how others name it.
  EXPECT_EQ(pg->Query(uri, "SELECT count(*) FROM pg_stat_activity WHERE application_name = 'vtim-server " +
                               a.address() + " pid " + std::to_string(a.pid()) + "'"),
            "1");
  EXPECT_EQ(pg->Query(uri, "SELECT count(pg_terminate_backend(pid)) FROM pg_stat_activity WHERE application_name "
                           "LIKE 'vtim-server " + a.address() + " %'"),
            "1");
  const auto started = std::chrono::steady_clock::now();
  EXPECT_EQ(a.WaitExit(), 3) << a.log();
  EXPECT_LT(std::chrono::duration<double>(std::chrono::steady_clock::now() - started).count(), 10 * kInterval + 2);
  EXPECT_NE(a.log().find("a shared server cannot go on: exiting"), std::string::npos) << a.log();
  // Its tile is free: another server steps it, from the last checkpoint.
  ServerProcess b(VTIM_SERVER_BIN, uri, Shared());
  auto sb = testing::Connect(b.address());
  const std::string there = testing::OpenSession(sb.get(), "b", 0);
  EXPECT_TRUE(Apply(sb.get(), testing::LoadPatch(there, 100.1, 100.05), &r).ok());
}

// The README's "Several servers, one terrain" lines, as written there, on the test's
// PostgreSQL and free ports: three servers, a drive moved to the owner of its ground.
TEST(SharedServers, TheReadmesThreeServersRun) {
  VTIM_REQUIRE_POSTGRES(pg);
  std::ifstream in(std::string(VTIM_TESTS_DIR) + "/../README.md");
  std::stringstream readme;
  readme << in.rdbuf();
  std::string text = readme.str();
  const size_t marker = text.find("<!-- three-servers");
  ASSERT_NE(marker, std::string::npos) << "README.md has no three-servers block";
  const size_t begin = text.find("```sh\n", marker) + 6, end = text.find("```", begin);
  std::string script = text.substr(begin, end - begin);
  auto replace_all = [&script](const std::string& from, const std::string& to) {
    for (size_t at = script.find(from); at != std::string::npos; at = script.find(from, at + to.size())) {
      script.replace(at, from.size(), to);
    }
  };
  const std::string bin = std::filesystem::path(VTIM_SERVER_BIN).parent_path().string() + "/";
  replace_all("postgresql:///site?host=/run/postgresql", pg->NewDatabaseUri("readme"));
  replace_all("build/bin/", bin);
  for (const char* port : {"50061", "50062", "50063"}) replace_all(port, std::to_string(FreePort()));
  testing::TempDir dir;
  std::ofstream(dir.path() / "three.sh") << "set -e\n" << script;
  const auto [code, output] =
      RunCommand("cd " + dir.path().string() + " && timeout 300 bash three.sh");
  EXPECT_EQ(code, 0) << script << "\n" << output;
  EXPECT_NE(output.find("moved        1 time to the server owning its ground"), std::string::npos) << output;
  EXPECT_EQ(output.find("moved        ", output.find("moved        ") + 1), std::string::npos)
      << "the third drive, on ground of its own, moved: " << output;
}

// A vehicle of the drive test: a patch of loads moving along a line, one numbered
// ApplyLoads step each, on whichever server owns its ground.
struct Line {
  double x0, y0, dx;
  int steps;
};

class Vehicle {
 public:
  Vehicle(std::string name, Line line, std::map<std::string, std::unique_ptr<v1::Terrain::Stub>>* servers)
      : name_(std::move(name)), line_(line), servers_(servers) {}

  void Use(const std::string& address) {
    address_ = address;
    session_ = testing::OpenSession(servers_->at(address).get(), name_ + "@" + address, 0);
    sequence_ = 0;
  }
  // Step k of the line; follows a refusal to the owner named in vtim-tile-owner.
  grpc::Status Step(int k) {
    for (int tries = 0; tries < 50; ++tries) {
      v1::ApplyLoadsRequest req = testing::LoadPatch(session_, line_.x0 + k * line_.dx, line_.y0);
      req.set_sequence(sequence_ + 1);
      v1::ApplyLoadsResponse r;
      std::string owner;
      grpc::Status s = Apply(servers_->at(address_).get(), req, &r, &owner);
      if (s.ok()) {
        ++sequence_;
        steps_.push_back(r.step());
        return s;
      }
      if (s.error_code() != grpc::StatusCode::ABORTED) return s;
      ++refusals_;
      if (!owner.empty() && servers_->count(owner) && owner != address_) {
        Use(owner);  // a session on the owner; the refused step applied nothing
      } else {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      }
    }
    return grpc::Status(grpc::StatusCode::DEADLINE_EXCEEDED, "step " + std::to_string(k) + " never applied");
  }
  const std::string& session() const { return session_; }
  const std::string& address() const { return address_; }
  uint64_t sequence() const { return sequence_; }
  int refusals() const { return refusals_; }
  const std::vector<uint64_t>& steps() const { return steps_; }  // every acknowledged step number
  const Line& line() const { return line_; }

 private:
  std::string name_;
  Line line_;
  std::map<std::string, std::unique_ptr<v1::Terrain::Stub>>* servers_;
  std::string address_, session_;
  uint64_t sequence_ = 0;
  int refusals_ = 0;
  std::vector<uint64_t> steps_;
};

// Line A (y = 100) and line B (y = 110) lie 10 m apart: their soil tiles (3.2 m) and
// regions never meet.
const Line kLineA{90.0, 100.0, 0.25, 40}, kLineB{90.0, 110.0, 0.25, 40};

TEST(SharedServers, ThreeServersOneKilledMidDriveLeaveTheRutsOfOneServer) {
  VTIM_REQUIRE_POSTGRES(pg);
  const std::string uri = pg->NewDatabaseUri("three");
  ASSERT_EQ(RunCommand(std::string(VTIM_IMPORT_BIN) + " demo --db '" + uri + "'").first, 0);
  auto s1 = std::make_unique<ServerProcess>(VTIM_SERVER_BIN, uri, Shared());
  auto s2 = std::make_unique<ServerProcess>(VTIM_SERVER_BIN, uri, Shared());
  auto s3 = std::make_unique<ServerProcess>(VTIM_SERVER_BIN, uri, Shared());
  for (ServerProcess* s : {s1.get(), s2.get(), s3.get()}) ASSERT_FALSE(s->address().empty()) << s->log();
  std::map<std::string, std::unique_ptr<v1::Terrain::Stub>> servers;
  for (ServerProcess* s : {s1.get(), s2.get(), s3.get()}) servers[s->address()] = testing::Connect(s->address());

  // Phase 1, at once: V1 drives line A through server 1; V3 line B through server 3,
  // which is killed after V3's 20th step; V3 goes on through server 2 from the
  // database's last step of its session. Right after V1, V2 drives line A through
  // server 2: refused (server 1 owns it), it follows to server 1.
  Vehicle v1("v1", kLineA, &servers), v2("v2", kLineA, &servers), v3("v3", kLineB, &servers);
  v1.Use(s1->address());
  v3.Use(s3->address());
  grpc::Status line_a = grpc::Status::OK;
  std::thread a([&] {
    for (int k = 0; k < kLineA.steps && line_a.ok(); ++k) line_a = v1.Step(k);
    v2.Use(s2->address());
    for (int k = 0; k < kLineA.steps && line_a.ok(); ++k) line_a = v2.Step(k);
  });
  uint64_t checkpointed = 0;  // V3's last step before an acknowledged checkpoint
  for (int k = 0; k < 20; ++k) {
    ASSERT_TRUE(v3.Step(k).ok());
    if (k == 9) {
      v1::CheckpointResponse cp;
      ASSERT_TRUE(testing::Checkpoint(servers[s3->address()].get(), &cp).ok());
      checkpointed = v3.sequence();
    }
  }
  const std::string killed_session = v3.session();
  s3->Kill();  // kill -9 mid-drive
  StoreOptions ro;
  ro.read_only = true;
  StatusOr<std::unique_ptr<Store>> reader = Store::Open(uri, ro);
  ASSERT_TRUE(reader.ok()) << reader.status().ToString();
  StatusOr<StepTag> held = (*reader)->LastStepTag(killed_session);
  ASSERT_TRUE(held.ok()) << held.status().ToString();
  EXPECT_GE(held->sequence, checkpointed) << "an acknowledged checkpoint was lost with the killed server";
  EXPECT_LE(held->sequence, 20u);
  // Its steps after the database's last one were lost with it: sent again, on server 2.
  v3.Use(s2->address());
  for (int k = int(held->sequence); k < kLineB.steps; ++k) ASSERT_TRUE(v3.Step(k).ok()) << k;
  a.join();
  ASSERT_TRUE(line_a.ok()) << line_a.error_message();
  EXPECT_GT(v2.refusals(), 0) << "V2 was never refused on server 1's ground";
  EXPECT_EQ(v2.address(), s1->address()) << "V2 did not follow the owner";

  // Phase 3: once server 2 has given line B back (idle), V4 drives it through server 1.
  std::this_thread::sleep_for(std::chrono::duration<double>(kIdleRelease + 4 * kInterval));
  Vehicle v4("v4", kLineB, &servers);
  v4.Use(s1->address());
  for (int k = 0; k < kLineB.steps; ++k) ASSERT_TRUE(v4.Step(k).ok()) << k;
  EXPECT_EQ(v4.refusals(), 0) << "line B did not move from server 2 to server 1";
  EXPECT_EQ(v4.address(), s1->address());

  // No step number was given twice (the killed server's lost steps included).
  std::set<uint64_t> numbers;
  size_t acknowledged = 0;
  for (const Vehicle* v : {&v1, &v2, &v3, &v4}) {
    numbers.insert(v->steps().begin(), v->steps().end());
    acknowledged += v->steps().size();
  }
  EXPECT_EQ(numbers.size(), acknowledged) << "a step number was given twice";

  // The same drives through one server, in the same order on each ground.
  testing::TempDir dir;
  const std::string file = dir.path().string() + "/one.sqlite";
  ASSERT_EQ(RunCommand(std::string(VTIM_IMPORT_BIN) + " demo --db " + file).first, 0);
  ServerProcess one(VTIM_SERVER_BIN, file, ServerProcessOptions{{"--step-threads", "1"}});
  std::map<std::string, std::unique_ptr<v1::Terrain::Stub>> lone;
  lone[one.address()] = testing::Connect(one.address());
  for (const char* name : {"v1", "v2", "v3", "v4"}) {
    Vehicle v(name, name[1] == '1' || name[1] == '2' ? kLineA : kLineB, &lone);
    v.Use(one.address());
    for (int k = 0; k < v.line().steps; ++k) ASSERT_TRUE(v.Step(k).ok());
  }
  // Both servers left serve the final ruts of both lines, equal to one server's.
  for (ServerProcess* s : {s1.get(), s2.get()}) ASSERT_TRUE(testing::Checkpoint(servers[s->address()].get()).ok());
  for (const Line& line : {kLineA, kLineB}) {
    const double x1 = line.x0 + line.steps * line.dx + 0.3;
    const testing::Surface want = testing::QuerySurface(lone[one.address()].get(), line.x0 - 0.2, line.y0 - 0.2, x1,
                                                        line.y0 + 0.4, 0.1);
    ASSERT_TRUE(want.status.ok());
    for (ServerProcess* s : {s1.get(), s2.get()}) {
      testing::Surface got;
      const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(5);
      float worst = 1;
      do {
        got = testing::QuerySurface(servers[s->address()].get(), line.x0 - 0.2, line.y0 - 0.2, x1, line.y0 + 0.4, 0.1);
        ASSERT_TRUE(got.status.ok());
        worst = 0;
        for (size_t i = 0; i < want.change.size(); ++i) worst = std::max(worst, std::abs(got.change[i] - want.change[i]));
        if (worst <= 1e-6f) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
      } while (std::chrono::steady_clock::now() < until);
      float deepest = 0;
      for (float c : want.change) deepest = std::min(deepest, c);
      EXPECT_LT(deepest, -1e-3f) << "the drives left no rut";
      EXPECT_LE(worst, 1e-6f) << "line y = " << line.y0 << " through " << s->address() << " differs by " << worst
                              << " m from one server's";
    }
  }
  // The database's own checks.
  EXPECT_TRUE((*reader)->CheckIntegrity().ok());
}

}  // namespace
}  // namespace vtim
