// The CUDA engine against the CPU engine: the same loads and wheels on the same
// terrain give the same ruts and spindle forces within float tolerance, after one
// step and after many. Skips without a device.
#include <gtest/gtest.h>

#include <cmath>

#include "vtim/cache/terrain_engine.h"
#include "support/synthetic.h"
#include "vtim/cache/memory_tile_source.h"

namespace vtim {
namespace {

double Hills(double x, double y) { return 0.3 * std::sin(0.2 * x) * std::cos(0.15 * y); }

// The tests' terrain (40 m of hills, soil of 5 cm x 12 layers, tiles of 32 columns)
// into a source; its id.
uint32_t AddHills(MemoryTileSource* source, TerrainInfo* out = nullptr) {
  TerrainInfo info = testing::MakeInfo("hills", 81, 81, 0.5, 16);
  info.soil_grid_spacing = 0.05;
  info.soil_columns_per_tile = 32;
  info.layer_thickness.assign(12, 0.05);
  TerrainRasters r = testing::MakeRasters(info.grid, Hills);
  for (size_t c = 0; c < r.uscs.size(); ++c) r.uscs[c] = uint8_t(c % 3 == 0 ? Uscs::kSM : Uscs::kCL);
  for (auto& v : r.rci) v = 45.0f;
  if (out) *out = info;
  return source->AddTerrain(info, r);
}

// A soft paper-size tire on a coarse grid (12 x 72 elements).
TireParameters SmallTire() {
  TireParameters tire = PaperTire();
  tire.rings = 12;
  tire.elements = 72;
  tire.radial_stiffness = 5000;
  return tire;
}

// The wheel at x along y = 20 m, pressed 3 cm into the hills, rolling at `speed`.
WheelInput WheelAt(const TireParameters& tire, double x, float speed, std::vector<TireElementState>* elements) {
  WheelInput w;
  w.tire = &tire;
  w.elements = elements;
  w.state.center[0] = x;
  w.state.center[1] = 20;
  w.state.center[2] = Hills(x, 20) + tire.radius - 0.03;
  w.state.velocity[0] = speed;
  w.state.angular_velocity[1] = speed / 0.43f;
  return w;
}

class CudaEngineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string name;
    if (!CudaBackendAvailable(&name)) GTEST_SKIP() << "no CUDA device here: the GPU tests run on the device machine";
    TerrainInfo info;
    cpu_source_terrain_ = AddHills(&cpu_source_, &info);
    gpu_source_terrain_ = AddHills(&gpu_source_);
    origin_x_ = info.grid.origin_x;
    origin_y_ = info.grid.origin_y;
    cpu_ = std::make_unique<TerrainEngine>(&cpu_source_, EngineOptions{});
    auto gpu = MakeEngine(Backend::kCuda, &gpu_source_, EngineOptions{});
    ASSERT_TRUE(gpu.ok()) << gpu.status().ToString();
    gpu_ = std::move(gpu).value();
    EXPECT_EQ(gpu_->backend_name(), "cuda");
  }
  std::vector<float> Changes(Engine* e, uint32_t terrain) {
    std::vector<double> x, y;
    for (double px = 18; px <= 22; px += 0.07) {
      for (double py = 18; py <= 22; py += 0.23) {
        x.push_back(origin_x_ + px);
        y.push_back(origin_y_ + py);
      }
    }
    QueryResult q;
    EXPECT_TRUE(e->Query(QueryBatch{terrain, x.data(), y.data(), x.size(), kQueryHeightChange}, &q).ok());
    return q.height_change;
  }

  // Both engines anew with these options (before any step).
  void Recreate(const EngineOptions& o) {
    cpu_ = std::make_unique<TerrainEngine>(&cpu_source_, o);
    auto gpu = MakeEngine(Backend::kCuda, &gpu_source_, o);
    ASSERT_TRUE(gpu.ok()) << gpu.status().ToString();
    gpu_ = std::move(gpu).value();
  }

  MemoryTileSource cpu_source_, gpu_source_;
  uint32_t cpu_source_terrain_ = 0, gpu_source_terrain_ = 0;
  double origin_x_ = 0, origin_y_ = 0;
  std::unique_ptr<Engine> cpu_, gpu_;
};

