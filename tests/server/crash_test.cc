// Durability and ordering on a real server process: kill -9 in the middle of a
// stepping client leaves the database with exactly the last completed checkpoint;
// four clients stepping on the same ground end in the state that replaying the
// server's step order in one client gives.
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <map>
#include <mutex>
#include <thread>

#include "demo_terrain.h"
#include "support/demo_database.h"
#include "support/temp_dir.h"
#include "vtim/db/store.h"
#include "vtim/server/server.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim {
namespace {

using testing::TempDir;

void MakeDemo(const std::string& db) { ASSERT_TRUE(testing::MakeDemoDatabase(db).ok()); }

// vtim-server as its own process; its port from the line it prints.
struct ServerProcess {
  pid_t pid = -1;
  std::string address;
  explicit ServerProcess(const std::string& db) {
    int out[2];
    if (pipe(out) != 0) return;
    pid = fork();
    if (pid == 0) {
      dup2(out[1], STDOUT_FILENO);
      close(out[0]);
      execl(VTIM_SERVER_BIN, VTIM_SERVER_BIN, "--db", db.c_str(), "--listen", "127.0.0.1:0", "--checkpoint-interval",
            "0", static_cast<char*>(nullptr));
      _exit(127);
    }
    close(out[1]);
    FILE* f = fdopen(out[0], "r");
    char line[512];
    while (f && std::fgets(line, sizeof(line), f)) {
      const std::string s(line);
      const size_t at = s.find("listening on ");
      if (at != std::string::npos) {
        address = s.substr(at + 13);
        while (!address.empty() && (address.back() == '\n' || address.back() == '\r')) address.pop_back();
        break;
      }
    }
  }
  // Sends the signal and returns the exit status (-1 unless it exited).
  int Stop(int signal) {
    if (pid <= 0) return -1;
    kill(pid, signal);
    int status = 0;
    waitpid(pid, &status, 0);
    pid = -1;
    return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  }
  void Kill() { Stop(SIGKILL); }
  ~ServerProcess() { Kill(); }
};

v1::TireSpec CoarseTire() {
  v1::TireSpec t;
  t.set_preset("paper");
  t.set_rings(12);
  t.set_elements(72);
  t.set_radial_stiffness(5000);
  return t;
}

std::string OpenSession(v1::Terrain::Stub* stub, const std::string& name) {
  v1::OpenSessionRequest req;
  req.set_name(name);
  req.set_terrain("demo");
  *req.add_wheels()->mutable_tire() = CoarseTire();
  v1::OpenSessionResponse resp;
  grpc::ClientContext ctx;
  EXPECT_TRUE(stub->OpenSession(&ctx, req, &resp).ok());
  return resp.session();
}

// A wheel rolling slowly in +x across (x, 60), pressed 3 cm into the demo's ground.
v1::StepWheelsRequest Rolling(const std::string& session, double x) {
  const double y = 60;
  v1::StepWheelsRequest req;
  req.set_session(session);
  req.set_dt(0.02);
  v1::WheelState* w = req.add_wheels();
  w->set_x(x);
  w->set_y(y);
  w->set_z(tools::DemoBaseHeight(x, y) + 0.4572 - 0.03);
  w->set_qw(1);
  w->set_vx(0.5);
  w->set_wy(0.5 / 0.43);
  return req;
}

std::vector<float> Changes(v1::Terrain::Stub* stub, double x0, double x1) {
  v1::QueryRequest q;
  q.set_terrain("demo");
  q.set_fields(v1::QUERY_FIELD_HEIGHT_CHANGE);
  for (double x = x0; x <= x1; x += 0.05) {
    for (double y = 59.6; y <= 60.4; y += 0.05) {
      q.add_x(x);
      q.add_y(y);
    }
  }
  v1::QueryResponse r;
  grpc::ClientContext ctx;
  EXPECT_TRUE(stub->Query(&ctx, q, &r).ok());
  return std::vector<float>(r.height_change().begin(), r.height_change().end());
}

TEST(Crash, KillNineMidStepKeepsExactlyTheLastCheckpoint) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  MakeDemo(db);
  std::vector<float> at_checkpoint;
  {
    ServerProcess server(db);
    ASSERT_FALSE(server.address.empty());
    auto stub = v1::Terrain::NewStub(grpc::CreateChannel(server.address, grpc::InsecureChannelCredentials()));
    const std::string session = OpenSession(stub.get(), "before");
    v1::StepWheelsResponse resp;
    for (int k = 0; k < 15; ++k) {
      grpc::ClientContext ctx;
      ASSERT_TRUE(stub->StepWheels(&ctx, Rolling(session, 100 + 0.01 * k), &resp).ok());
    }
    grpc::ClientContext cctx;
    v1::CheckpointResponse cp;
    ASSERT_TRUE(stub->Checkpoint(&cctx, v1::CheckpointRequest(), &cp).ok());
    ASSERT_EQ(cp.step(), 15u);
    at_checkpoint = Changes(stub.get(), 99.6, 100.8);
    // Keep stepping from another thread and kill the server in the middle of it.
    std::atomic<int> acknowledged{0};
    std::thread client([&] {
      for (int k = 15; k < 400; ++k) {
        grpc::ClientContext ctx;
        if (!stub->StepWheels(&ctx, Rolling(session, 100 + 0.01 * k), &resp).ok()) return;
        ++acknowledged;
      }
    });
    while (acknowledged < 10) std::this_thread::sleep_for(std::chrono::milliseconds(5));
    server.Kill();
    client.join();
    EXPECT_GE(acknowledged.load(), 10);
  }
  // The file is whole, and holds the checkpoint's state, not the later steps.
  {
    auto store = Store::Open(db);
    ASSERT_TRUE(store.ok()) << store.status().ToString();
    EXPECT_TRUE((*store)->CheckIntegrity().ok());
  }
  ServerOptions o;
  o.db_path = db;
  o.listen = "127.0.0.1:0";
  auto server = Server::Start(o);
  ASSERT_TRUE(server.ok()) << server.status().ToString();
  auto stub = v1::Terrain::NewStub(grpc::CreateChannel((*server)->address(), grpc::InsecureChannelCredentials()));
  const std::vector<float> after = Changes(stub.get(), 99.6, 100.8);
  ASSERT_EQ(after.size(), at_checkpoint.size());
  float deepest = 0;
  for (size_t i = 0; i < after.size(); ++i) {
    EXPECT_EQ(after[i], at_checkpoint[i]) << "point " << i;
    deepest = std::min(deepest, after[i]);
  }
  EXPECT_LT(deepest, -1e-4f) << "the checkpointed rut is there";
  // And the server steps again on it.
  const std::string session = OpenSession(stub.get(), "after");
  grpc::ClientContext ctx;
  v1::StepWheelsResponse resp;
  EXPECT_TRUE(stub->StepWheels(&ctx, Rolling(session, 100.2), &resp).ok());
  (*server)->Shutdown();
  (*server)->Wait();
}

