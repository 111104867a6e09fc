// The GPU's vertical soil step against the CPU reference (StepSoilRegion) on random
// regions, loads and soil states: stress, densities and per-load energy agree within
// float tolerance after one step and stay close over many. Skips without a device.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <random>

#include "soil_step_cuda.h"

namespace vtim {
namespace {

struct RandomRegion {
  int nx, ny, layers;
  std::vector<float> thickness;
  std::vector<SoilNode> nodes;
  std::vector<SoilColumn> columns;
  std::vector<uint8_t> classes;
  std::array<SoilConstants, kUscsCount> constants{};
  SoilRegionView view;
  RandomRegion(int nx_, int ny_, int layers_, unsigned seed) : nx(nx_), ny(ny_), layers(layers_) {
    std::mt19937 rng(seed);
    for (int c = 0; c < kUscsCount; ++c) constants[size_t(c)] = MakeSoilConstants(DefaultSoilParameters(Uscs(c)));
    thickness.resize(size_t(layers));
    for (float& t : thickness) t = 0.02f + 0.04f * float(rng() % 100) / 100.0f;
    classes.resize(size_t(nx) * ny);
    columns.resize(classes.size());
    nodes.resize(classes.size() * size_t(layers));
    const Uscs pick[] = {Uscs::kCL, Uscs::kSM, Uscs::kCH, Uscs::kSP};
    for (size_t c = 0; c < classes.size(); ++c) {
      classes[c] = uint8_t(pick[rng() % 4]);
      const SoilConstants& s = constants[classes[c]];
      for (int k = 0; k < layers; ++k) {
        const float rho = s.min_density + (s.max_density - s.min_density) * (0.1f + 0.5f * float(rng() % 1000) / 1000.0f);
        nodes[c * size_t(layers) + size_t(k)] = RestingNode(rho);
      }
    }
    view = SoilRegionView{nx, ny, layers, 0.05f, 0.0f, 0.0f, thickness.data(), nodes.data(), columns.data(),
                          classes.data(), constants.data()};
  }
};

std::vector<SurfaceLoad> RandomLoads(int n, float extent, unsigned seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> u(0.2f * extent, 0.8f * extent), f(100, 2000), t(-200, 200);
  std::vector<SurfaceLoad> loads(static_cast<size_t>(n));
  for (SurfaceLoad& L : loads) {
    L.x = u(rng);
    L.y = u(rng);
    L.fz = f(rng);
    L.fx = t(rng);
    L.fy = t(rng);
    L.area = 0.0025f;
  }
  return loads;
}

// A tire-like contact: 60 x 60 loads at 5 mm, a parabolic pressure across, some 200
// clusters a top-layer node of a 2 cm grid.
std::vector<SurfaceLoad> TireLikeLoads() {
  std::vector<SurfaceLoad> loads;
  for (int j = 0; j < 60; ++j) {
    for (int i = 0; i < 60; ++i) {
      SurfaceLoad L;
      L.x = 0.25f + 0.005f * i;
      L.y = 0.25f + 0.005f * j;
      L.area = 0.005f * 0.005f;
      const float u = (i - 29.5f) / 30.0f;
      L.fz = 150e3f * std::max(0.0f, 1.0f - u * u) * L.area;
      L.fx = 0.1f * L.fz;
      loads.push_back(L);
    }
  }
  return loads;
}

class GpuSoilStep : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string name;
    if (!CudaDeviceAvailable(&name)) GTEST_SKIP() << "no CUDA device here: the GPU tests run on the device machine";
    std::printf("device: %s\n", name.c_str());
  }
};