TEST_F(CudaEngineTest, WheelsMakeTheSameRutsAndForcesAsOnTheCpu) {
  const TireParameters tire = SmallTire();
  std::vector<TireElementState> cpu_elements(size_t(tire.element_count())), gpu_elements = cpu_elements;
  double worst_force = 0, force_scale = 0;
  for (int k = 0; k < 30; ++k) {
    std::vector<WheelInput> a = {WheelAt(tire, 19 + 0.02 * k, 2.0f, &cpu_elements)};
    std::vector<WheelInput> b = {WheelAt(tire, 19 + 0.02 * k, 2.0f, &gpu_elements)};
    std::vector<WheelResult> ra, rb;
    ApplyResult sa, sb;
    ASSERT_TRUE(cpu_->StepWheels(cpu_source_terrain_, a, 0.01f, &ra, &sa).ok());
    ASSERT_TRUE(gpu_->StepWheels(gpu_source_terrain_, b, 0.01f, &rb, &sb).ok());
    for (int c = 0; c < 3; ++c) worst_force = std::max(worst_force, std::fabs(ra[0].forces.force[c] - rb[0].forces.force[c]));
    force_scale = std::max(force_scale, std::fabs(ra[0].forces.force[2]));
    EXPECT_NEAR(rb[0].energy, ra[0].energy, 1e-3 * ra[0].energy + 1e-9) << "step " << k;
  }
  EXPECT_GT(force_scale, 500.0);
  EXPECT_LT(worst_force, 1e-3 * force_scale) << "spindle forces differ by " << worst_force << " N";
  const std::vector<float> hc = Changes(cpu_.get(), cpu_source_terrain_), hg = Changes(gpu_.get(), gpu_source_terrain_);
  float worst = 0, deepest = 0;
  for (size_t i = 0; i < hc.size(); ++i) {
    worst = std::max(worst, std::fabs(hc[i] - hg[i]));
    deepest = std::min(deepest, hc[i]);
  }
  EXPECT_LT(deepest, -1e-4f);
  EXPECT_LT(worst, 1e-3f * std::fabs(deepest)) << "ruts differ by " << worst << " m of " << deepest;
  std::printf("30 wheel steps: largest force difference %.3g N of %.3g N, rut difference %.3g m of %.3g m\n",
              worst_force, force_scale, worst, deepest);
}

// A wheel crabbing sideways (its centre moving along the axle too) shears and
// bulldozes: the device's contact kernels give the CPU's forces, bulldozed volume,
// horizontal energy and berms.
TEST_F(CudaEngineTest, SideSlipBulldozesAsOnTheCpu) {
  const TireParameters tire = SmallTire();
  std::vector<TireElementState> cpu_elements(size_t(tire.element_count())), gpu_elements = cpu_elements;
  double bulldozed = 0, worst_volume = 0, worst_horizontal = 0, horizontal_scale = 0, worst_fy = 0, fy_scale = 0;
  for (int k = 0; k < 25; ++k) {
    std::vector<WheelInput> a = {WheelAt(tire, 19 + 0.01 * k, 1.0f, &cpu_elements)};
    std::vector<WheelInput> b = {WheelAt(tire, 19 + 0.01 * k, 1.0f, &gpu_elements)};
    for (WheelInput* w : {&a[0], &b[0]}) {
      w->state.center[1] += 0.006 * k;
      w->state.velocity[1] = 0.6f;
    }
    std::vector<WheelResult> ra, rb;
    ApplyResult sa, sb;
    ASSERT_TRUE(cpu_->StepWheels(cpu_source_terrain_, a, 0.01f, &ra, &sa).ok());
    const Status st = gpu_->StepWheels(gpu_source_terrain_, b, 0.01f, &rb, &sb);
    ASSERT_TRUE(st.ok()) << "step " << k << ": " << st.ToString();
    bulldozed += sa.totals.bulldozed_volume;
    worst_volume = std::max(worst_volume, std::fabs(sa.totals.bulldozed_volume - sb.totals.bulldozed_volume));
    worst_horizontal = std::max(worst_horizontal, std::fabs(sa.totals.horizontal_energy - sb.totals.horizontal_energy));
    horizontal_scale = std::max(horizontal_scale, sa.totals.horizontal_energy);
    worst_fy = std::max(worst_fy, std::fabs(ra[0].forces.force[1] - rb[0].forces.force[1]));
    fy_scale = std::max(fy_scale, std::fabs(ra[0].forces.force[1]));
  }
  ASSERT_GT(bulldozed, 0.0) << "the wheel must bulldoze for this test to mean anything";
  EXPECT_LT(worst_volume, 2e-3 * bulldozed) << "m^3";
  EXPECT_LT(worst_horizontal, 2e-3 * horizontal_scale) << "J";
  EXPECT_GT(fy_scale, 1.0);
  EXPECT_LT(worst_fy, 2e-3 * fy_scale) << "N";
  const std::vector<float> hc = Changes(cpu_.get(), cpu_source_terrain_), hg = Changes(gpu_.get(), gpu_source_terrain_);
  float worst = 0, highest = 0, deepest = 0;
  for (size_t i = 0; i < hc.size(); ++i) {
    worst = std::max(worst, std::fabs(hc[i] - hg[i]));
    highest = std::max(highest, hc[i]);
    deepest = std::min(deepest, hc[i]);
  }
  EXPECT_LT(deepest, -1e-4f);
  EXPECT_LT(worst, 2e-3f * std::fabs(deepest)) << "m of " << deepest;
  std::printf("side slip, 25 steps: %.3g m^3 bulldozed (within %.3g), horizontal energy within %.3g J of %.3g J, "
              "fy within %.3g N of %.3g N, surface within %.3g m (rut %.3g m, berm %.3g m)\n",
              bulldozed, worst_volume, worst_horizontal, horizontal_scale, worst_fy, fy_scale, worst, deepest, highest);
}

