// Clients that fail: a stream cancelled in the middle, a client process killed in the
// middle of its stream, a session that is never closed, and a server restarted under
// connected clients. Each ends with the terrain equal, bit for bit, to a replay of
// exactly the steps the server applied, in its order, on a fresh copy of the terrain:
// no step is half applied, none lost, none applied twice.
#include <gtest/gtest.h>

#include <atomic>
#include <cstdio>
#include <map>
#include <mutex>
#include <thread>

#include "support/commands.h"
#include "support/demo_database.h"
#include "support/server_process.h"
#include "support/temp_dir.h"
#include "support/terrain_client.h"
#include "vtim/server/server.h"

namespace vtim {
namespace {

using testing::FreePort;
using testing::TempDir;

// Steps and the sessions they belong to, in the server's order.
struct Applied {
  std::string session;  // the recording's own name for the session (one per vehicle life)
  v1::StepWheelsRequest request;
};

std::unique_ptr<Server> StartServer(const std::string& db) {
  ServerOptions o;
  o.db_path = db;
  o.listen = "127.0.0.1:0";
  o.checkpoint_interval_s = 0;
  auto s = Server::Start(o);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return s.ok() ? std::move(s).value() : nullptr;
}

// The area the tests drive on: one soil tile and its neighbours.
testing::Surface Ground(v1::Terrain::Stub* stub) { return testing::QuerySurface(stub, 99.5, 58.5, 101.5, 61.5); }
testing::Region Soil(v1::Terrain::Stub* stub) { return testing::ReadRegion(stub, 95, 55, 110, 65); }

// Replays the steps, in order, on a fresh demo terrain; the ground and soil after them.
void Replay(const std::vector<Applied>& steps, testing::Surface* ground, testing::Region* soil) {
  TempDir dir;
  const std::string db = dir.File("replay.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  std::unique_ptr<Server> server = StartServer(db);
  ASSERT_TRUE(server);
  auto stub = testing::Connect(server->address());
  std::map<std::string, std::string> sessions;
  uint64_t expected = 0;
  for (const Applied& a : steps) {
    std::string& id = sessions[a.session];
    if (id.empty()) id = testing::OpenSession(stub.get(), "replay " + a.session);
    v1::StepWheelsRequest req = a.request;
    req.set_session(id);
    grpc::ClientContext ctx;
    testing::SetDeadline(&ctx);
    v1::StepWheelsResponse resp;
    ASSERT_TRUE(stub->StepWheels(&ctx, req, &resp).ok());
    EXPECT_EQ(resp.step(), ++expected);
  }
  *ground = Ground(stub.get());
  *soil = Soil(stub.get());
  server->Shutdown();
  server->Wait();
}

void ExpectSameTerrain(const testing::Surface& live, const testing::Region& live_soil,
                       const std::vector<Applied>& steps) {
  testing::Surface ground;
  testing::Region soil;
  Replay(steps, &ground, &soil);
  ASSERT_TRUE(live.status.ok() && ground.status.ok() && live_soil.status.ok() && soil.status.ok());
  EXPECT_TRUE(ground == live) << "the ground differs from the replay of the applied steps";
  EXPECT_TRUE(soil == live_soil) << "the soil state differs from the replay of the applied steps";
  float deepest = 0;
  for (float c : live.change) deepest = std::min(deepest, c);
  EXPECT_LT(deepest, -1e-4f) << "the steps made a rut";
}

uint64_t Steps(v1::Terrain::Stub* stub) {
  v1::Stats s;
  EXPECT_TRUE(testing::GetStats(stub, &s).ok());
  return s.steps();
}

TEST(ClientFault, AStreamCancelledMidwayLeavesExactlyTheStepsItWasAnsweredOrApplied) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  std::unique_ptr<Server> server = StartServer(db);
  ASSERT_TRUE(server);
  auto stub = testing::Connect(server->address());
  const std::string session = testing::OpenSession(stub.get(), "cancelled");
  std::vector<v1::StepWheelsRequest> sent;
  int answered = 0;
  {
    grpc::ClientContext ctx;
    auto stream = stub->StreamWheels(&ctx);
    // Forty messages sent ahead; ten answers read; then the client gives up.
    for (uint64_t k = 0; k < 40; ++k) {
      sent.push_back(testing::RollingStep(session, 100 + 0.01 * double(k), 60, k));
      ASSERT_TRUE(stream->Write(sent.back()));
    }
    v1::StepWheelsResponse resp;
    for (; answered < 10 && stream->Read(&resp); ++answered) EXPECT_EQ(resp.step(), uint64_t(answered + 1));
    ctx.TryCancel();
    EXPECT_EQ(stream->Finish().error_code(), grpc::StatusCode::CANCELLED);
  }
  ASSERT_EQ(answered, 10);
  // The server stops stepping the stream soon after; what it applied is a prefix.
  uint64_t applied = Steps(stub.get());
  for (int wait = 0; wait < 50; ++wait) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    const uint64_t now = Steps(stub.get());
    if (now == applied && wait > 5) break;
    applied = now;
  }
  EXPECT_GE(applied, 10u);
  EXPECT_LE(applied, 40u);
  std::printf("stream cancelled after 10 answers; the server applied %llu of 40 messages\n",
              static_cast<unsigned long long>(applied));
  std::vector<Applied> steps;
  for (uint64_t k = 0; k < applied; ++k) steps.push_back({"a", sent[k]});
  ExpectSameTerrain(Ground(stub.get()), Soil(stub.get()), steps);
  // The session outlives its stream: the next step continues it.
  grpc::ClientContext ctx;
  testing::SetDeadline(&ctx);
  v1::StepWheelsResponse resp;
  ASSERT_TRUE(stub->StepWheels(&ctx, testing::RollingStep(session, 100 + 0.01 * double(applied), 60, applied), &resp).ok());
  EXPECT_EQ(resp.step(), applied + 1);
  server->Shutdown();
  server->Wait();
}

TEST(ClientFault, AClientProcessKilledMidStreamLeavesExactlyTheStepsTheServerApplied) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  std::unique_ptr<Server> server = StartServer(db);
  ASSERT_TRUE(server);
  auto stub = testing::Connect(server->address());
  // The client: a process of its own, with an idle timeout of 1 s.
  int out[2];
  ASSERT_EQ(pipe2(out, O_CLOEXEC), 0);
  const std::string address = server->address();
  const pid_t client = fork();
  if (client == 0) {
    dup2(out[1], STDOUT_FILENO);
    execl(VTIM_STREAM_CLIENT_BIN, VTIM_STREAM_CLIENT_BIN, address.c_str(), "100", "60", "1",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  close(out[1]);
  FILE* f = fdopen(out[0], "r");
  char line[256];
  int answered = 0;
  while (answered < 25 && std::fgets(line, sizeof(line), f)) answered += std::strncmp(line, "step ", 5) == 0;
  ASSERT_EQ(answered, 25) << "the client process did not step";
  kill(client, SIGKILL);
  int status = 0;
  waitpid(client, &status, 0);
  std::fclose(f);
  // The server notices the dead connection and stops; its session stays until it expires.
  v1::Stats stats;
  uint64_t applied = 0;
  for (int wait = 0; wait < 100; ++wait) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    ASSERT_TRUE(testing::GetStats(stub.get(), &stats).ok());
    if (stats.steps() == applied && wait > 5) break;
    applied = stats.steps();
  }
  EXPECT_GE(applied, 25u);
  EXPECT_LE(applied, 27u) << "a client has one message in flight, and at most one more in its buffers";
  EXPECT_EQ(stats.sessions(), 1u);
  std::vector<Applied> steps;
  for (uint64_t k = 0; k < applied; ++k) steps.push_back({"a", testing::RollingStep("", 100 + 0.01 * double(k), 60, k)});
  ExpectSameTerrain(Ground(stub.get()), Soil(stub.get()), steps);
  std::this_thread::sleep_for(std::chrono::milliseconds(1500));
  ASSERT_TRUE(testing::GetStats(stub.get(), &stats).ok());
  EXPECT_EQ(stats.sessions(), 0u) << "the dead client's session expired";
  EXPECT_EQ(stats.steps(), applied);
  server->Shutdown();
  server->Wait();
}

TEST(ClientFault, ASessionThatIsNeverClosedExpiresAndItsStreamEndsWithNotFoundRutsKept) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  std::unique_ptr<Server> server = StartServer(db);
  ASSERT_TRUE(server);
  auto stub = testing::Connect(server->address());
  const std::string session = testing::OpenSession(stub.get(), "forgotten", 1, 0.5);
  grpc::ClientContext ctx;
  auto stream = stub->StreamWheels(&ctx);
  std::vector<Applied> steps;
  for (uint64_t k = 0; k < 8; ++k) {
    steps.push_back({"a", testing::RollingStep(session, 100 + 0.01 * double(k), 60, k)});
    ASSERT_TRUE(stream->Write(steps.back().request));
    v1::StepWheelsResponse resp;
    ASSERT_TRUE(stream->Read(&resp));
  }
  // The client goes quiet with its stream open; the session expires under it.
  std::this_thread::sleep_for(std::chrono::milliseconds(1200));
  v1::Stats stats;
  ASSERT_TRUE(testing::GetStats(stub.get(), &stats).ok());
  EXPECT_EQ(stats.sessions(), 0u);
  ASSERT_TRUE(stream->Write(testing::RollingStep(session, 100.08, 60, 8)));
  v1::StepWheelsResponse resp;
  EXPECT_FALSE(stream->Read(&resp));
  const grpc::Status ended = stream->Finish();
  EXPECT_EQ(ended.error_code(), grpc::StatusCode::NOT_FOUND);
  EXPECT_NE(ended.error_message().find("session"), std::string::npos) << ended.error_message();
  EXPECT_EQ(Steps(stub.get()), 8u) << "the message after the expiry was not applied";
  ExpectSameTerrain(Ground(stub.get()), Soil(stub.get()), steps);
  server->Shutdown();
  server->Wait();
}