TEST_F(GpuSoilStep, OneStepMatchesTheCpuReference) {
  RandomRegion cpu(40, 36, 12, 1), gpu(40, 36, 12, 1);
  const std::vector<SurfaceLoad> loads = RandomLoads(300, 2.0f, 2);
  SoilStepOptions options;
  options.keep_stress = true;
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  ASSERT_TRUE(StepSoilRegion(cpu.view, loads, 0.02f, options, &scratch, &per_load, &totals).ok());
  std::vector<float> stress;
  std::vector<double> energy;
  CudaStepTiming timing;
  ASSERT_TRUE(StepSoilRegionVerticalCuda(gpu.view, loads, 0.02f, &stress, &energy, &timing).ok());
  const float peak = *std::max_element(scratch.stress.begin(), scratch.stress.end());
  ASSERT_GT(peak, 1e4f);
  float worst_stress = 0, worst_density = 0;
  for (size_t n = 0; n < stress.size(); ++n) {
    worst_stress = std::max(worst_stress, std::fabs(stress[n] - scratch.stress[n]));
    worst_density = std::max(worst_density, std::fabs(gpu.nodes[n].density - cpu.nodes[n].density));
    ASSERT_EQ(gpu.nodes[n].phase, cpu.nodes[n].phase) << "node " << n;
  }
  EXPECT_LT(worst_stress, 1e-4f * peak) << "stress differs by " << worst_stress << " Pa of a peak " << peak;
  EXPECT_LT(worst_density, 1e-3f);
  double cpu_total = 0, gpu_total = 0;
  for (size_t i = 0; i < loads.size(); ++i) {
    cpu_total += per_load[i].vertical_energy;
    gpu_total += energy[i];
    EXPECT_NEAR(energy[i], per_load[i].vertical_energy, 1e-3 * std::max(1e-9, double(per_load[i].vertical_energy)) + 1e-9)
        << "load " << i;
  }
  EXPECT_GT(cpu_total, 0.0);
  EXPECT_NEAR(gpu_total, cpu_total, 1e-4 * cpu_total);
  std::printf("one step: %zu nodes x %zu loads, kernel %.3f ms, with copies %.3f ms; max stress error %.3g Pa of %.3g\n",
              stress.size(), loads.size(), timing.kernel_ms, timing.total_ms, worst_stress, peak);
}

