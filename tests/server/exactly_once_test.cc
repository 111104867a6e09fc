// Steps applied exactly once, on the real vtim-server process: a numbered step sent
// again is answered as before and changes nothing; a gap, an older number or a mix
// of numbered and unnumbered steps is refused naming both numbers; and after the
// server is stopped (SIGTERM) or killed (kill -9) in the middle of the steps, the
// restarted server says of each retried step whether the file holds it, exactly as
// the soil state does; also for a step that lands while a checkpoint writes.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include "support/demo_database.h"
#include "support/raw_store.h"
#include "support/server_process.h"
#include "support/temp_dir.h"
#include "support/terrain_client.h"

namespace vtim {
namespace {

using testing::TempDir;

constexpr double kX = 100, kY = 60;  // where the wheel rolls on the demo terrain

grpc::Status Step(v1::Terrain::Stub* stub, const std::string& session, int k, uint64_t sequence,
                  v1::StepWheelsResponse* out) {
  grpc::ClientContext ctx;
  testing::SetDeadline(&ctx);
  return stub->StepWheels(&ctx, testing::RollingStep(session, kX + 0.01 * k, kY, sequence), out);
}

grpc::Status Loads(v1::Terrain::Stub* stub, const v1::ApplyLoadsRequest& req, v1::ApplyLoadsResponse* out,
                   double deadline_s = 60) {
  grpc::ClientContext ctx;
  testing::SetDeadline(&ctx, deadline_s);
  return stub->ApplyLoads(&ctx, req, out);
}

uint64_t Steps(v1::Terrain::Stub* stub) {
  v1::Stats stats;
  EXPECT_TRUE(testing::GetStats(stub, &stats).ok());
  return stats.steps();
}

void ExpectRefused(const grpc::Status& s, grpc::StatusCode code, const std::vector<std::string>& words) {
  EXPECT_EQ(s.error_code(), code) << s.error_message();
  for (const std::string& w : words) EXPECT_NE(s.error_message().find(w), std::string::npos) << s.error_message();
}

TEST(ExactlyOnce, ARetriedStepIsAnsweredAsBeforeAndChangesNothingAndGapsAndOlderNumbersAreRefused) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  testing::ServerProcess server(VTIM_SERVER_BIN, db);
  ASSERT_FALSE(server.address().empty()) << server.log();
  auto stub = testing::Connect(server.address());
  const std::string session = testing::OpenSession(stub.get(), "numbered");
  ASSERT_FALSE(session.empty());

  v1::StepWheelsResponse first, second;
  ASSERT_TRUE(Step(stub.get(), session, 0, 1, &first).ok());
  ASSERT_TRUE(Step(stub.get(), session, 1, 2, &second).ok());
  EXPECT_EQ(second.sequence(), 2u);
  const uint64_t steps = Steps(stub.get());
  const testing::Region region = testing::ReadRegion(stub.get(), kX - 1, kY - 1, kX + 1, kY + 1);
  ASSERT_TRUE(region.status.ok());

  // Sent again (a client that was not told the answer): the same answer, nothing applied.
  v1::StepWheelsResponse again;
  ASSERT_TRUE(Step(stub.get(), session, 1, 2, &again).ok());
  EXPECT_EQ(again.SerializeAsString(), second.SerializeAsString());
  EXPECT_EQ(Steps(stub.get()), steps);
  EXPECT_TRUE(testing::ReadRegion(stub.get(), kX - 1, kY - 1, kX + 1, kY + 1) == region);

  // Another request under the last number is not its retry.
  ExpectRefused(Step(stub.get(), session, 7, 2, &again), grpc::StatusCode::FAILED_PRECONDITION,
                {"sequence: 2 is this session's last applied step, sent then with another request", "number this one 3"});

  // A gap, an older step, an unnumbered one: refused, naming both numbers.
  ExpectRefused(Step(stub.get(), session, 3, 4, &again), grpc::StatusCode::FAILED_PRECONDITION,
                {"sequence: 4 after 2 leaves a gap; the next is 3"});
  ExpectRefused(Step(stub.get(), session, 0, 1, &again), grpc::StatusCode::FAILED_PRECONDITION,
                {"sequence: 1 is older than the session's last applied step, 2"});
  ExpectRefused(Step(stub.get(), session, 2, 0, &again), grpc::StatusCode::FAILED_PRECONDITION,
                {"sequence: 0 (unnumbered) after step 2", "the next is 3"});
  EXPECT_EQ(Steps(stub.get()), steps) << "refused steps apply nothing";