// The soil stays on the device between steps: a wheel crossing many soil tiles with
// room for only a few (4 on the host, which writes back and drops tiles; 4 on the
// device, which sends its least recently used back), checkpoints between steps (the
// device's nodes come back to the host), then ReadRegion over the track. Every path by which
// nodes leave or return to the device is taken, and the state matches the CPU's.
TEST_F(CudaEngineTest, ResidentSoilSurvivesEvictionCheckpointsAndReadsLikeTheCpu) {
  EngineOptions o;
  o.soil_cache_tiles = 4;
  o.device_soil_tiles = 4;
  Recreate(o);
  const TireParameters tire = SmallTire();
  std::vector<TireElementState> cpu_elements(size_t(tire.element_count())), gpu_elements = cpu_elements;
  double worst_energy = 0, energy_scale = 0;
  for (int k = 0; k < 60; ++k) {
    // 12 m: across eight tiles of 1.6 m.
    std::vector<WheelInput> a = {WheelAt(tire, 17 + 0.2 * k, 20.0f, &cpu_elements)};
    std::vector<WheelInput> b = {WheelAt(tire, 17 + 0.2 * k, 20.0f, &gpu_elements)};
    std::vector<WheelResult> ra, rb;
    ApplyResult sa, sb;
    ASSERT_TRUE(cpu_->StepWheels(cpu_source_terrain_, a, 0.01f, &ra, &sa).ok());
    const Status st = gpu_->StepWheels(gpu_source_terrain_, b, 0.01f, &rb, &sb);
    ASSERT_TRUE(st.ok()) << "step " << k << ": " << st.ToString();
    worst_energy = std::max(worst_energy, std::fabs(sa.totals.vertical_energy - sb.totals.vertical_energy));
    energy_scale = std::max(energy_scale, sa.totals.vertical_energy);
    EXPECT_NEAR(sb.totals.compacted_volume, sa.totals.compacted_volume, 2e-3 * std::fabs(sa.totals.compacted_volume) + 1e-12)
        << "step " << k;
    EXPECT_NEAR(sb.totals.max_stress, sa.totals.max_stress, 1e-3 * sa.totals.max_stress) << "step " << k;
    EXPECT_NEAR(double(sb.totals.stress_pairs), double(sa.totals.stress_pairs), 1e-3 * double(sa.totals.stress_pairs))
        << "step " << k;
    if (k % 7 == 6) {
      CheckpointResult ca, cb;
      ASSERT_TRUE(cpu_->Checkpoint(&ca).ok());
      ASSERT_TRUE(gpu_->Checkpoint(&cb).ok());
      EXPECT_NEAR(double(cb.tiles_written), double(ca.tiles_written), 1.0) << "step " << k;
    }
  }
  EXPECT_GT(energy_scale, 0.0);
  EXPECT_LT(worst_energy, 2e-3 * energy_scale) << "vertical energy differs by " << worst_energy << " J";
  const CacheStats st = gpu_->stats();
  EXPECT_GT(st.evictions_soil, 0u);
  EXPECT_GT(st.device_soil_evictions, 0u);
  EXPECT_GT(st.device_soil_fetches, 0u);
  EXPECT_LE(st.device_soil_tiles, 4u);
  // The whole track, as the host reads it (the device's nodes fetched where newer).
  const LocalBox box{16.5, 19.0, 29.5, 21.0};
  std::vector<RegionTile> tc, tg;
  ASSERT_TRUE(cpu_->ReadRegion(cpu_source_terrain_, box, &tc).ok());
  ASSERT_TRUE(gpu_->ReadRegion(gpu_source_terrain_, box, &tg).ok());
  ASSERT_GT(tc.size(), 4u);
  EXPECT_NEAR(double(tg.size()), double(tc.size()), 1.0);
  float worst_density = 0, worst_change = 0, deepest = 0;
  size_t compared = 0;
  for (const RegionTile& a : tc) {
    for (const RegionTile& b : tg) {
      if (a.tx != b.tx || a.ty != b.ty) continue;
      ASSERT_EQ(a.density.size(), b.density.size());
      ++compared;
      for (size_t n = 0; n < a.density.size(); ++n) worst_density = std::max(worst_density, std::fabs(a.density[n] - b.density[n]));
      for (size_t c = 0; c < a.height_change.size(); ++c) {
        worst_change = std::max(worst_change, std::fabs(a.height_change[c] - b.height_change[c]));
        deepest = std::min(deepest, a.height_change[c]);
      }
    }
  }
  EXPECT_GE(compared + 1, tc.size());
  EXPECT_LT(deepest, -1e-4f);
  EXPECT_LT(worst_density, 0.5f) << "kg/m^3";
  EXPECT_LT(worst_change, 1e-3f * std::fabs(deepest)) << "m of " << deepest;
  // Queries see the same ruts (their sinkage from the device's step, not the nodes).
  const std::vector<float> hc = Changes(cpu_.get(), cpu_source_terrain_), hg = Changes(gpu_.get(), gpu_source_terrain_);
  float worst_query = 0;
  for (size_t i = 0; i < hc.size(); ++i) worst_query = std::max(worst_query, std::fabs(hc[i] - hg[i]));
  EXPECT_LT(worst_query, 1e-3f * std::fabs(deepest));
  std::printf("resident soil, 60 steps over %zu tiles with room for 4 (host) and 4 (device): density within %.3g kg/m^3, ruts within %.3g m "
              "of %.3g m, vertical energy within %.3g J of %.3g J, %llu host and device evictions\n",
              tc.size(), worst_density, worst_change, deepest, worst_energy, energy_scale,
              (unsigned long long)(st.evictions_soil + st.device_soil_evictions));
}

