// StepWheels over gRPC against a running vtim-server (any backend): steps per second
// and latency percentiles for one vehicle of 4 and 8 wheels and for 4 and 16
// simulators at once, on the demo terrain (passenger-car tires, dt = 1 ms, 5 m/s),
// each case on ground of its own. With --trace, instead, one 4-wheel vehicle drives
// a fixed sequence of steps and every step's spindle forces and sinkage are written
// to a file, so that two servers (cpu and cuda) can be compared step by step.
// A client of the public API only: it links gRPC and the generated code, nothing of
// the engine, so it runs where the server runs.
// With --fleet, the simulators of issue 13's target instead: for each count in the
// list, that many simulators at once, each a vehicle of --wheels wheels of the tire
// --preset (the paper's by default), stepping as fast as its replies come.
//   grpc_step_bench --server HOST:PORT [--seconds S]
//   grpc_step_bench --server HOST:PORT --trace FILE [--steps N] [--y Y]
//   grpc_step_bench --server HOST:PORT --fleet 1,4,16,64 [--wheels 8] [--preset paper] [--seconds S]
//                   [--warmup STEPS]   (untimed steps of each simulator first; 20 with --fleet)
#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <string>
#include <thread>
#include <vector>

#include "vtim/v1/terrain.grpc.pb.h"

namespace {

using vtim::v1::Terrain;

constexpr double kSpeed = 5.0;     // m/s
constexpr double kDt = 1e-3;

[[noreturn]] void Fail(const std::string& what, const grpc::Status& s) {
  std::fprintf(stderr, "grpc_step_bench: %s: %s (code %d)\n", what.c_str(), s.error_message().c_str(),
               int(s.error_code()));
  std::exit(1);
}

// A vehicle of `wheels` wheels driving east along y0 from x0; the undisturbed ground
// under its wheels is asked for in chunks, outside the timed steps.
class Vehicle {
 public:
  Vehicle(Terrain::Stub* stub, const std::string& name, int wheels, double x0, double y0,
          const std::string& preset = "passenger-car")
      : stub_(stub), wheels_(wheels), x_(x0), y0_(y0), radius_(preset == "paper" ? 0.4572 : 0.316) {
    vtim::v1::OpenSessionRequest open;
    open.set_name(name);
    open.set_terrain("demo");
    for (int w = 0; w < wheels; ++w) open.add_wheels()->mutable_tire()->set_preset(preset);
    vtim::v1::OpenSessionResponse session;
    grpc::ClientContext ctx;
    const grpc::Status s = stub_->OpenSession(&ctx, open, &session);
    if (!s.ok()) Fail("OpenSession", s);
    session_ = session.session();
  }

  // The next request (heights for the coming 1000 steps are fetched when needed).
  vtim::v1::StepWheelsRequest Next() {
    if (step_ % 1000 == 0) Ground();
    vtim::v1::StepWheelsRequest req;
    req.set_session(session_);
    req.set_dt(kDt);
    req.set_sequence(step_);
    const size_t base = size_t(step_ % 1000) * size_t(wheels_);
    for (int w = 0; w < wheels_; ++w) {
      vtim::v1::WheelState* s = req.add_wheels();
      s->set_x(WheelX(w, step_));
      s->set_y(WheelY(w));
      s->set_z(ground_[base + size_t(w)] + radius_ - 0.02);
      s->set_qw(1);
      s->set_vx(kSpeed);
      s->set_wy(kSpeed / (radius_ - 0.02));
    }
    ++step_;
    return req;
  }

 private:
  double WheelX(int w, uint64_t step) const { return x_ + 1.4 * (w / 2) + kSpeed * kDt * double(step); }
  double WheelY(int w) const { return y0_ + (w % 2 ? 0.75 : -0.75); }
  void Ground() {
    vtim::v1::QueryRequest q;
    q.set_terrain("demo");
    q.set_fields(2);  // undisturbed height
    for (uint64_t k = step_; k < step_ + 1000; ++k) {
      for (int w = 0; w < wheels_; ++w) {
        q.add_x(WheelX(w, k));
        q.add_y(WheelY(w));
      }
    }
    vtim::v1::QueryResponse r;
    grpc::ClientContext ctx;
    const grpc::Status s = stub_->Query(&ctx, q, &r);
    if (!s.ok()) Fail("Query", s);
    ground_.assign(r.undisturbed_height().begin(), r.undisturbed_height().end());
  }

