// The soak: a real vtim-server process on loopback, 16 simulators (4-wheel vehicles,
// passenger-car tires, dt = 1 ms, 5 m/s, each driving laps of 3 m on ground of its
// own) stepping as fast as the server answers, and query clients asking for heights
// and soil state in between, for --seconds (default 120). Periodic checkpoints run
// as in production (every 1 s). It reports steps/s and step latency (p50, p99,
// p99.9) over the whole run and per interval, the query latency, the server's RSS
// over time (from /proc/PID/status) and whether it levelled off, and checks that the
// step numbers of the responses are unique and contiguous (no step lost or applied
// twice). Not a CI test: it takes minutes. Results go into docs/RELIABILITY.md.
//   soak_bench [--seconds S] [--simulators N] [--query-clients N] [--sample-every S]
//              [--server-bin PATH] [--db FILE]
#include <grpcpp/grpcpp.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <map>
#include <mutex>
#include <random>
#include <string>
#include <thread>
#include <vector>

#include "demo_terrain.h"
#include "support/demo_database.h"
#include "support/server_process.h"
#include "support/temp_dir.h"
#include "support/terrain_client.h"

namespace vtim {
namespace {

using Clock = std::chrono::steady_clock;

struct Options {
  double seconds = 120;
  int simulators = 16;
  int query_clients = 2;
  double sample_every = 5;
  std::string server_bin = VTIM_SERVER_BIN;
  std::string db;  // empty: a new demo terrain in a temporary folder
};

constexpr double kRadius = 0.316, kSpeed = 5.0, kDt = 1e-3, kLap = 3.0;  // m, m/s, s, m

// One 4-wheel vehicle driving laps of kLap m east from (x0, y0).
v1::StepWheelsRequest VehicleStep(const std::string& session, double x0, double y0, uint64_t k) {
  v1::StepWheelsRequest req;
  req.set_session(session);
  req.set_dt(kDt);
  req.set_sequence(k);
  const double x = x0 + std::fmod(kSpeed * kDt * double(k), kLap);
  for (int w = 0; w < 4; ++w) {
    const double wx = x + 1.4 * (w / 2), wy = y0 + (w % 2 ? 0.75 : -0.75);
    v1::WheelState* s = req.add_wheels();
    s->set_x(wx);
    s->set_y(wy);
    s->set_z(tools::DemoBaseHeight(wx, wy) + kRadius - 0.02);
    s->set_qw(1);
    s->set_vx(kSpeed);
    s->set_wy(kSpeed / (kRadius - 0.02));
  }
  return req;
}

double Percentile(std::vector<double>& v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(double(v.size()) * p))];
}

double RssMiB(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  std::string line;
  while (std::getline(status, line)) {
    if (line.rfind("VmRSS:", 0) == 0) return std::atof(line.c_str() + 6) / 1024.0;
  }
  return 0;
}

struct Shared {
  std::mutex mu;
  std::vector<uint64_t> step_numbers;            // GUARDED_BY(mu)
  std::vector<std::pair<double, double>> steps;  // (seconds since start, latency ms); GUARDED_BY(mu)
  std::vector<double> query_ms;                  // GUARDED_BY(mu)
  std::map<int, int> step_errors, query_errors;  // by gRPC code; GUARDED_BY(mu)
};