// The tree walk (EngineOptions::device_walk_cluster_tree) chooses the scan's clusters:
// the same pairs in the first step, the same forces and energy within float
// tolerance over ten.
TEST_F(CudaEngineTest, WalkingTheClusterTreeStepsAsTheScanDoes) {
  EngineOptions walking;
  walking.device_walk_cluster_tree = true;
  MemoryTileSource walk_source;
  const uint32_t walk_terrain = AddHills(&walk_source);
  auto walker = MakeEngine(Backend::kCuda, &walk_source, walking);
  ASSERT_TRUE(walker.ok()) << walker.status().ToString();
  const TireParameters tire = SmallTire();
  std::vector<TireElementState> scan_elements(size_t(tire.element_count())), walk_elements = scan_elements;
  for (int k = 0; k < 10; ++k) {
    std::vector<WheelInput> a = {WheelAt(tire, 19 + 0.02 * k, 2.0f, &scan_elements)};
    std::vector<WheelInput> b = {WheelAt(tire, 19 + 0.02 * k, 2.0f, &walk_elements)};
    std::vector<WheelResult> ra, rb;
    ApplyResult sa, sb;
    ASSERT_TRUE(gpu_->StepWheels(gpu_source_terrain_, a, 0.01f, &ra, &sa).ok());
    const Status st = (*walker)->StepWheels(walk_terrain, b, 0.01f, &rb, &sb);
    ASSERT_TRUE(st.ok()) << st.ToString();
    if (k == 0) {
      EXPECT_EQ(sb.totals.stress_pairs, sa.totals.stress_pairs);
    }
    EXPECT_NEAR(double(sb.totals.stress_pairs), double(sa.totals.stress_pairs), 1e-3 * double(sa.totals.stress_pairs));
    EXPECT_NEAR(rb[0].forces.force[2], ra[0].forces.force[2], 1e-3 * std::fabs(ra[0].forces.force[2])) << "step " << k;
    EXPECT_NEAR(sb.totals.vertical_energy, sa.totals.vertical_energy, 1e-3 * sa.totals.vertical_energy + 1e-12)
        << "step " << k;
  }
}

}  // namespace
}  // namespace vtim