  // ApplyLoads shares the numbers; a StepWheels with its number is not its retry.
  v1::ApplyLoadsRequest patch = testing::LoadPatch(session, kX + 3, kY);
  patch.set_sequence(3);
  v1::ApplyLoadsResponse loads, loads_again;
  ASSERT_TRUE(Loads(stub.get(), patch, &loads).ok());
  EXPECT_EQ(loads.sequence(), 3u);
  ASSERT_TRUE(Loads(stub.get(), patch, &loads_again).ok());
  EXPECT_EQ(loads_again.SerializeAsString(), loads.SerializeAsString());
  ExpectRefused(Step(stub.get(), session, 2, 3, &again), grpc::StatusCode::FAILED_PRECONDITION,
                {"sequence: 3 was this session's ApplyLoads step, not StepWheels"});
  EXPECT_EQ(Steps(stub.get()), steps + 1);

  // An unnumbered session steps as before: every call applies.
  const std::string plain = testing::OpenSession(stub.get(), "plain");
  v1::StepWheelsResponse p1, p2;
  ASSERT_TRUE(Step(stub.get(), plain, 50, 0, &p1).ok());
  ASSERT_TRUE(Step(stub.get(), plain, 50, 0, &p2).ok());
  EXPECT_EQ(p2.step(), p1.step() + 1);

