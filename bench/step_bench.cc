// Steps over gRPC on loopback: steps per second and latency percentiles of
// StepWheels for one vehicle of 4 and 8 wheels and for 1, 4 and 16 simulators at
// once (4 wheels each), on the demo terrain with the CPU backend (passenger-car
// tires, the demo's 10 cm soil grid, dt = 1 ms, driving at 5 m/s). Prints a
// markdown table for docs/PERFORMANCE.md.
//   step_bench [--seconds S] [--max-batch N]   (N = 1: no batching across sessions)
#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>

#include "demo_terrain.h"
#include "support/demo_database.h"
#include "support/temp_dir.h"
#include "vtim/db/store.h"
#include "vtim/server/server.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim {
namespace {

struct Run {
  int wheels, simulators;
  uint64_t steps = 0;
  double seconds = 0, p50_ms = 0, p99_ms = 0;
};

// One vehicle: wheels in pairs 1.5 m apart across, 1.4 m apart along, at (x, y).
v1::StepWheelsRequest Vehicle(const std::string& session, int wheels, double x, double y) {
  v1::StepWheelsRequest req;
  req.set_session(session);
  req.set_dt(1e-3);
  for (int w = 0; w < wheels; ++w) {
    const double wx = x + 1.4 * (w / 2), wy = y + (w % 2 ? 0.75 : -0.75);
    v1::WheelState* s = req.add_wheels();
    s->set_x(wx);
    s->set_y(wy);
    s->set_z(tools::DemoBaseHeight(wx, wy) + 0.316 - 0.02);
    s->set_qw(1);
    s->set_vx(5.0);
    s->set_wy(5.0 / 0.30);
  }
  return req;
}

Run Measure(int wheels, int simulators, double seconds, uint32_t max_batch) {
  testing::TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  if (!testing::MakeDemoDatabase(db).ok()) std::abort();
  ServerOptions o;
  o.db_path = db;
  o.listen = "127.0.0.1:0";
  o.engine.max_batch_steps = max_batch;
  auto server = Server::Start(o);
  if (!server.ok()) std::abort();
  Run run{wheels, simulators};
  std::vector<std::vector<double>> latency(static_cast<size_t>(simulators));
  std::atomic<uint64_t> steps{0};
  const auto start = std::chrono::steady_clock::now();
  std::vector<std::thread> threads;
  for (int k = 0; k < simulators; ++k) {
    threads.emplace_back([&, k] {
      auto stub = v1::Terrain::NewStub(grpc::CreateChannel((*server)->address(), grpc::InsecureChannelCredentials()));
      v1::OpenSessionRequest open;
      open.set_name("bench " + std::to_string(k));
      open.set_terrain("demo");
      for (int w = 0; w < wheels; ++w) open.add_wheels()->mutable_tire()->set_preset("passenger-car");
      v1::OpenSessionResponse session;
      grpc::ClientContext octx;
      if (!stub->OpenSession(&octx, open, &session).ok()) std::abort();
      const double x0 = 20 + 22.0 * (k % 16), y0 = 40 + 60.0 * (k / 16);
      double x = x0;
      while (std::chrono::steady_clock::now() - start < std::chrono::duration<double>(seconds)) {
        v1::StepWheelsRequest req = Vehicle(session.session(), wheels, x, y0);
        v1::StepWheelsResponse resp;
        grpc::ClientContext ctx;
        const auto t0 = std::chrono::steady_clock::now();
        if (!stub->StepWheels(&ctx, req, &resp).ok()) std::abort();
        latency[size_t(k)].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        ++steps;
        x += 5.0 * 1e-3;
      }
    });
  }
  for (auto& t : threads) t.join();
  run.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  run.steps = steps;
  std::vector<double> all;
  for (auto& l : latency) all.insert(all.end(), l.begin(), l.end());
  std::sort(all.begin(), all.end());
  if (!all.empty()) {
    run.p50_ms = all[all.size() / 2];
    run.p99_ms = all[std::min(all.size() - 1, size_t(double(all.size()) * 0.99))];
  }
  (*server)->Shutdown();
  (*server)->Wait();
  return run;
}

}  // namespace
}  // namespace vtim

int main(int argc, char** argv) {
  double seconds = 3;
  uint32_t max_batch = vtim::EngineOptions().max_batch_steps;
  for (int i = 1; i + 1 < argc; ++i) {
    if (std::strcmp(argv[i], "--seconds") == 0) seconds = std::atof(argv[i + 1]);
    if (std::strcmp(argv[i], "--max-batch") == 0) max_batch = uint32_t(std::atoi(argv[i + 1]));  // 1: no batching
  }
  std::printf("| wheels per vehicle | simulators | steps | steps/s (all) | steps/s per simulator | p50 ms | p99 ms |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  const std::pair<int, int> cases[] = {{4, 1}, {8, 1}, {4, 4}, {4, 16}};
  for (auto [wheels, sims] : cases) {
    const vtim::Run r = vtim::Measure(wheels, sims, seconds, max_batch);
    std::printf("| %d | %d | %llu | %.1f | %.1f | %.2f | %.2f |\n", r.wheels, r.simulators,
                static_cast<unsigned long long>(r.steps), double(r.steps) / r.seconds,
                double(r.steps) / r.seconds / r.simulators, r.p50_ms, r.p99_ms);
    std::fflush(stdout);
  }
  return 0;
}