TEST_F(GpuSoilStep, ClusteredSumsMatchTheCpuAndStayWithinOnePercentOfTheDirectSum) {
  // A tire-like contact: 60 x 60 loads at 5 mm over a 40 x 40 region of 2 cm columns.
  const std::vector<SurfaceLoad> loads = TireLikeLoads();
  RandomRegion direct(40, 40, 12, 5), cpu(40, 40, 12, 5), gpu(40, 40, 12, 5), walk(40, 40, 12, 5);
  for (RandomRegion* r : {&direct, &cpu, &gpu, &walk}) {
    r->thickness.assign(12, 0.05f);
    r->view.spacing = 0.02f;
  }
  SoilStepOptions exact, clustered;
  exact.keep_stress = clustered.keep_stress = true;
  clustered.cluster_ratio = 0.25f;
  SoilStepScratch s0, s1;
  std::vector<LoadResponse> r0, r1;
  StepTotals t0, t1;
  ASSERT_TRUE(StepSoilRegion(direct.view, loads, 0.01f, exact, &s0, &r0, &t0).ok());
  ASSERT_TRUE(StepSoilRegion(cpu.view, loads, 0.01f, clustered, &s1, &r1, &t1).ok());
  std::vector<float> stress;
  std::vector<double> energy;
  CudaStepTiming timing;
  ASSERT_TRUE(StepSoilRegionVerticalCuda(gpu.view, loads, 0.01f, &stress, &energy, &timing, nullptr, nullptr, 0.25f).ok());
  const float peak = *std::max_element(s0.stress.begin(), s0.stress.end());
  float vs_cpu = 0, vs_direct = 0;
  for (size_t n = 0; n < stress.size(); ++n) {
    vs_cpu = std::max(vs_cpu, std::fabs(stress[n] - s1.stress[n]));
    vs_direct = std::max(vs_direct, std::fabs(stress[n] - s0.stress[n]));
  }
  EXPECT_LT(vs_cpu, 1e-4f * peak) << "the same clusters on both";
  EXPECT_EQ(timing.pairs, t1.stress_pairs) << "the same pairs on both";
  EXPECT_LT(vs_direct, 0.01f * peak) << "within 1 % of the direct sum's peak";
  double e_cpu = 0, e_gpu = 0;
  for (size_t i = 0; i < loads.size(); ++i) {
    e_cpu += r1[i].vertical_energy;
    e_gpu += energy[i];
  }
  EXPECT_NEAR(e_gpu, e_cpu, 1e-4 * e_cpu);
  std::printf("clustered r = 0.25: stress vs CPU clusters %.3g Pa, vs direct sum %.3g%% of the peak; kernel %.3f ms\n",
              vs_cpu, 100.0 * vs_direct / peak, timing.kernel_ms);
  // The tree walk chooses the same clusters (it sums them in another order).
  std::vector<float> walked;
  std::vector<double> walked_energy;
  CudaStepTiming walk_timing;
  ASSERT_TRUE(StepSoilRegionVerticalCuda(walk.view, loads, 0.01f, &walked, &walked_energy, &walk_timing, nullptr,
                                         nullptr, 0.25f, true).ok());
  float walk_vs_cpu = 0;
  for (size_t n = 0; n < walked.size(); ++n) walk_vs_cpu = std::max(walk_vs_cpu, std::fabs(walked[n] - s1.stress[n]));
  EXPECT_LT(walk_vs_cpu, 1e-4f * peak) << "the walk's clusters are the scan's";
  EXPECT_EQ(walk_timing.pairs, t1.stress_pairs);
  double e_walk = 0;
  for (double e : walked_energy) e_walk += e;
  EXPECT_NEAR(e_walk, e_cpu, 1e-4 * e_cpu);
  for (size_t n = 0; n < walk.nodes.size(); ++n) {
    ASSERT_NEAR(walk.nodes[n].density, cpu.nodes[n].density, 1e-2f) << "node " << n;
  }
  std::printf("tree walk r = 0.25: stress vs CPU clusters %.3g Pa; kernel %.3f ms (scan %.3f ms)\n", walk_vs_cpu,
              walk_timing.kernel_ms, timing.kernel_ms);
  // Every block testing every cluster (no ranges per patch): the same clusters in the
  // same order, so the same stresses to the bit.
  RandomRegion every(40, 40, 12, 5);
  every.thickness.assign(12, 0.05f);
  every.view.spacing = 0.02f;
  std::vector<float> scanned;
  std::vector<double> scanned_energy;
  CudaStepTiming scan_timing;
  ASSERT_TRUE(StepSoilRegionVerticalCuda(every.view, loads, 0.01f, &scanned, &scanned_energy, &scan_timing, nullptr,
                                         nullptr, 0.25f, false, false).ok());
  EXPECT_EQ(scan_timing.pairs, t1.stress_pairs);
  ASSERT_EQ(scanned.size(), stress.size());
  size_t differ = 0;
  for (size_t n = 0; n < scanned.size(); ++n) differ += scanned[n] != stress[n];
  EXPECT_EQ(differ, 0u) << "of " << scanned.size() << " nodes";
  std::printf("clusters of each patch and their layers: the scan's stresses to the bit; kernel %.3f ms (testing every "
              "cluster %.3f ms)\n", timing.kernel_ms, scan_timing.kernel_ms);
}