// A simulator that keeps driving through server restarts: it streams its steps, and
// when the stream fails it reconnects, opens a new session where the old one is gone
// (the vehicle starts a new life), and goes on.
struct Simulator {
  int id = 0;
  std::mutex* mu = nullptr;
  std::map<uint64_t, Applied>* by_step = nullptr;  // GUARDED_BY(*mu)
  std::map<grpc::StatusCode, int> failures;
  std::map<grpc::StatusCode, std::string> last_message;
  int duplicates = 0;
  void Run(const std::string& address, const std::atomic<bool>* stop) {
    // A channel of its own, made again after a failure: gRPC's reconnection backoff
    // (1 s growing to 2 min) would keep the simulator waiting after the server is back.
    auto connect = [&address] {
      grpc::ChannelArguments args;
      args.SetInt(GRPC_ARG_USE_LOCAL_SUBCHANNEL_POOL, 1);
      return v1::Terrain::NewStub(grpc::CreateCustomChannel(address, grpc::InsecureChannelCredentials(), args));
    };
    auto stub = connect();
    std::string session;
    int life = 0;
    uint64_t k = 0;
    while (!stop->load()) {
      if (session.empty()) {
        grpc::Status opened;
        session = testing::OpenSession(stub.get(), "simulator " + std::to_string(id), 1, 30, &opened);
        if (session.empty()) {
          ++failures[opened.error_code()];
          if (opened.error_code() == grpc::StatusCode::UNAVAILABLE) stub = connect();
          std::this_thread::sleep_for(std::chrono::milliseconds(20));
          continue;
        }
        ++life;
      }
      grpc::ClientContext ctx;
      testing::SetDeadline(&ctx, 30);
      auto stream = stub->StreamWheels(&ctx);
      while (!stop->load()) {
        const v1::StepWheelsRequest req = testing::RollingStep(session, 100 + 0.01 * double(k % 150), 59.2 + 1.6 * id, k);
        if (!stream->Write(req)) break;
        v1::StepWheelsResponse resp;
        if (!stream->Read(&resp)) break;
        ++k;
        std::lock_guard<std::mutex> lock(*mu);
        const std::string name = std::to_string(id) + "/" + std::to_string(life);
        if (!by_step->emplace(resp.step(), Applied{name, req}).second) ++duplicates;
      }
      stream->WritesDone();
      const grpc::Status s = stream->Finish();
      if (s.ok()) continue;
      ++failures[s.error_code()];
      last_message[s.error_code()] = s.error_message();
      if (s.error_code() == grpc::StatusCode::NOT_FOUND) session.clear();  // a restarted server
      if (s.error_code() == grpc::StatusCode::UNAVAILABLE) stub = connect();
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
};

TEST(ClientFault, ClientsOfARestartedServerGetUnavailableReconnectAndContinueWithNothingLost) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db).ok());
  testing::ServerProcessOptions o;
  o.listen = "127.0.0.1:" + std::to_string(FreePort());
  auto server = std::make_unique<testing::ServerProcess>(VTIM_SERVER_BIN, db, o);
  ASSERT_FALSE(server->address().empty()) << server->log();
  std::mutex mu;
  std::map<uint64_t, Applied> by_step;
  std::atomic<bool> stop{false};
  Simulator sims[2];
  std::vector<std::thread> threads;
  for (int i = 0; i < 2; ++i) {
    sims[i].id = i;
    sims[i].mu = &mu;
    sims[i].by_step = &by_step;
    threads.emplace_back([&, i] { sims[i].Run(o.listen, &stop); });
  }
  auto count = [&] {
    std::lock_guard<std::mutex> lock(mu);
    return by_step.size();
  };
  auto wait_for_steps = [&](size_t n) {
    for (int t = 0; t < 600 && count() < n; ++t) std::this_thread::sleep_for(std::chrono::milliseconds(10));
  };
  wait_for_steps(40);
  // Restart: a clean stop (SIGTERM), a moment without a server, a new one on the same port.
  EXPECT_EQ(server->Stop(SIGTERM), 0) << server->log();
  const size_t before_restart = count();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  server = std::make_unique<testing::ServerProcess>(VTIM_SERVER_BIN, db, o);
  ASSERT_FALSE(server->address().empty()) << server->log();

  wait_for_steps(before_restart + 40);
  stop = true;
  for (std::thread& t : threads) t.join();
  EXPECT_EQ(server->Stop(SIGTERM), 0) << server->log();
  for (const Simulator& s : sims) {
    for (const auto& [code, n] : s.failures) {
      std::printf("simulator %d: %d calls failed with code %d (the last: %s)\n", s.id, n, int(code),
                  s.last_message.count(code) ? s.last_message.at(code).c_str() : "");
    }
  }
  ASSERT_GE(count(), before_restart + 40) << "the clients did not continue after the restart\n" << server->log();
  for (const Simulator& s : sims) {
    EXPECT_EQ(s.duplicates, 0);
    EXPECT_GE(s.failures.count(grpc::StatusCode::UNAVAILABLE), 1u) << "simulator " << s.id << " saw no UNAVAILABLE";
    for (const auto& [code, n] : s.failures) {
      EXPECT_TRUE(code == grpc::StatusCode::UNAVAILABLE || code == grpc::StatusCode::NOT_FOUND)
          << "simulator " << s.id << ": " << n << " failures with code " << int(code);
    }
  }
  // Every step of both servers is there once, numbered on across the restart.
  std::vector<Applied> steps;
  uint64_t expected = 0;
  for (const auto& [step, applied] : by_step) {
    EXPECT_EQ(step, ++expected) << "a step number is missing";
    steps.push_back(applied);
  }
  std::unique_ptr<Server> after = StartServer(db);
  ASSERT_TRUE(after);
  auto stub = testing::Connect(after->address());
  v1::Stats stats;
  ASSERT_TRUE(testing::GetStats(stub.get(), &stats).ok());
  EXPECT_EQ(stats.durable_step(), by_step.rbegin()->first) << "a clean stop keeps every acknowledged step";
  ExpectSameTerrain(Ground(stub.get()), Soil(stub.get()), steps);
  after->Shutdown();
  after->Wait();
}

}  // namespace
}  // namespace vtim