TEST(Shutdown, SigtermWritesTheStepsNotYetCheckpointed) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  MakeDemo(db);
  std::vector<float> before;
  {
    ServerProcess server(db);
    ASSERT_FALSE(server.address.empty());
    auto stub = v1::Terrain::NewStub(grpc::CreateChannel(server.address, grpc::InsecureChannelCredentials()));
    const std::string session = OpenSession(stub.get(), "sigterm");
    for (int k = 0; k < 10; ++k) {
      grpc::ClientContext ctx;
      v1::StepWheelsResponse resp;
      ASSERT_TRUE(stub->StepWheels(&ctx, Rolling(session, 200 + 0.01 * k), &resp).ok());
    }
    before = Changes(stub.get(), 199.6, 200.6);
    EXPECT_EQ(server.Stop(SIGTERM), 0) << "a clean exit";
  }
  ServerOptions o;
  o.db_path = db;
  o.listen = "127.0.0.1:0";
  auto server = Server::Start(o);
  ASSERT_TRUE(server.ok());
  auto stub = v1::Terrain::NewStub(grpc::CreateChannel((*server)->address(), grpc::InsecureChannelCredentials()));
  const std::vector<float> after = Changes(stub.get(), 199.6, 200.6);
  ASSERT_EQ(after.size(), before.size());
  float deepest = 0;
  for (size_t i = 0; i < after.size(); ++i) {
    EXPECT_EQ(after[i], before[i]);
    deepest = std::min(deepest, after[i]);
  }
  EXPECT_LT(deepest, -1e-4f);
  (*server)->Shutdown();
  (*server)->Wait();
}