  // Closed: a retry of its last step is known applied, a later one known not.
  {
    v1::CloseSessionRequest req;
    req.set_session(session);
    grpc::ClientContext ctx;
    v1::CloseSessionResponse resp;
    ASSERT_TRUE(stub->CloseSession(&ctx, req, &resp).ok());
  }
  ExpectRefused(Loads(stub.get(), patch, &loads_again), grpc::StatusCode::ALREADY_EXISTS,
                {"it has ended", "its step 3 was applied", "must not be sent again"});
  ExpectRefused(Step(stub.get(), session, 4, 4, &again), grpc::StatusCode::NOT_FOUND,
                {"its last applied step was 3, so step 4 was not applied"});
  EXPECT_EQ(Steps(stub.get()), steps + 3);
}

// Loads every 0.9 m over 35 m x 35 m from (x0, y0): one region of about 1.6e6 soil
// nodes, a step of about a second or more on two cores.
constexpr int kField = 40;
constexpr double kPitch = 0.9;

v1::ApplyLoadsRequest Field(const std::string& session, double x0, double y0, uint64_t sequence) {
  v1::ApplyLoadsRequest req;
  req.set_session(session);
  req.set_dt(0.05);
  req.set_sequence(sequence);
  for (int j = 0; j < kField; ++j) {
    for (int i = 0; i < kField; ++i) {
      v1::SurfaceLoad* l = req.add_loads();
      l->set_x(x0 + kPitch * i);
      l->set_y(y0 + kPitch * j);
      l->set_area(0.01);
      l->set_fz(0.01 * 200e3);
    }
  }
  return req;
}

// The change in height at points of a grid of `n` x `n`, `pitch` apart, from (x0, y0).
std::vector<float> HeightChange(v1::Terrain::Stub* stub, double x0, double y0, int n, double pitch) {
  v1::QueryRequest q;
  q.set_terrain("demo");
  q.set_fields(v1::QUERY_FIELD_HEIGHT_CHANGE);
  for (int j = 0; j < n; ++j) {
    for (int i = 0; i < n; ++i) {
      q.add_x(x0 + pitch * i);
      q.add_y(y0 + pitch * j);
    }
  }
  grpc::ClientContext ctx;
  testing::SetDeadline(&ctx);
  v1::QueryResponse r;
  EXPECT_TRUE(stub->Query(&ctx, q, &r).ok());
  return std::vector<float>(r.height_change().begin(), r.height_change().end());
}

bool Moved(const std::vector<float>& h) {
  float lowest = 0;
  for (float v : h) lowest = std::min(lowest, v);
  std::cout << "  the deepest change in height: " << lowest << " m" << std::endl;
  return lowest < -1e-6f;
}

TEST(ExactlyOnce, AStepCutOffBySigtermIsAnsweredOnRetryAfterTheRestartAsTheFileHoldsIt) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  constexpr double x0 = 60, y0 = 40;
  std::string session;
  grpc::Status cut;
  {
    testing::ServerProcessOptions o;
    o.args = {"--shutdown-grace", "0.05"};
    testing::ServerProcess server(VTIM_SERVER_BIN, db, o);
    ASSERT_FALSE(server.address().empty()) << server.log();
    auto stub = testing::Connect(server.address());
    session = testing::OpenSession(stub.get(), "cut off");
    ASSERT_FALSE(session.empty());
    std::thread client([&] {
      v1::ApplyLoadsResponse resp;
      cut = Loads(stub.get(), Field(session, x0, y0, 1), &resp);
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(150));  // the step is under way
    EXPECT_EQ(server.Stop(SIGTERM), 0) << server.log();
    client.join();
  }
  // The client may have been told anything (here: the call was cut off); the
  // restarted server says what the file holds.
  testing::ServerProcess server(VTIM_SERVER_BIN, db);
  ASSERT_FALSE(server.address().empty()) << server.log();
  auto stub = testing::Connect(server.address());
  // The soil state of a patch of the field: none unless the step was applied.
  const testing::Region before = testing::ReadRegion(stub.get(), x0 + 5, y0 + 5, x0 + 7, y0 + 7);
  ASSERT_TRUE(before.status.ok()) << before.status.error_message();
  const uint64_t steps = Steps(stub.get());
  v1::ApplyLoadsResponse resp;
  const grpc::Status retried = Loads(stub.get(), Field(session, x0, y0, 1), &resp);
  std::cout << "  the cut-off call: " << cut.error_code() << " '" << cut.error_message() << "'; its retry: "
            << retried.error_code() << " '" << retried.error_message() << "'" << std::endl;
  std::cout << "  soil tiles with state under the field after the restart: " << before.tiles.size() / 2 << std::endl;
  if (!before.tiles.empty()) {
    ExpectRefused(retried, grpc::StatusCode::ALREADY_EXISTS, {"its step 1 was applied"});
  } else {
    ExpectRefused(retried, grpc::StatusCode::NOT_FOUND, {"step 1 was not applied"});
  }
  EXPECT_TRUE(testing::ReadRegion(stub.get(), x0 + 5, y0 + 5, x0 + 7, y0 + 7) == before) << "the retry changed nothing";
  EXPECT_EQ(Steps(stub.get()), steps);
}

TEST(ExactlyOnce, AfterKillNineTheRetriedStepsAreAnsweredAsTheLastCheckpointHoldsThem) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  std::string session;
  std::vector<float> at_checkpoint;
  {
    testing::ServerProcessOptions o;
    o.args = {"--checkpoint-interval", "0"};
    testing::ServerProcess server(VTIM_SERVER_BIN, db, o);
    ASSERT_FALSE(server.address().empty()) << server.log();
    auto stub = testing::Connect(server.address());
    session = testing::OpenSession(stub.get(), "killed");
    v1::StepWheelsResponse resp;
    for (int k = 1; k <= 3; ++k) ASSERT_TRUE(Step(stub.get(), session, k, uint64_t(k), &resp).ok());
    ASSERT_TRUE(testing::Checkpoint(stub.get()).ok());
    at_checkpoint = HeightChange(stub.get(), kX - 0.2, kY - 0.2, 9, 0.05);
    for (int k = 4; k <= 5; ++k) ASSERT_TRUE(Step(stub.get(), session, k, uint64_t(k), &resp).ok());
    server.Kill();
  }
  testing::ServerProcess server(VTIM_SERVER_BIN, db);
  ASSERT_FALSE(server.address().empty()) << server.log();
  auto stub = testing::Connect(server.address());
  EXPECT_EQ(HeightChange(stub.get(), kX - 0.2, kY - 0.2, 9, 0.05), at_checkpoint) << "the file holds step 3's state";
  ASSERT_TRUE(Moved(at_checkpoint));
  const uint64_t steps = Steps(stub.get());
  v1::StepWheelsResponse resp;
  ExpectRefused(Step(stub.get(), session, 3, 3, &resp), grpc::StatusCode::ALREADY_EXISTS,
                {"its step 3 was applied"});
  ExpectRefused(Step(stub.get(), session, 5, 5, &resp), grpc::StatusCode::NOT_FOUND,
                {"its last applied step was 3, so step 5 was not applied: open a new session"});
  ExpectRefused(Step(stub.get(), session, 4, 4, &resp), grpc::StatusCode::NOT_FOUND,
                {"its last applied step was 3, so step 4 was not applied"});
  EXPECT_EQ(Steps(stub.get()), steps);
}

