// Soil mechanics on the CPU: node updates per second (compaction, Eqs. 6-11) and
// stress pairs per second (direct summation of Eqs. 5 and 12), for a region like one
// wheel of the paper: soil columns every 5.08 mm (0.2 in), 24 layers to 0.61 m, under
// a 36 in x 12 in tire's contact loads. Results and floors in docs/PERFORMANCE.md.
#include <benchmark/benchmark.h>

#include <array>
#include <cmath>
#include <thread>

#include "vtim/mechanics/compaction.h"
#include "vtim/mechanics/soil_step.h"
#include "vtim/mechanics/stress_batch.h"

namespace vtim {
namespace {

constexpr float kGrid = 0.00508f;  // 0.2 in
constexpr int kLayers = 24;
constexpr float kLayer = 0.0254f;  // 1 in

struct WheelRegion {
  int nx, ny;
  std::vector<float> thickness = std::vector<float>(kLayers, kLayer);
  std::vector<SoilNode> nodes;
  std::vector<SoilColumn> columns;
  std::vector<uint8_t> classes;
  std::array<SoilConstants, kUscsCount> constants{};
  SoilRegionView view;
  // A region of side_x x side_y metres centred on the wheel.
  WheelRegion(float side_x, float side_y) : nx(int(side_x / kGrid)), ny(int(side_y / kGrid)) {
    nodes.assign(size_t(nx) * ny * kLayers, RestingNode(1250));
    columns.assign(size_t(nx) * ny, SoilColumn());
    classes.assign(size_t(nx) * ny, uint8_t(Uscs::kCL));
    for (int c = 0; c < kUscsCount; ++c) constants[size_t(c)] = MakeSoilConstants(DefaultSoilParameters(Uscs(c)));
    view = SoilRegionView{nx, ny, kLayers, kGrid, -0.5f * side_x, -0.5f * side_y, thickness.data(), nodes.data(),
                          columns.data(), classes.data(), constants.data()};
  }
};

// Contact loads of the paper's tire pressed 1 in into the ground: one per 0.2 in tire
// element over the contact patch (0.30 m x 0.30 m), paraboloid pressure of 150 kPa peak;
// `stride` keeps every stride-th element in each direction (same total force).
std::vector<SurfaceLoad> TireLoads(int stride) {
  std::vector<SurfaceLoad> loads;
  const float a = 0.1524f, b = 0.1524f, step = kGrid * float(stride);
  for (float y = -b + 0.5f * step; y < b; y += step) {
    for (float x = -a + 0.5f * step; x < a; x += step) {
      const float p = 150e3f * std::max(0.0f, 1.0f - (x * x) / (a * a));
      SurfaceLoad L;
      L.x = x;
      L.y = y;
      L.area = step * step;
      L.fz = p * L.area;
      L.fx = 0.1f * L.fz;  // a tractive part, for the Cerruti term
      loads.push_back(L);
    }
  }
  return loads;
}

// Full steps (stress + compaction + shear) on the wheel's region: 0.6 m x 0.6 m of
// columns (118 x 118 x 24 = 334,176 nodes) under a thinned tire (state.range(0) = stride).
void BM_SoilStepDirectSum(benchmark::State& state) {
  WheelRegion region(0.6f, 0.6f);
  const std::vector<SurfaceLoad> loads = TireLoads(int(state.range(0)));
  SoilStepOptions options;
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  int64_t pairs = 0;
  for (auto _ : state) {
    StepSoilRegion(region.view, loads, 1e-3f, options, &scratch, &per_load, &totals);
    pairs += totals.stress_pairs;
  }
  state.counters["loads"] = double(loads.size());
  state.counters["nodes"] = double(region.view.node_count());
  state.counters["pairs_per_s"] = benchmark::Counter(double(pairs), benchmark::Counter::kIsRate);
  state.counters["nodes_per_s"] =
      benchmark::Counter(double(region.view.node_count()) * double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SoilStepDirectSum)->Arg(8)->Arg(4)->Unit(benchmark::kMillisecond)->UseRealTime();

// The same region under the whole tire (3,600 loads at 0.2 in) with loads clustered by
// depth (SoilStepOptions::cluster_ratio = state.range(0) / 100), against the direct sum.
void BM_SoilStepClustered(benchmark::State& state) {
  const std::vector<SurfaceLoad> loads = TireLoads(1);
  SoilStepOptions options;
  options.cluster_ratio = float(state.range(0)) / 100.0f;
  options.keep_stress = true;
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  int64_t pairs = 0;
  for (auto _ : state) {
    state.PauseTiming();
    WheelRegion region(0.6f, 0.6f);
    state.ResumeTiming();
    StepSoilRegion(region.view, loads, 1e-3f, options, &scratch, &per_load, &totals);
    pairs += totals.stress_pairs;
  }
  state.counters["loads"] = double(loads.size());
  state.counters["pairs_per_step"] = double(totals.stress_pairs);
  state.counters["pairs_per_s"] = benchmark::Counter(double(pairs), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_SoilStepClustered)->Arg(25)->Arg(50)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(2);

// The per-node compaction alone, on all hardware threads (state.range(0) nodes).
void BM_NodeUpdates(benchmark::State& state) {
  const size_t n = size_t(state.range(0));
  const SoilConstants s = MakeSoilConstants(DefaultSoilParameters(Uscs::kCL));
  std::vector<SoilNode> nodes(n, RestingNode(1250));
  std::vector<float> sigma(n);
  for (size_t i = 0; i < n; ++i) sigma[i] = 50e3f + 150e3f * float(i % 97) / 97.0f;
  const int threads = int(std::max(1u, std::thread::hardware_concurrency()));
  for (auto _ : state) {
    std::vector<std::thread> pool;
    for (int t = 0; t < threads; ++t) {
      pool.emplace_back([&, t] {
        for (size_t i = size_t(t); i < n; i += size_t(threads)) {
          benchmark::DoNotOptimize(UpdateSoilNode(s, kLayer, kGrid * kGrid, sigma[i], 1e-3f, &nodes[i]));
        }
      });
    }
    for (auto& th : pool) th.join();
  }
  state.counters["nodes_per_s"] = benchmark::Counter(double(n) * double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_NodeUpdates)->Arg(334176)->Unit(benchmark::kMillisecond)->UseRealTime();

// The soil step's innermost loop alone (PatchLoadStresses): a patch of 8 x 8 nodes of
// the demo's top layer (10 cm columns, 2.5 cm deep) under the paper wheel's 3,600
// loads, every one a far pair. items/s are pairs.
void BM_PatchLoadStresses(benchmark::State& state) {
  const std::vector<SurfaceLoad> loads = TireLoads(1);
  std::vector<int32_t> used(loads.size());
  for (size_t i = 0; i < used.size(); ++i) used[i] = int32_t(i);
  StressBatch b;
  b.Assign(loads.data(), used.data(), used.size());
  const size_t M = 64;
  std::vector<float> cx(M), cy(M), z(M, 0.025f), v(M), part(M * used.size()), sigma(M);
  for (size_t m = 0; m < M; ++m) {
    cx[m] = 0.1f * float(m % 8) - 0.35f;
    cy[m] = 0.1f * float(m / 8) - 0.35f;
    v[m] = 4.0f + 0.01f * float(m);
  }
  for (auto _ : state) {
    PatchLoadStresses(b, loads.data(), M, cx.data(), cy.data(), z.data(), v.data(), part.data(), sigma.data());
    benchmark::DoNotOptimize(sigma.data());
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(M * used.size()));
}
BENCHMARK(BM_PatchLoadStresses);

// One stress pair: Frohlich with a density-dependent v plus Cerruti (far field).
void BM_StressPair(benchmark::State& state) {
  SurfaceLoad L;
  L.fz = 100;
  L.fx = 10;
  L.area = kGrid * kGrid;
  float x = 0.05f, acc = 0;
  for (auto _ : state) {
    acc += LoadStress(L, 4.7f, x, 0.03f, 0.2f);
    x += 1e-7f;
    benchmark::DoNotOptimize(acc);
  }
  state.SetItemsProcessed(int64_t(state.iterations()));
}
BENCHMARK(BM_StressPair);

}  // namespace
}  // namespace vtim

BENCHMARK_MAIN();