TEST(Concurrency, FourClientsOnOnePatchEqualTheirRecordedOrderReplayed) {
  TempDir dir;
  const std::string db = dir.File("live.sqlite"), replay_db = dir.File("replay.sqlite");
  MakeDemo(db);
  MakeDemo(replay_db);
  struct Applied {
    int client;
    v1::StepWheelsRequest request;
  };
  std::map<uint64_t, Applied> by_step;
  std::vector<float> live;
  {
    ServerOptions o;
    o.db_path = db;
    o.listen = "127.0.0.1:0";
    auto server = Server::Start(o);
    ASSERT_TRUE(server.ok());
    std::mutex mu;
    std::vector<std::thread> clients;
    std::atomic<int> failures{0};
    for (int c = 0; c < 4; ++c) {
      clients.emplace_back([&, c] {
        auto stub = v1::Terrain::NewStub(grpc::CreateChannel((*server)->address(), grpc::InsecureChannelCredentials()));
        const std::string session = OpenSession(stub.get(), "client " + std::to_string(c));
        for (int k = 0; k < 12; ++k) {
          v1::StepWheelsRequest req = Rolling(session, 100 + 0.04 * c + 0.01 * k);  // overlapping tracks
          req.set_sequence(uint64_t(k));
          grpc::ClientContext ctx;
          v1::StepWheelsResponse resp;
          if (!stub->StepWheels(&ctx, req, &resp).ok()) {
            ++failures;
            continue;
          }
          std::lock_guard<std::mutex> lock(mu);
          if (!by_step.emplace(resp.step(), Applied{c, req}).second) ++failures;  // a step number twice
        }
      });
    }
    for (auto& t : clients) t.join();
    ASSERT_EQ(failures.load(), 0);
    ASSERT_EQ(by_step.size(), 48u) << "every step acknowledged once";
    EXPECT_EQ(by_step.begin()->first, 1u);
    EXPECT_EQ(by_step.rbegin()->first, 48u) << "no step lost";
    auto stub = v1::Terrain::NewStub(grpc::CreateChannel((*server)->address(), grpc::InsecureChannelCredentials()));
    live = Changes(stub.get(), 99.5, 101.0);
    (*server)->Shutdown();
    (*server)->Wait();
  }
  // Replay in the server's order, from one client, on a fresh copy of the terrain.
  ServerOptions o;
  o.db_path = replay_db;
  o.listen = "127.0.0.1:0";
  auto server = Server::Start(o);
  ASSERT_TRUE(server.ok());
  auto stub = v1::Terrain::NewStub(grpc::CreateChannel((*server)->address(), grpc::InsecureChannelCredentials()));
  std::vector<std::string> sessions;
  for (int c = 0; c < 4; ++c) sessions.push_back(OpenSession(stub.get(), "replay " + std::to_string(c)));
  for (auto& [step, applied] : by_step) {
    v1::StepWheelsRequest req = applied.request;
    req.set_session(sessions[size_t(applied.client)]);
    grpc::ClientContext ctx;
    v1::StepWheelsResponse resp;
    ASSERT_TRUE(stub->StepWheels(&ctx, req, &resp).ok());
    EXPECT_EQ(resp.step(), step);
  }
  const std::vector<float> replayed = Changes(stub.get(), 99.5, 101.0);
  ASSERT_EQ(replayed.size(), live.size());
  float deepest = 0;
  for (size_t i = 0; i < live.size(); ++i) {
    EXPECT_EQ(replayed[i], live[i]) << "point " << i;
    deepest = std::min(deepest, live[i]);
  }
  EXPECT_LT(deepest, -1e-4f);
  (*server)->Shutdown();
  (*server)->Wait();
}

}  // namespace
}  // namespace vtim
