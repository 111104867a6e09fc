// Admission control on a real server: past --max-inflight-steps a step is refused at
// once (RESOURCE_EXHAUSTED, in milliseconds, while another step runs) instead of
// queueing behind it, and past --max-sessions OpenSession is refused; both name the
// limit. Queries are not limited by the steps in flight.
#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <thread>

#include "support/demo_database.h"
#include "support/temp_dir.h"
#include "support/terrain_client.h"
#include "vtim/server/server.h"

namespace vtim {
namespace {

using Clock = std::chrono::steady_clock;
using testing::TempDir;

std::unique_ptr<Server> Start(const std::string& db, uint32_t max_sessions, uint32_t max_inflight) {
  ServerOptions o;
  o.db_path = db;
  o.listen = "127.0.0.1:0";
  o.checkpoint_interval_s = 0;
  o.max_sessions = max_sessions;
  o.max_inflight_steps = max_inflight;
  o.engine.step_threads = 1;
  auto s = Server::Start(o);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return s.ok() ? std::move(s).value() : nullptr;
}

// Loads every 0.9 m over 21 m x 21 m: one region of 600,000 soil nodes under 576
// loads, a step of a second or two on one thread.
v1::ApplyLoadsRequest SlowStep(const std::string& session) {
  v1::ApplyLoadsRequest req;
  req.set_session(session);
  req.set_dt(0.05);
  for (int j = 0; j < 24; ++j) {
    for (int i = 0; i < 24; ++i) {
      v1::SurfaceLoad* l = req.add_loads();
      l->set_x(250 + 0.9 * i);
      l->set_y(150 + 0.9 * j);
      l->set_area(0.01);
      l->set_fz(0.01 * 200e3);
    }
  }
  return req;
}

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

TEST(Admission, AStepPastTheInflightLimitIsRefusedInMillisecondsWhileAnotherSteps) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  std::unique_ptr<Server> server = Start(db, 16, 1);
  ASSERT_TRUE(server);
  auto slow_stub = testing::Connect(server->address());
  auto stub = testing::Connect(server->address());
  const std::string loads = testing::OpenSession(slow_stub.get(), "slow", 0);
  const std::string wheel = testing::OpenSession(stub.get(), "refused");
  // One slow step in flight: the limit.
  Clock::time_point slow_start = Clock::now(), slow_done;
  grpc::Status slow_status;
  std::thread slow([&] {
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx, 60);
    v1::ApplyLoadsResponse resp;
    slow_status = slow_stub->ApplyLoads(&ctx, SlowStep(loads), &resp);
    slow_done = Clock::now();
  });
  // GetStats answers at once while the step runs, and sees it in flight.
  v1::Stats stats;
  for (int t = 0; t < 500; ++t) {
    const Clock::time_point t0 = Clock::now();
    ASSERT_TRUE(testing::GetStats(stub.get(), &stats).ok());
    EXPECT_LT(Ms(Clock::now() - t0), 100.0) << "GetStats waited for the step";
    if (stats.steps_in_flight() == 1) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  }
  ASSERT_EQ(stats.steps_in_flight(), 1u);
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the step has reached the engine
  std::vector<double> refused_ms;
  Clock::time_point last_refusal;
  for (int k = 0; k < 10; ++k) {
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::StepWheelsResponse resp;
    const Clock::time_point t0 = Clock::now();
    const grpc::Status s = stub->StepWheels(&ctx, testing::RollingStep(wheel, 60 + 0.01 * k, 60), &resp);
    last_refusal = Clock::now();
    refused_ms.push_back(Ms(last_refusal - t0));
    EXPECT_EQ(s.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED) << s.error_message();
    EXPECT_NE(s.error_message().find("1 steps in flight, its limit (--max-inflight-steps)"), std::string::npos)
        << s.error_message();
  }
  // Reads go on beside the step.
  const testing::Surface ground = testing::QuerySurface(stub.get(), 59, 59, 61, 61, 0.5);
  EXPECT_TRUE(ground.status.ok()) << ground.status.error_message();
  slow.join();
  ASSERT_TRUE(slow_status.ok()) << slow_status.error_message();
  EXPECT_LT(last_refusal, slow_done) << "every refusal came while the slow step ran";
  std::sort(refused_ms.begin(), refused_ms.end());
  std::printf("refused steps: median %.2f ms, slowest %.2f ms, while a step of %.0f ms ran\n", refused_ms[5],
              refused_ms.back(), Ms(slow_done - slow_start));
  EXPECT_LT(refused_ms[5], 10.0) << "a refusal takes milliseconds";
  EXPECT_LT(refused_ms.back(), 50.0);
  ASSERT_TRUE(testing::GetStats(stub.get(), &stats).ok());
  EXPECT_EQ(stats.steps_refused_busy(), 10u);
  EXPECT_EQ(stats.steps(), 1u) << "only the slow step was applied";
  // Below the limit again, the step is applied.
  grpc::ClientContext ctx;
  testing::SetDeadline(&ctx);
  v1::StepWheelsResponse resp;
  EXPECT_TRUE(stub->StepWheels(&ctx, testing::RollingStep(wheel, 60, 60), &resp).ok());
  server->Shutdown();
  server->Wait();
}

TEST(Admission, SessionsPastTheLimitAreRefusedAtOnceUntilOneCloses) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  std::unique_ptr<Server> server = Start(db, 3, 64);
  ASSERT_TRUE(server);
  auto stub = testing::Connect(server->address());
  std::vector<std::string> open;
  for (int i = 0; i < 3; ++i) open.push_back(testing::OpenSession(stub.get(), "vehicle " + std::to_string(i)));
  for (const std::string& s : open) ASSERT_FALSE(s.empty());
  grpc::Status refused;
  const Clock::time_point t0 = Clock::now();
  EXPECT_TRUE(testing::OpenSession(stub.get(), "one too many", 1, 30, &refused).empty());
  const double ms = Ms(Clock::now() - t0);
  EXPECT_EQ(refused.error_code(), grpc::StatusCode::RESOURCE_EXHAUSTED);
  EXPECT_NE(refused.error_message().find("3 sessions, its limit (--max-sessions)"), std::string::npos)
      << refused.error_message();
  EXPECT_LT(ms, 50.0);
  v1::CloseSessionRequest close;
  close.set_session(open[0]);
  v1::CloseSessionResponse cr;
  grpc::ClientContext ctx;
  testing::SetDeadline(&ctx);
  ASSERT_TRUE(stub->CloseSession(&ctx, close, &cr).ok());
  EXPECT_FALSE(testing::OpenSession(stub.get(), "in its place").empty());
  server->Shutdown();
  server->Wait();
}

TEST(Admission, TheLimitsAreOptionsCheckedAtStart) {
  ServerOptions o;
  o.db_path = "x.sqlite";
  o.max_sessions = 0;
  EXPECT_NE(o.Validate().message().find("--max-sessions"), std::string::npos);
  o.max_sessions = 256;
  o.max_inflight_steps = 0;
  EXPECT_NE(o.Validate().message().find("--max-inflight-steps"), std::string::npos);
  o.max_inflight_steps = 5000;
  EXPECT_NE(o.Validate().message().find("[1, 4096]"), std::string::npos);
  o.max_inflight_steps = 64;
  o.shutdown_grace_s = -1;
  EXPECT_NE(o.Validate().message().find("--shutdown-grace"), std::string::npos);
}

}  // namespace
}  // namespace vtim