  Terrain::Stub* stub_;
  int wheels_;
  double x_, y0_;
  double radius_;  // the preset's, m
  std::string session_;
  uint64_t step_ = 0;
  std::vector<double> ground_;
};

struct Run {
  int wheels, simulators;
  uint64_t steps = 0;
  double seconds = 0, p50_ms = 0, p99_ms = 0;
};

// Each simulator first steps `warmup` times untimed (its first steps create the soil
// tiles under it), then all step together for `seconds`.
Run Measure(const std::string& address, int wheels, int simulators, double seconds, double y0,
            const std::string& preset = "passenger-car", int warmup = 0) {
  Run run{wheels, simulators};
  std::vector<std::vector<double>> latency(static_cast<size_t>(simulators));
  std::atomic<uint64_t> steps{0};
  std::atomic<int> ready{0};
  std::vector<std::thread> threads;
  std::chrono::steady_clock::time_point start;
  std::atomic<bool> go{false};
  for (int k = 0; k < simulators; ++k) {
    threads.emplace_back([&, k] {
      auto stub = Terrain::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
      Vehicle v(stub.get(), "bench " + std::to_string(k), wheels, 20 + 22.0 * (k % 16), y0 + 8.0 * (k / 16), preset);
      vtim::v1::StepWheelsRequest req = v.Next();
      for (int w = 0; w < warmup; ++w) {
        vtim::v1::StepWheelsResponse resp;
        grpc::ClientContext ctx;
        const grpc::Status s = stub->StepWheels(&ctx, req, &resp);
        if (!s.ok()) Fail("StepWheels (warm-up)", s);
        req = v.Next();
      }
      ++ready;
      while (!go) std::this_thread::yield();
      while (std::chrono::steady_clock::now() - start < std::chrono::duration<double>(seconds)) {
        vtim::v1::StepWheelsResponse resp;
        grpc::ClientContext ctx;
        const auto t0 = std::chrono::steady_clock::now();
        const grpc::Status s = stub->StepWheels(&ctx, req, &resp);
        if (!s.ok()) Fail("StepWheels", s);
        latency[size_t(k)].push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        ++steps;
        req = v.Next();
      }
    });
  }
  while (ready < simulators) std::this_thread::sleep_for(std::chrono::milliseconds(1));
  start = std::chrono::steady_clock::now();
  go = true;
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
  return run;
}

int Trace(const std::string& address, const std::string& file, int steps, double y0) {
  auto stub = Terrain::NewStub(grpc::CreateChannel(address, grpc::InsecureChannelCredentials()));
  Vehicle v(stub.get(), "trace", 4, 30, y0);
  std::FILE* out = std::fopen(file.c_str(), "w");
  if (!out) {
    std::fprintf(stderr, "grpc_step_bench: cannot write %s\n", file.c_str());
    return 1;
  }
  std::fprintf(out, "step,wheel,fx,fy,fz,my,sinkage,energy\n");
  for (int k = 0; k < steps; ++k) {
    const vtim::v1::StepWheelsRequest req = v.Next();
    vtim::v1::StepWheelsResponse resp;
    grpc::ClientContext ctx;
    const grpc::Status s = stub->StepWheels(&ctx, req, &resp);
    if (!s.ok()) Fail("StepWheels", s);
    for (int w = 0; w < resp.wheels_size(); ++w) {
      const auto& o = resp.wheels(w);
      std::fprintf(out, "%d,%d,%.9g,%.9g,%.9g,%.9g,%.9g,%.9g\n", k, w, o.fx(), o.fy(), o.fz(), o.my(), o.sinkage(),
                   o.energy());
    }
  }
  // After the drive, the rut along the track (one Query of the deformed surface).
  vtim::v1::QueryRequest q;
  q.set_terrain("demo");
  q.set_fields(4);  // height change
  for (double x = 30; x < 30 + kSpeed * kDt * steps + 1.5; x += 0.01) {
    q.add_x(x);
    q.add_y(y0 - 0.75);
  }
  vtim::v1::QueryResponse r;
  grpc::ClientContext ctx;
  const grpc::Status s = stub->Query(&ctx, q, &r);
  if (!s.ok()) Fail("Query", s);
  for (int i = 0; i < r.height_change_size(); ++i) std::fprintf(out, "rut,%d,%.9g\n", i, r.height_change(i));
  std::fclose(out);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  std::string server, trace, fleet, preset = "paper";
  double seconds = 3, y = 60;
  int steps = 300, fleet_wheels = 8, warmup = -1;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i], v = argv[i + 1];
    if (a == "--server") server = v;
    else if (a == "--seconds") seconds = std::atof(v.c_str());
    else if (a == "--trace") trace = v;
    else if (a == "--steps") steps = std::atoi(v.c_str());
    else if (a == "--y") y = std::atof(v.c_str());
    else if (a == "--fleet") fleet = v;
    else if (a == "--wheels") fleet_wheels = std::atoi(v.c_str());
    else if (a == "--preset") preset = v;
    else if (a == "--warmup") warmup = std::atoi(v.c_str());
    else {
      std::fprintf(stderr, "grpc_step_bench: unknown option %s\n", a.c_str());
      return 2;
    }
  }
  if (server.empty()) {
    std::fprintf(stderr, "usage: grpc_step_bench --server HOST:PORT [--seconds S] [--trace FILE --steps N --y Y]\n");
    return 2;
  }
  if (!trace.empty()) return Trace(server, trace, steps, y);
  {
    auto stub = Terrain::NewStub(grpc::CreateChannel(server, grpc::InsecureChannelCredentials()));
    vtim::v1::Stats st;
    grpc::ClientContext ctx;
    const grpc::Status s = stub->GetStats(&ctx, vtim::v1::GetStatsRequest(), &st);
    if (!s.ok()) Fail("GetStats", s);
    std::printf("server backend: %s\n", st.backend().c_str());
  }
  std::printf("| wheels per vehicle | simulators | steps | steps/s (all) | steps/s per simulator | p50 ms | p99 ms |\n");
  std::printf("|---|---|---|---|---|---|---|\n");
  std::vector<std::pair<int, int>> cases = {{4, 1}, {8, 1}, {4, 4}, {4, 16}};
  std::string tires = "passenger-car";
  if (!fleet.empty()) {
    cases.clear();
    tires = preset;
    for (size_t at = 0; at < fleet.size();) {
      const size_t comma = std::min(fleet.find(',', at), fleet.size());
      const int n = std::atoi(fleet.substr(at, comma - at).c_str());
      if (n < 1 || n > 256) {
        std::fprintf(stderr, "grpc_step_bench: --fleet: each count must be in [1, 256]\n");
        return 2;
      }
      cases.emplace_back(fleet_wheels, n);
      at = comma + 1;
    }
  }
  double y0 = 100;
  for (auto [wheels, sims] : cases) {
    const Run r = Measure(server, wheels, sims, seconds, y0, tires, warmup >= 0 ? warmup : fleet.empty() ? 0 : 20);
    y0 += 8.0 * ((sims + 15) / 16) + 22;  // fresh ground for the next case
    std::printf("| %d | %d | %llu | %.1f | %.1f | %.2f | %.2f |\n", r.wheels, r.simulators,
                static_cast<unsigned long long>(r.steps), double(r.steps) / r.seconds,
                double(r.steps) / r.seconds / r.simulators, r.p50_ms, r.p99_ms);
    std::fflush(stdout);
  }
  return 0;
}
