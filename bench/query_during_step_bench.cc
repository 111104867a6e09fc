// Queries while a long step runs: 1e5-point Queries sent back to back on one thread
// while another applies one long ApplyLoads (a 2.5 m square of loads, the exact
// direct sum), on each backend this build and machine have. Prints each query's
// latency during the step (p50, p99, max) against the same queries with no step
// running, and the step's own time. The target (issue 13): a 1e5-point Query during
// a long step answers within 5 ms; a query never waits for the step.
//   query_during_step_bench [--points N] [--side N] [--backend cpu|cuda|all]
#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <random>
#include <string>
#include <thread>

#include "support/synthetic.h"
#include "vtim/cache/engine.h"
#include "vtim/cache/memory_tile_source.h"

namespace {

using namespace vtim;
using Clock = std::chrono::steady_clock;

double Ms(Clock::duration d) { return std::chrono::duration<double, std::milli>(d).count(); }

double Percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::min(v.size() - 1, size_t(p * double(v.size() - 1) + 0.5))];
}

int Run(Backend backend, const char* name, size_t points, int side) {
  MemoryTileSource source;
  TerrainInfo info = testing::MakeInfo("bench", 401, 401, 0.5, 64);  // 200 m x 200 m
  info.soil_grid_spacing = 0.05;
  info.soil_columns_per_tile = 64;
  info.layer_thickness.assign(12, 0.05);
  TerrainRasters r = testing::MakeRasters(info.grid, [](double x, double y) { return 0.3 * std::sin(0.05 * x) * std::cos(0.04 * y); });
  for (auto& c : r.uscs) c = uint8_t(Uscs::kCL);
  for (auto& v : r.rci) v = 40.0f;
  const uint32_t terrain = source.AddTerrain(info, r);
  EngineOptions o;
  o.cluster_ratio = 0;  // the direct sum: a long step
  StatusOr<std::unique_ptr<Engine>> made = MakeEngine(backend, &source, o);
  if (!made.ok()) {
    std::printf("%s: not run (%s)\n", name, made.status().ToString().c_str());
    return 0;
  }
  Engine& engine = **made;
  // The loads: side x side at 5 cm around (100, 100), 200 kPa.
  std::vector<SurfaceLoad> loads;
  for (int j = 0; j < side; ++j) {
    for (int i = 0; i < side; ++i) {
      SurfaceLoad L;
      L.x = float(100 - 0.025 * side + 0.05 * i);
      L.y = float(100 - 0.025 * side + 0.05 * j);
      L.area = 0.0025f;
      L.fz = 200e3f * L.area;
      loads.push_back(L);
    }
  }
  ApplyResult applied;
  if (!engine.ApplyLoads(terrain, loads, 0.01f, &applied).ok()) return 1;  // the soil tiles exist from here on
  // Query points: half over the loaded square (the soil is sampled), half anywhere.
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> near(100 - 0.03 * side, 100 + 0.03 * side), any(0, 200);
  std::vector<double> x(points), y(points);
  for (size_t i = 0; i < points; ++i) {
    const bool n = i % 2 == 0;
    x[i] = info.grid.origin_x + (n ? near(rng) : any(rng));
    y[i] = info.grid.origin_y + (n ? near(rng) : any(rng));
  }
  const QueryBatch batch{terrain, x.data(), y.data(), points, kQueryAll};
  auto query = [&](double* ms) {
    QueryResult q;
    const Clock::time_point t0 = Clock::now();
    const Status s = engine.Query(batch, &q);
    *ms = Ms(Clock::now() - t0);
    return s.ok();
  };
  std::vector<double> idle;
  for (int k = 0; k < 20; ++k) {
    double ms = 0;
    if (!query(&ms)) return 1;
    if (k >= 3) idle.push_back(ms);
  }
  std::atomic<bool> done{false};
  double step_ms = 0;
  Status stepped;
  std::thread step([&] {
    const Clock::time_point t0 = Clock::now();
    stepped = engine.ApplyLoads(terrain, loads, 0.01f, &applied);
    step_ms = Ms(Clock::now() - t0);
    done = true;
  });
  std::vector<double> during;
  while (!done) {
    double ms = 0;
    if (!query(&ms)) return 1;
    if (!done) during.push_back(ms);
  }
  step.join();
  if (!stepped.ok()) {
    std::printf("%s: the step failed: %s\n", name, stepped.ToString().c_str());
    return 1;
  }
  std::printf("%s (%s): step of %zu loads %.1f ms (%.3g pairs); %zu-point queries: idle p50 %.2f ms, p99 %.2f ms; "
              "during the step %zu answered, p50 %.2f ms, p99 %.2f ms, max %.2f ms (target 5 ms)\n",
              name, engine.backend_name().c_str(), loads.size(), step_ms, double(applied.totals.stress_pairs), points,
              Percentile(idle, 0.5), Percentile(idle, 0.99), during.size(), Percentile(during, 0.5),
              Percentile(during, 0.99), during.empty() ? 0.0 : *std::max_element(during.begin(), during.end()));
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  size_t points = 100000;
  int side = 50;
  std::string which = "all";
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--points")) points = size_t(std::atol(argv[i + 1]));
    else if (!std::strcmp(argv[i], "--side")) side = std::atoi(argv[i + 1]);
    else if (!std::strcmp(argv[i], "--backend")) which = argv[i + 1];
    else {
      std::fprintf(stderr, "usage: query_during_step_bench [--points N] [--side N] [--backend cpu|cuda|all]\n");
      return 2;
    }
  }
  int rc = 0;
  if (which == "all" || which == "cpu") rc |= Run(Backend::kCpu, "cpu", points, side);
  if (which == "all" || which == "cuda") rc |= Run(Backend::kCuda, "cuda", points, side);
  return rc;
}