// A checkpoint writes without the step lock: a numbered step that lands during its
// write is applied and answered at once, is not in that checkpoint, stays the
// session's last step (the checkpoint forgets only the tag it wrote), and is in the
// next one. A kill -9 during a write keeps the last acknowledged checkpoint.
TEST(ExactlyOnce, AStepDuringACheckpointsWriteIsAnsweredOnRetryAsTheFileHoldsIt) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  testing::ServerProcessOptions o;
  o.args = {"--checkpoint-interval", "0"};
  // A Checkpoint call whose write waits: another connection holds the file's write
  // lock (the store waits up to its busy timeout of 5 s for it).
  struct SlowCheckpoint {
    std::atomic<bool> done{false};
    grpc::Status status;
    std::thread call;
  };
  auto start_slow_checkpoint = [](v1::Terrain::Stub* stub, testing::RawStore* raw, SlowCheckpoint* c) {
    ASSERT_TRUE(raw->Exec("BEGIN IMMEDIATE")) << raw->error();
    c->call = std::thread([stub, c] {
      c->status = testing::Checkpoint(stub);
      c->done = true;
    });
    std::this_thread::sleep_for(std::chrono::milliseconds(300));  // its state is copied; its write waits
    EXPECT_FALSE(c->done) << c->status.error_message();
  };
  std::string session, other;
  std::vector<float> at_checkpoint;
  {
    testing::ServerProcess server(VTIM_SERVER_BIN, db, o);
    ASSERT_FALSE(server.address().empty()) << server.log();
    auto stub = testing::Connect(server.address());
    session = testing::OpenSession(stub.get(), "during a write");
    v1::StepWheelsResponse resp;
    for (int k = 1; k <= 3; ++k) ASSERT_TRUE(Step(stub.get(), session, k, uint64_t(k), &resp).ok());
    testing::RawStore raw(db);

    // Step 4 lands during the write of the state after step 3.
    SlowCheckpoint first;
    start_slow_checkpoint(stub.get(), &raw, &first);
    EXPECT_TRUE(Step(stub.get(), session, 4, 4, &resp).ok());
    // Queries and ReadRegion are answered too, also over ground the server has not read.
    EXPECT_TRUE(Moved(HeightChange(stub.get(), kX - 0.2, kY - 0.2, 9, 0.05)));
    EXPECT_TRUE(testing::ReadRegion(stub.get(), kX - 1, kY - 1, kX + 1, kY + 1).status.ok());
    EXPECT_TRUE(testing::ReadRegion(stub.get(), 20, 20, 22, 22).status.ok());
    EXPECT_FALSE(first.done) << "step 4, a query and two reads were answered while the checkpoint waited for the file";
    ASSERT_TRUE(raw.Exec("COMMIT")) << raw.error();
    first.call.join();
    ASSERT_TRUE(first.status.ok()) << first.status.error_message();
    EXPECT_EQ(raw.DurableStep(), Steps(stub.get()) - 1) << "the checkpoint holds the state it copied, before step 4";
    // Closed, the session is answered from what the engine and the file hold: step 4
    // is its last applied step.
    {
      v1::CloseSessionRequest req;
      req.set_session(session);
      grpc::ClientContext ctx;
      v1::CloseSessionResponse closed;
      ASSERT_TRUE(stub->CloseSession(&ctx, req, &closed).ok());
    }
    ExpectRefused(Step(stub.get(), session, 4, 4, &resp), grpc::StatusCode::ALREADY_EXISTS, {"its step 4 was applied"});
    v1::CheckpointResponse cp;
    ASSERT_TRUE(testing::Checkpoint(stub.get(), &cp).ok());
    EXPECT_EQ(cp.step(), Steps(stub.get()));
    at_checkpoint = HeightChange(stub.get(), kX - 0.2, kY - 0.2, 9, 0.05);

    // Another session steps during a write that never ends: the server is killed.
    other = testing::OpenSession(stub.get(), "killed during a write");
    SlowCheckpoint second;
    start_slow_checkpoint(stub.get(), &raw, &second);
    EXPECT_TRUE(Step(stub.get(), other, 30, 1, &resp).ok());
    EXPECT_FALSE(second.done) << "the step was answered while the checkpoint waited for the file";
    server.Kill();
    second.call.join();
    EXPECT_FALSE(second.status.ok()) << "the killed server's checkpoint was not acknowledged";
    ASSERT_TRUE(raw.Exec("ROLLBACK")) << raw.error();
  }
  testing::ServerProcess server(VTIM_SERVER_BIN, db);
  ASSERT_FALSE(server.address().empty()) << server.log();
  auto stub = testing::Connect(server.address());
  EXPECT_EQ(HeightChange(stub.get(), kX - 0.2, kY - 0.2, 9, 0.05), at_checkpoint) << "the acknowledged checkpoint";
  ASSERT_TRUE(Moved(at_checkpoint));
  const uint64_t steps = Steps(stub.get());
  v1::StepWheelsResponse resp;
  ExpectRefused(Step(stub.get(), session, 4, 4, &resp), grpc::StatusCode::ALREADY_EXISTS, {"its step 4 was applied"});
  ExpectRefused(Step(stub.get(), other, 30, 1, &resp), grpc::StatusCode::NOT_FOUND, {"step 1 was not applied"});
  EXPECT_EQ(Steps(stub.get()), steps);
}

}  // namespace
}  // namespace vtim
