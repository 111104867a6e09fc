// The crash harness: the real vtim-server on a demo database, driven by four clients
// (two StreamWheels streams, ApplyLoads calls, Checkpoint and CreateSnapshot calls),
// killed with SIGKILL at a random moment, 50 times in a row on the same file. After
// each kill the file is opened and checked: SQLite's integrity check passes; the
// durable step stored with the soil tiles is at least every step a Checkpoint call
// acknowledged; every soil-tile row decodes with a valid checksum (none is half
// written); every acknowledged snapshot is there; and the next server starts on the
// file, numbers its steps on from the durable step and serves.
//
// The kill moments come from a seeded generator; the seed is printed, and
// VTIM_CRASH_SEED=N repeats a run.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <mutex>
#include <random>
#include <set>
#include <thread>

#include "support/demo_database.h"
#include "support/raw_store.h"
#include "support/server_process.h"
#include "support/temp_dir.h"
#include "support/terrain_client.h"

namespace vtim {
namespace {

using testing::ServerProcess;
using testing::TempDir;

constexpr int kKills = 50;
// Two soil tiles of the demo (6.4 m each): the streams and the loads stay inside them.
constexpr double kTrackY[2] = {59.0, 61.5};
constexpr double kTrackX0 = 97.5, kTrackX1 = 101.0, kLoadX = 104.0, kLoadY = 60.0;

// What the clients of one run saw acknowledged.
struct Acknowledged {
  std::mutex mu;
  std::set<uint64_t> steps;                // step numbers of the responses
  uint64_t duplicate_steps = 0;            // numbers seen twice
  uint64_t checkpoint_step = 0;            // the largest Checkpoint.step
  int checkpoints = 0;
  std::vector<std::string> snapshots;      // CreateSnapshot calls that returned OK
  void Step(uint64_t n) {
    std::lock_guard<std::mutex> lock(mu);
    if (!steps.insert(n).second) ++duplicate_steps;
  }
};

void StreamClient(v1::Terrain::Stub* stub, int track, std::atomic<bool>* stop, Acknowledged* ack) {
  const std::string session = testing::OpenSession(stub, "stream " + std::to_string(track));
  if (session.empty()) return;
  grpc::ClientContext ctx;
  auto stream = stub->StreamWheels(&ctx);
  for (uint64_t k = 0; !stop->load(); ++k) {
    const double x = kTrackX0 + std::fmod(0.01 * double(k), kTrackX1 - kTrackX0);
    if (!stream->Write(testing::RollingStep(session, x, kTrackY[track], k))) break;
    v1::StepWheelsResponse resp;
    if (!stream->Read(&resp)) break;
    ack->Step(resp.step());
  }
  ctx.TryCancel();
  stream->Finish();
}

void LoadClient(v1::Terrain::Stub* stub, std::atomic<bool>* stop, Acknowledged* ack) {
  const std::string session = testing::OpenSession(stub, "loads", 0);
  if (session.empty()) return;
  for (int k = 0; !stop->load(); ++k) {
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx, 5);
    v1::ApplyLoadsResponse resp;
    if (!stub->ApplyLoads(&ctx, testing::LoadPatch(session, kLoadX + 0.1 * (k % 8), kLoadY), &resp).ok()) return;
    ack->Step(resp.step());
  }
}

void ControlClient(v1::Terrain::Stub* stub, int run, uint32_t seed, std::atomic<bool>* stop, Acknowledged* ack) {
  std::mt19937 rng(seed);
  bool snapshot_taken = false;
  while (!stop->load()) {
    std::this_thread::sleep_for(std::chrono::milliseconds(std::uniform_int_distribution<int>(30, 150)(rng)));
    if (!snapshot_taken && std::uniform_real_distribution<double>(0, 1)(rng) < 0.3) {
      snapshot_taken = true;  // at most one a run: each makes new tile rows
      v1::CreateSnapshotRequest req;
      req.set_terrain("demo");
      req.set_name("run " + std::to_string(run));
      grpc::ClientContext ctx;
      testing::SetDeadline(&ctx, 5);
      v1::CreateSnapshotResponse resp;
      if (!stub->CreateSnapshot(&ctx, req, &resp).ok()) return;
      std::lock_guard<std::mutex> lock(ack->mu);
      ack->snapshots.push_back(req.name());
      continue;
    }
    v1::CheckpointResponse cp;
    if (!testing::Checkpoint(stub, &cp).ok()) return;
    std::lock_guard<std::mutex> lock(ack->mu);
    ack->checkpoint_step = std::max(ack->checkpoint_step, cp.step());
    ++ack->checkpoints;
  }
}

uint32_t Seed() {
  if (const char* s = std::getenv("VTIM_CRASH_SEED")) return uint32_t(std::strtoul(s, nullptr, 10));
  return std::random_device{}();
}

TEST(CrashHarness, FiftyKillsAtRandomMomentsKeepEveryAcknowledgedCheckpointAndSnapshot) {
  const uint32_t seed = Seed();
  std::printf("crash harness seed %u (VTIM_CRASH_SEED=%u repeats this run)\n", seed, seed);
  RecordProperty("seed", std::to_string(seed));
  std::mt19937 rng(seed);
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  uint64_t marker = 0;           // the durable step in the file
  int64_t soil_version = 1;
  std::vector<std::string> snapshots = {"pristine"};
  int kills_mid_checkpoint_window = 0;
  for (int run = 0; run < kKills; ++run) {
    SCOPED_TRACE("run " + std::to_string(run) + " of seed " + std::to_string(seed));
    testing::ServerProcessOptions o;
    o.args = {"--checkpoint-interval", "0.25"};
    ServerProcess server(VTIM_SERVER_BIN, db, o);
    ASSERT_FALSE(server.address().empty()) << "the server does not start on the file again:\n" << server.log();
    auto stub = testing::Connect(server.address());
    // It serves again: the stored durable step is where its step numbers go on from.
    v1::Stats stats;
    ASSERT_TRUE(testing::GetStats(stub.get(), &stats).ok());
    EXPECT_EQ(stats.durable_step(), marker);
    EXPECT_EQ(stats.steps(), marker);
    EXPECT_EQ(stats.write_error(), "");
    const testing::Region region = testing::ReadRegion(stub.get(), 96, 57, 109, 64);
    ASSERT_TRUE(region.status.ok()) << region.status.error_message();
    EXPECT_EQ(region.tiles.empty(), marker == 0);

    Acknowledged ack;
    std::atomic<bool> stop{false};
    std::vector<std::unique_ptr<v1::Terrain::Stub>> stubs;
    for (int c = 0; c < 4; ++c) stubs.push_back(testing::Connect(server.address()));
    std::vector<std::thread> clients;
    clients.emplace_back(StreamClient, stubs[0].get(), 0, &stop, &ack);
    clients.emplace_back(StreamClient, stubs[1].get(), 1, &stop, &ack);
    clients.emplace_back(LoadClient, stubs[2].get(), &stop, &ack);
    clients.emplace_back(ControlClient, stubs[3].get(), run, uint32_t(rng()), &stop, &ack);
    const int kill_after_ms = std::uniform_int_distribution<int>(150, 900)(rng);
    std::this_thread::sleep_for(std::chrono::milliseconds(kill_after_ms));
    server.Kill();
    stop = true;
    for (std::thread& t : clients) t.join();

    // The file as the kill left it.
    testing::RawStore file(db);
    ASSERT_EQ(file.error(), "");
    EXPECT_EQ(file.IntegrityCheck(), "ok");
    const uint64_t durable = file.DurableStep();
    {
      std::lock_guard<std::mutex> lock(ack.mu);
      EXPECT_EQ(ack.duplicate_steps, 0u) << "a step number was given twice";
      EXPECT_GE(durable, ack.checkpoint_step) << "an acknowledged checkpoint is not in the file";
      EXPECT_GE(durable, marker) << "the durable step went back";
      // No step the clients did not send: at most the three in flight beyond those seen.
      const uint64_t highest = ack.steps.empty() ? marker : *ack.steps.rbegin();
      EXPECT_LE(durable, highest + 3);
      if (!ack.steps.empty()) {
        EXPECT_GT(*ack.steps.begin(), marker) << "a step number of an earlier run";
      }
      for (const std::string& s : ack.snapshots) snapshots.push_back(s);
      if (ack.checkpoints > 0 && durable > ack.checkpoint_step) ++kills_mid_checkpoint_window;
      std::printf("run %2d: killed after %3d ms, %4zu steps and %2d checkpoints acknowledged (last %llu), %zu snapshot, "
                  "durable step %llu\n",
                  run, kill_after_ms, ack.steps.size(), ack.checkpoints, (unsigned long long)ack.checkpoint_step,
                  ack.snapshots.size(), (unsigned long long)durable);
    }
    int rows = 0;
    for (const testing::RawStore::SoilRow& r : file.SoilRows()) {
      ++rows;
      EXPECT_EQ(r.decode_error, "") << "soil tile (" << r.tx << ", " << r.ty << ") version " << r.version;
      if (r.decode_error.empty() && !r.null_payload) {
        EXPECT_EQ(r.columns, 64);
        EXPECT_EQ(r.layers, tools::kDemoLayers);
      }
    }
    EXPECT_EQ(rows > 0, durable > 0) << "tiles are written with their durable step";
    for (const std::string& name : snapshots) {
      EXPECT_EQ(file.Value("SELECT count(*) FROM snapshot WHERE name = '" + name + "'"), "1")
          << "snapshot '" << name << "' is gone";
    }
    EXPECT_EQ(file.Value("SELECT count(*) FROM snapshot WHERE version >= "
                         "(SELECT soil_version FROM terrain WHERE name = 'demo')"),
              "0");
    EXPECT_GE(file.SoilVersion(), soil_version);
    soil_version = file.SoilVersion();
    marker = durable;
    ASSERT_EQ(file.error(), "");
    if (HasFatalFailure()) return;
  }
  // Once more: the server starts, steps from the durable step on, and stops cleanly.
  ServerProcess server(VTIM_SERVER_BIN, db);
  ASSERT_FALSE(server.address().empty()) << server.log();
  auto stub = testing::Connect(server.address());
  const std::string session = testing::OpenSession(stub.get(), "after the kills");
  grpc::ClientContext ctx;
  testing::SetDeadline(&ctx);
  v1::StepWheelsResponse resp;
  ASSERT_TRUE(stub->StepWheels(&ctx, testing::RollingStep(session, 99, 59), &resp).ok());
  EXPECT_EQ(resp.step(), marker + 1);
  v1::CheckpointResponse cp;
  ASSERT_TRUE(testing::Checkpoint(stub.get(), &cp).ok());
  EXPECT_EQ(cp.step(), marker + 1);
  EXPECT_EQ(server.Stop(SIGTERM), 0) << server.log();
  std::printf("%d kills; in %d the file held a later checkpoint than the last acknowledged one\n", kKills,
              kills_mid_checkpoint_window);
}

}  // namespace
}  // namespace vtim