int Run(const Options& o) {
  testing::TempDir dir;
  const std::string db = o.db.empty() ? dir.File("soak.sqlite") : o.db;
  if (o.db.empty() && !testing::MakeDemoDatabase(db).ok()) {
    std::fprintf(stderr, "soak_bench: cannot make the demo terrain\n");
    return 1;
  }
  testing::ServerProcess server(o.server_bin, db);
  if (server.address().empty()) {
    std::fprintf(stderr, "soak_bench: the server did not start:\n%s\n", server.log().c_str());
    return 1;
  }
  auto control = testing::Connect(server.address());
  v1::Stats stats;
  testing::GetStats(control.get(), &stats);
  const uint64_t first_step = stats.steps() + 1;
  Shared shared;
  std::atomic<bool> stop{false};
  const Clock::time_point start = Clock::now();
  auto since = [&] { return std::chrono::duration<double>(Clock::now() - start).count(); };
  std::vector<std::thread> threads;
  for (int k = 0; k < o.simulators; ++k) {
    threads.emplace_back([&, k] {
      auto stub = testing::Connect(server.address());
      v1::OpenSessionRequest open;
      open.set_name("soak " + std::to_string(k));
      open.set_terrain("demo");
      for (int w = 0; w < 4; ++w) open.add_wheels()->mutable_tire()->set_preset("passenger-car");
      v1::OpenSessionResponse session;
      grpc::ClientContext octx;
      if (!stub->OpenSession(&octx, open, &session).ok()) std::abort();
      const double x0 = 20 + 22.0 * (k % 16), y0 = 40 + 60.0 * (k / 16);
      for (uint64_t n = 0; !stop.load(); ++n) {
        grpc::ClientContext ctx;
        testing::SetDeadline(&ctx, 60);
        v1::StepWheelsResponse resp;
        const Clock::time_point t0 = Clock::now();
        const grpc::Status s = stub->StepWheels(&ctx, VehicleStep(session.session(), x0, y0, n), &resp);
        const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        std::lock_guard<std::mutex> lock(shared.mu);
        if (!s.ok()) {
          ++shared.step_errors[int(s.error_code())];
          continue;
        }
        shared.step_numbers.push_back(resp.step());
        shared.steps.emplace_back(since(), ms);
      }
    });
  }
  for (int q = 0; q < o.query_clients; ++q) {
    threads.emplace_back([&, q] {
      auto stub = testing::Connect(server.address());
      std::mt19937 rng(uint32_t(q + 1));
      std::uniform_int_distribution<int> vehicle(0, std::max(0, o.simulators - 1));
      for (int n = 0; !stop.load(); ++n) {
        std::this_thread::sleep_for(std::chrono::milliseconds(50));
        const int k = vehicle(rng);
        const double x0 = 20 + 22.0 * (k % 16), y0 = 40 + 60.0 * (k / 16);
        const Clock::time_point t0 = Clock::now();
        grpc::Status s;
        if (n % 10 == 9) {
          s = testing::ReadRegion(stub.get(), x0 - 1, y0 - 1.5, x0 + kLap + 2.5, y0 + 1.5).status;
        } else {
          s = testing::QuerySurface(stub.get(), x0, y0 - 1, x0 + kLap, y0 + 1, 0.1).status;  // 31 x 21 points
        }
        const double ms = std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
        std::lock_guard<std::mutex> lock(shared.mu);
        if (s.ok()) shared.query_ms.push_back(ms);
        else ++shared.query_errors[int(s.error_code())];
      }
    });
  }
  // The server's memory and the throughput, every sample_every seconds.
  std::printf("| t (s) | server RSS (MiB) | steps/s in the interval | step p99 in the interval (ms) |\n|---|---|---|---|\n");
  std::vector<std::pair<double, double>> rss;
  size_t seen = 0;
  for (double t = o.sample_every; t <= o.seconds + 1e-9; t += o.sample_every) {
    std::this_thread::sleep_until(start + std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(t)));
    rss.emplace_back(t, RssMiB(server.pid()));
    std::vector<double> interval;
    {
      std::lock_guard<std::mutex> lock(shared.mu);
      for (; seen < shared.steps.size(); ++seen) interval.push_back(shared.steps[seen].second);
    }
    const size_t n = interval.size();
    std::printf("| %.0f | %.1f | %.1f | %.1f |\n", t, rss.back().second, double(n) / o.sample_every,
                Percentile(interval, 0.99));
    std::fflush(stdout);
  }
  stop = true;
  for (std::thread& t : threads) t.join();
  const double elapsed = since();
  const grpc::Status final_stats = testing::GetStats(control.get(), &stats);
  if (!final_stats.ok()) std::printf("GetStats: %s\n", final_stats.error_message().c_str());

  std::lock_guard<std::mutex> lock(shared.mu);
  std::vector<double> step_ms;
  for (const auto& [t, ms] : shared.steps) step_ms.push_back(ms);
  const size_t answered = step_ms.size();
  std::printf("\n| what | value |\n|---|---|\n");
  std::printf("| simulators, query clients | %d x 4 wheels (passenger-car), %d |\n", o.simulators, o.query_clients);
  std::printf("| seconds | %.1f |\n", elapsed);
  std::printf("| steps answered | %zu (%.1f steps/s, %.2f per simulator) |\n", answered, double(answered) / elapsed,
              double(answered) / elapsed / o.simulators);
  std::printf("| step latency p50 / p99 / p99.9 | %.1f / %.1f / %.1f ms |\n", Percentile(step_ms, 0.5),
              Percentile(step_ms, 0.99), Percentile(step_ms, 0.999));
  std::vector<double> query_ms = shared.query_ms;
  std::printf("| queries answered (Query 651 points, every 10th a ReadRegion) | %zu |\n", query_ms.size());
  std::printf("| query latency p50 / p99 / p99.9 | %.1f / %.1f / %.1f ms |\n", Percentile(query_ms, 0.5),
              Percentile(query_ms, 0.99), Percentile(query_ms, 0.999));
  int errors = 0;
  for (const auto& [code, n] : shared.step_errors) {
    std::printf("| failed steps, code %d | %d |\n", code, n);
    errors += n;
  }
  for (const auto& [code, n] : shared.query_errors) {
    std::printf("| failed queries, code %d | %d |\n", code, n);
    errors += n;
  }
  // Every step once: the numbers of the responses are first_step, first_step + 1, ...
  std::vector<uint64_t> numbers = shared.step_numbers;
  std::sort(numbers.begin(), numbers.end());
  const bool unique = std::adjacent_find(numbers.begin(), numbers.end()) == numbers.end();
  const bool contiguous = numbers.empty() || (numbers.front() == first_step && numbers.back() - numbers.front() + 1 == numbers.size());
  const bool all_counted = numbers.empty() || numbers.back() == stats.steps();
  std::printf("| step numbers | %llu to %llu: %s, %s; the server counts %llu |\n",
              static_cast<unsigned long long>(numbers.empty() ? 0 : numbers.front()),
              static_cast<unsigned long long>(numbers.empty() ? 0 : numbers.back()),
              unique ? "each once" : "SOME TWICE", contiguous ? "none missing" : "SOME MISSING",
              static_cast<unsigned long long>(stats.steps()));
  std::printf("| checkpoints, durable step at the end | %llu, %llu |\n", static_cast<unsigned long long>(stats.checkpoints()),
              static_cast<unsigned long long>(stats.durable_step()));
  // Levelled off: the RSS of the last third against that of the middle third.
  const size_t third = rss.size() / 3;
  const double middle = third > 0 ? rss[2 * third - 1].second : 0, last = rss.empty() ? 0 : rss.back().second;
  const double peak = rss.empty() ? 0 : std::max_element(rss.begin(), rss.end(), [](auto& a, auto& b) {
    return a.second < b.second;
  })->second;
  const bool level = third > 0 && last <= middle * 1.05 + 8;
  std::printf("| server RSS | %.1f MiB at %.0f s, %.1f MiB at the end, peak %.1f MiB: %s |\n", middle,
              third > 0 ? rss[2 * third - 1].first : 0.0, last, peak,
              level ? "levelled off (the last third grew under 5 % + 8 MiB)" : "STILL GROWING");
  const int status = server.Stop(SIGTERM);
  std::printf("| server stop (SIGTERM) | exit status %d |\n", status);
  return (unique && contiguous && all_counted && level && errors == 0 && status == 0) ? 0 : 1;
}

}  // namespace
}  // namespace vtim

int main(int argc, char** argv) {
  vtim::Options o;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string a = argv[i], v = argv[i + 1];
    if (a == "--seconds") o.seconds = std::atof(v.c_str());
    else if (a == "--simulators") o.simulators = std::atoi(v.c_str());
    else if (a == "--query-clients") o.query_clients = std::atoi(v.c_str());
    else if (a == "--sample-every") o.sample_every = std::atof(v.c_str());
    else if (a == "--server-bin") o.server_bin = v;
    else if (a == "--db") o.db = v;
    else {
      std::fprintf(stderr, "soak_bench: unknown argument %s\n", a.c_str());
      return 2;
    }
  }
  if (!(o.seconds > 0) || o.simulators < 1 || o.simulators > 64 || !(o.sample_every > 0)) {
    std::fprintf(stderr, "soak_bench: --seconds and --sample-every > 0, --simulators in [1, 64]\n");
    return 2;
  }
  return vtim::Run(o);
}