TEST_F(GpuSoilStep, ThreadsANodeChangeOnlyTheOrderOfTheSums) {
  // The tire-like contact of the clustered test: some 200 clusters a top-layer node,
  // split among 1, 2, 4 or 8 threads a node.
  const std::vector<SurfaceLoad> loads = TireLikeLoads();
  struct Run {
    int slices;
    std::vector<float> stress;
    std::vector<double> energy;
    std::vector<SoilNode> nodes;
    int64_t pairs = 0;
  };
  std::vector<Run> runs = {{1, {}, {}, {}}, {2, {}, {}, {}}, {4, {}, {}, {}}, {8, {}, {}, {}}, {4, {}, {}, {}}};
  for (Run& run : runs) {
    RandomRegion region(40, 40, 12, 5);
    region.thickness.assign(12, 0.05f);
    region.view.spacing = 0.02f;
    StressSlicesForTests(run.slices);
    CudaStepTiming timing;
    ASSERT_TRUE(StepSoilRegionVerticalCuda(region.view, loads, 0.01f, &run.stress, &run.energy, &timing, nullptr,
                                           nullptr, 0.25f).ok());
    run.nodes = region.nodes;
    run.pairs = timing.pairs;
  }
  StressSlicesForTests(0);
  const Run& one = runs[0];
  const float peak = *std::max_element(one.stress.begin(), one.stress.end());
  double e_one = 0;
  for (double e : one.energy) e_one += e;
  ASSERT_GT(e_one, 0.0);
  for (const Run& run : runs) {
    SCOPED_TRACE(testing::Message() << run.slices << " threads a node");
    EXPECT_EQ(run.pairs, one.pairs);
    float worst = 0;
    for (size_t n = 0; n < one.stress.size(); ++n) worst = std::max(worst, std::fabs(run.stress[n] - one.stress[n]));
    EXPECT_LT(worst, 1e-5f * peak) << "only the order of the sums differs";
    double e = 0;
    for (double x : run.energy) e += x;
    EXPECT_NEAR(e, e_one, 1e-5 * e_one);
  }
  // The same threads a node twice: the same sums in the same order, the same nodes
  // to the bit (the energy's shares are summed by atomics, in any order).
  const Run &a = runs[2], &b = runs[4];
  size_t differ = 0;
  for (size_t n = 0; n < a.stress.size(); ++n) {
    differ += a.stress[n] != b.stress[n] || a.nodes[n].density != b.nodes[n].density;
  }
  EXPECT_EQ(differ, 0u);
  for (size_t i = 0; i < a.energy.size(); ++i) {
    ASSERT_NEAR(b.energy[i], a.energy[i], 1e-9 * std::max(1e-12, std::fabs(a.energy[i]))) << "load " << i;
  }
}

TEST_F(GpuSoilStep, ManyStepsStayCloseToTheCpu) {
  RandomRegion cpu(24, 24, 10, 3), gpu(24, 24, 10, 3);
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  std::vector<float> stress;
  std::vector<double> energy;
  float worst = 0;
  for (int step = 0; step < 60; ++step) {
    // Load for 20 steps, release for 10, twice: compression and rebound branches.
    std::vector<SurfaceLoad> loads = RandomLoads(64, 1.2f, 10 + unsigned(step % 3));
    if ((step / 10) % 3 == 2) loads.clear();
    ASSERT_TRUE(StepSoilRegion(cpu.view, loads, 0.01f, {}, &scratch, &per_load, &totals).ok());
    ASSERT_TRUE(StepSoilRegionVerticalCuda(gpu.view, loads, 0.01f, &stress, &energy, nullptr).ok());
    float step_worst = 0;
    for (size_t n = 0; n < cpu.nodes.size(); ++n) {
      step_worst = std::max(step_worst, std::fabs(gpu.nodes[n].density - cpu.nodes[n].density));
    }
    worst = std::max(worst, step_worst);
  }
  EXPECT_LT(worst, 5e-3f) << "densities drifted apart by " << worst << " kg/m^3";
  double e_cpu = 0, e_gpu = 0;
  for (size_t n = 0; n < cpu.nodes.size(); ++n) {
    e_cpu += cpu.nodes[n].energy;
    e_gpu += gpu.nodes[n].energy;
  }
  EXPECT_GT(e_cpu, 0.0);
  EXPECT_NEAR(e_gpu, e_cpu, 1e-3 * e_cpu);
  std::printf("60 steps: worst density difference %.3g kg/m^3, energy %.6g J (cpu) vs %.6g J (gpu)\n", worst, e_cpu,
              e_gpu);
}

}  // namespace
}  // namespace vtim
