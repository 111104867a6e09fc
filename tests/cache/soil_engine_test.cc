// The CPU engine's soil state: tiles created on the first load, the deformed surface
// in queries, write-back on checkpoint and eviction, and wheels stepped on it.
#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <thread>

#include "support/synthetic.h"
#include "vtim/cache/terrain_engine.h"
#include "vtim/cache/memory_tile_source.h"

namespace vtim {
namespace {

class SoilEngineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    info_ = testing::MakeInfo("flat", 81, 81, 0.5, 16);  // 40 m x 40 m
    info_.soil_grid_spacing = 0.05;
    info_.soil_columns_per_tile = 32;
    info_.layer_thickness.assign(12, 0.05);
    TerrainRasters r = testing::MakeRasters(info_.grid, [](double, double) { return 0.0; });
    for (auto& c : r.uscs) c = uint8_t(Uscs::kCL);
    for (auto& v : r.rci) v = 40.0f;
    terrain_ = source_.AddTerrain(info_, r);
  }
  std::unique_ptr<TerrainEngine> MakeCpu(uint32_t soil_tiles = 256) {
    EngineOptions o;
    o.soil_cache_tiles = soil_tiles;
    return std::make_unique<TerrainEngine>(&source_, o);
  }
  // A 20 cm x 20 cm patch of 16 loads at `pressure`, centred at local (x, y).
  static std::vector<SurfaceLoad> Patch(float x, float y, float pressure = 300e3f) {
    std::vector<SurfaceLoad> loads;
    for (int j = 0; j < 4; ++j) {
      for (int i = 0; i < 4; ++i) {
        SurfaceLoad L;
        L.x = x - 0.075f + 0.05f * i;
        L.y = y - 0.075f + 0.05f * j;
        L.area = 0.0025f;
        L.fz = pressure * L.area;
        loads.push_back(L);
      }
    }
    return loads;
  }
  // The paper's tire with 12 x 72 elements (its stiffness scaled to the coarser
  // ring): a coarse tire keeps the CPU tests quick.
  static TireParameters CoarsePaperTire() {
    TireParameters tire = PaperTire();
    tire.rings = 12;
    tire.elements = 72;
    tire.radial_stiffness *= (60.0 / 12.0) * (180.0 / 72.0);
    return tire;
  }
  QueryResult At(vtim::Engine* e, std::vector<double> lx, std::vector<double> ly) {
    for (double& x : lx) x += info_.grid.origin_x;
    for (double& y : ly) y += info_.grid.origin_y;
    QueryResult r;
    EXPECT_TRUE(e->Query(QueryBatch{terrain_, lx.data(), ly.data(), lx.size(), kQueryAll}, &r).ok());
    return r;
  }

  MemoryTileSource source_;
  TerrainInfo info_;
  uint32_t terrain_ = 0;
};

TEST_F(SoilEngineTest, LoadsMakeARutThatQueriesSee) {
  auto engine = MakeCpu();
  QueryResult before = At(engine.get(), {10.0}, {10.0});
  EXPECT_EQ(before.height_change[0], 0.0f);
  ApplyResult r;
  for (int k = 0; k < 20; ++k) ASSERT_TRUE(engine->ApplyLoads(terrain_, Patch(10, 10), 0.05f, &r).ok());
  EXPECT_EQ(r.step, 20u);
  EXPECT_GT(r.totals.vertical_energy, 0.0);
  QueryResult q = At(engine.get(), {10.0, 10.1, 20.0}, {10.0, 10.0, 20.0});
  EXPECT_LT(q.height_change[0], -1e-4f);
  EXPECT_NEAR(q.height[0], q.undisturbed_height[0] + q.height_change[0], 1e-6);
  EXPECT_GT(q.height_change[1], q.height_change[0]);  // shallower toward the edge
  EXPECT_EQ(q.height_change[2], 0.0f);                // untouched ground
  EXPECT_LT(q.normal_x[1], 0.0f);  // the rut's east wall faces west
  EXPECT_NEAR(r.loads[0].sinkage, -At(engine.get(), {10.0 - 0.075}, {10.0 - 0.075}).height_change[0], 2e-3);
  const CacheStats s = engine->stats();
  EXPECT_GT(s.soil_tiles_created, 0u);
  EXPECT_GT(s.dirty_soil_tiles, 0u);
  EXPECT_EQ(source_.soil_tile_count(), 0u) << "nothing written before a checkpoint";
}

// A large query samples the soil on the query pool from tiles looked up once, a few
// scattered points from a sorted list of them: both give every point what a query of
// that point alone gives (the four columns around it, bilinear), to the bit.
TEST_F(SoilEngineTest, ALargeOrScatteredQuerySeesTheSoilAsOnePointAtATime) {
  auto engine = MakeCpu();
  ApplyResult r;
  for (int k = 0; k < 5; ++k) {
    ASSERT_TRUE(engine->ApplyLoads(terrain_, Patch(10, 10), 0.05f, &r).ok());
    ASSERT_TRUE(engine->ApplyLoads(terrain_, Patch(30.02f, 29.97f), 0.05f, &r).ok());
  }
  auto compare = [&](const std::vector<double>& x, const std::vector<double>& y, const char* what) {
    const QueryResult all = At(engine.get(), x, y);
    ASSERT_EQ(all.height_change.size(), x.size());
    int rutted = 0;
    for (size_t i = 0; i < x.size(); ++i) {
      const QueryResult one = At(engine.get(), {x[i]}, {y[i]});
      ASSERT_EQ(all.height_change[i], one.height_change[0]) << what << " point " << i;
      ASSERT_EQ(all.normal_x[i], one.normal_x[0]) << what << " point " << i;
      ASSERT_EQ(all.normal_y[i], one.normal_y[0]) << what << " point " << i;
      rutted += all.height_change[i] < -1e-5f;
    }
    EXPECT_GT(rutted, 0) << what << ": some points lie in the ruts";
  };
  // 2 x 6,400 points over both ruts and between them (more than a pool block).
  std::vector<double> x, y;
  for (int c = 0; c < 2; ++c) {
    for (int j = 0; j < 80; ++j) {
      for (int i = 0; i < 80; ++i) {
        x.push_back((c ? 29.6 : 9.6) + 0.01 * i);
        y.push_back((c ? 29.6 : 9.6) + 0.01 * j);
      }
    }
  }
  compare(x, y, "large");
  // Five points over most of the terrain's tiles: the sparse list.
  compare({10.0, 0.3, 39.7, 30.02, 20.0}, {10.0, 39.7, 0.3, 29.97, 20.0}, "scattered");
}

// Found by server_request_fuzzer (tests/fuzz/regressions/server_request_fuzzer/
// read_region_box_beyond_int): a box's far corner at 1e104 m went through int32_t
// before it was clamped to the terrain (undefined; INT_MIN on x86, so the box read as
// the first column only).
TEST_F(SoilEngineTest, AReadRegionBoxFarBeyondTheTerrainIsClampedToIt) {
  auto engine = MakeCpu();
  ApplyResult r;
  ASSERT_TRUE(engine->ApplyLoads(terrain_, Patch(10.4f, 10.4f), 0.05f, &r).ok());  // inside soil tile (6, 6)
  std::vector<RegionTile> tiles;
  ASSERT_TRUE(engine->ReadRegion(terrain_, LocalBox{-1e104, -1e104, 1e104, 1e104}, &tiles).ok());
  ASSERT_EQ(tiles.size(), 1u);
  EXPECT_EQ(tiles[0].tx, 6);  // 10.4 m / (32 columns x 0.05 m)
  EXPECT_EQ(tiles[0].ty, 6);
  EXPECT_EQ(tiles[0].columns_x, 32);
}

TEST_F(SoilEngineTest, ACheckpointMakesTheRutDurableForTheNextEngine) {
  float change = 0;
  {
    auto engine = MakeCpu();
    ApplyResult r;
    for (int k = 0; k < 10; ++k) ASSERT_TRUE(engine->ApplyLoads(terrain_, Patch(5, 5), 0.05f, &r).ok());
    ASSERT_TRUE(engine->Checkpoint().ok());
    EXPECT_EQ(engine->stats().dirty_soil_tiles, 0u);
    change = At(engine.get(), {5.0}, {5.0}).height_change[0];
    ASSERT_LT(change, 0.0f);
  }
  EXPECT_GT(source_.soil_tile_count(), 0u);
  auto again = MakeCpu();
  EXPECT_FLOAT_EQ(At(again.get(), {5.0}, {5.0}).height_change[0], change);
}

TEST_F(SoilEngineTest, EvictedTilesAreWrittenBackAndComeBackTheSame) {
  auto engine = MakeCpu(4);
  ApplyResult r;
  std::vector<float> change;
  uint64_t evictions = 0, durable = 0, writing_evictions = 0;
  for (int k = 0; k < 8; ++k) {  // eight places 3.2 m apart: more tiles than the cache holds
    ASSERT_TRUE(engine->ApplyLoads(terrain_, Patch(2.0f + 3.2f * k, 2.0f), 0.1f, &r).ok());
    const CacheStats s = engine->stats();
    if (s.evictions_soil > evictions && s.durable_step != durable) {
      // An eviction that writes is a checkpoint: nothing is left dirty, the source
      // holds this step whole. (One that finds enough tiles the source holds as they
      // are drops those without a write: CheckpointTest.)
      EXPECT_EQ(s.dirty_soil_tiles, 0u) << "step " << r.step;
      EXPECT_EQ(s.durable_step, r.step);
      ++writing_evictions;
    }
    evictions = s.evictions_soil;
    durable = s.durable_step;
  }
  EXPECT_GT(writing_evictions, 0u) << "the first eviction found every tile changed";
  for (int k = 0; k < 8; ++k) change.push_back(At(engine.get(), {2.0 + 3.2 * k}, {2.0}).height_change[0]);
  EXPECT_GT(source_.soil_tile_count(), 0u) << "eviction wrote tiles back";
  EXPECT_GT(engine->stats().evictions_soil, 0u);
  ASSERT_TRUE(engine->Checkpoint().ok());
  auto fresh = MakeCpu();
  for (int k = 0; k < 8; ++k) {
    EXPECT_LT(change[size_t(k)], 0.0f);
    EXPECT_FLOAT_EQ(At(fresh.get(), {2.0 + 3.2 * k}, {2.0}).height_change[0], change[size_t(k)]) << k;
  }
}

TEST_F(SoilEngineTest, FarApartLoadsAreSteppedInTheirOwnRegions) {
  // Two patches 20 m apart in one step give what each gives alone.
  auto together = MakeCpu(), apart = MakeCpu();
  std::vector<SurfaceLoad> both = Patch(8, 8);
  const std::vector<SurfaceLoad> b = Patch(28, 8);
  both.insert(both.end(), b.begin(), b.end());
  ApplyResult r;
  ASSERT_TRUE(together->ApplyLoads(terrain_, both, 0.1f, &r).ok());
  ASSERT_EQ(r.loads.size(), 32u);
  ASSERT_TRUE(apart->ApplyLoads(terrain_, Patch(8, 8), 0.1f, &r).ok());
  ASSERT_TRUE(apart->ApplyLoads(terrain_, b, 0.1f, &r).ok());
  const QueryResult x = At(together.get(), {8.0, 28.0}, {8.0, 8.0}), y = At(apart.get(), {8.0, 28.0}, {8.0, 8.0});
  EXPECT_LT(x.height_change[0], 0.0f);
  EXPECT_EQ(x.height_change[0], y.height_change[0]);
  EXPECT_EQ(x.height_change[1], y.height_change[1]);
}

TEST_F(SoilEngineTest, AGroupInsideAnothersBoxIsSteppedOnceAStep) {
  // An L of patches (each within 1 m of the next) around a patch 1.5 m from all of
  // them: separate groups whose regions would overlap. Each column must be stepped
  // once a step, so the inner rut matches the inner patch stepped alone.
  auto together = MakeCpu(), alone = MakeCpu();
  std::vector<SurfaceLoad> ell;
  for (int k = 0; k <= 6; ++k) {
    const std::vector<SurfaceLoad> a = Patch(10 + 0.5f * k, 10), b = Patch(13, 10 + 0.5f * k);
    ell.insert(ell.end(), a.begin(), a.end());
    ell.insert(ell.end(), b.begin(), b.end());
  }
  const std::vector<SurfaceLoad> inner = Patch(11.5f, 11.5f);
  std::vector<SurfaceLoad> both = inner;  // the inner group first: its region is planned first
  both.insert(both.end(), ell.begin(), ell.end());
  ApplyResult r;
  for (int step = 0; step < 10; ++step) {
    ASSERT_TRUE(together->ApplyLoads(terrain_, both, 0.05f, &r).ok());
    ASSERT_TRUE(alone->ApplyLoads(terrain_, inner, 0.05f, &r).ok());
  }
  const float a = At(together.get(), {11.5}, {11.5}).height_change[0];
  const float b = At(alone.get(), {11.5}, {11.5}).height_change[0];
  ASSERT_LT(b, -1e-4f);
  EXPECT_NEAR(a, b, 0.02f * std::fabs(b)) << "the inner patch's rut with the L around it";
}

TEST_F(SoilEngineTest, BadLoadsChangeNothing) {
  auto engine = MakeCpu();
  std::vector<SurfaceLoad> loads = Patch(10, 10);
  loads[5].fz = -1;
  ApplyResult r;
  Status s = engine->ApplyLoads(terrain_, loads, 0.05f, &r);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("loads[5].fz"), std::string::npos) << s.message();
  loads = Patch(10, 10);
  loads[2].x = 55;
  s = engine->ApplyLoads(terrain_, loads, 0.05f, &r);
  EXPECT_EQ(s.code(), Status::Code::kOutOfRange);
  EXPECT_NE(s.message().find("loads[2]"), std::string::npos) << s.message();
  EXPECT_EQ(engine->ApplyLoads(terrain_, Patch(10, 10), 0.0f, &r).code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(engine->stats().soil_tiles_created, 0u);
  EXPECT_EQ(engine->stats().steps, 0u);
}

TEST_F(SoilEngineTest, AWheelStandsOnTheSoilAndSinksIntoIt) {
  auto engine = MakeCpu();
  TireParameters tire = CoarsePaperTire();
  std::vector<TireElementState> elements(size_t(tire.element_count()));
  WheelInput w;
  w.tire = &tire;
  w.elements = &elements;
  w.state.center[0] = 20;
  w.state.center[1] = 20;
  w.state.center[2] = tire.radius - 0.03;  // 3 cm into the undisturbed ground
  std::vector<WheelInput> wheels = {w};
  std::vector<WheelResult> out;
  ApplyResult soil;
  double first_force = 0;
  for (int k = 0; k < 10; ++k) {
    ASSERT_TRUE(engine->StepWheels(terrain_, wheels, 0.05f, &out, &soil).ok());
    if (k == 0) first_force = out[0].forces.force[2];
  }
  EXPECT_GT(first_force, 1000.0);
  EXPECT_LT(out[0].forces.force[2], first_force) << "the soil gives way under a held wheel";
  EXPECT_GT(out[0].sinkage, 1e-4);
  EXPECT_GT(out[0].energy, 0.0);
  EXPECT_GT(out[0].queried, 0);
  EXPECT_LT(out[0].queried, tire.element_count() / 3);
  EXPECT_LT(At(engine.get(), {20.0}, {20.0}).height_change[0], -1e-4f);
  // Out in the air: nothing.
  wheels[0].state.center[2] = tire.radius + 0.1;
  ASSERT_TRUE(engine->StepWheels(terrain_, wheels, 0.05f, &out, &soil).ok());
  EXPECT_EQ(out[0].forces.force[2], 0.0);
  EXPECT_EQ(out[0].forces.contacts, 0);
  wheels[0].state.center[0] = 500;
  EXPECT_EQ(engine->StepWheels(terrain_, wheels, 0.05f, &out, &soil).code(), Status::Code::kOutOfRange);
}


// A step is whole: a soil step that fails after the tire stage (here a corrupt soil
// tile in the region's margin, which no query under the wheel reads) leaves the
// wheel's element state as it was, and the tiles.
TEST_F(SoilEngineTest, AStepRefusedAfterTheTireStageLeavesTheElementStateAsItWas) {
  // Tile (13, 12) covers x in [20.8, 22.4) m, y in [19.2, 20.8) m: it holds 3 layers
  // where the terrain has 12.
  SoilTile bad;
  bad.key = TileKey{terrain_, 13, 12};
  bad.Resize(info_.soil_columns_per_tile, 3);
  ASSERT_TRUE(source_.WriteSoilTiles({&bad}, 0).ok());
  auto engine = MakeCpu();
  TireParameters tire = CoarsePaperTire();  // radius 0.316 m
  std::vector<TireElementState> elements(size_t(tire.element_count()));
  WheelInput w;
  w.tire = &tire;
  w.elements = &elements;
  // Its candidates reach x = 20.66 m, its contacts 20.53 m, their region (0.5 m
  // margin) 21.03 m: into the bad tile.
  w.state.center[0] = 20.4;
  w.state.center[1] = 20;
  w.state.center[2] = tire.radius - 0.03;
  w.state.velocity[0] = 1.0f;  // rolling: the contacts have shear displacement to keep
  w.state.angular_velocity[1] = float(1.0 / tire.radius);
  std::vector<WheelInput> wheels = {w};
  std::vector<WheelResult> out;
  ApplyResult soil;
  // Move it into the ground from the west first, so that the elements have state.
  wheels[0].state.center[0] = 19.9;
  ASSERT_TRUE(engine->StepWheels(terrain_, wheels, 0.01f, &out, &soil).ok());
  ASSERT_GT(out[0].forces.contacts, 0);
  const std::vector<TireElementState> before = elements;
  size_t with_state = 0;
  for (const TireElementState& e : before) with_state += e.length > 0 ? 1 : 0;
  ASSERT_GT(with_state, 0u);
  const double tire_time = engine->stats().phases.tire;
  wheels[0].state.center[0] = 20.4;
  Status refused = engine->StepWheels(terrain_, wheels, 0.01f, &out, &soil);
  ASSERT_EQ(refused.code(), Status::Code::kCorruption) << refused.ToString();
  EXPECT_GT(engine->stats().phases.tire, tire_time) << "the tire stage ran before the soil step failed";
  ASSERT_EQ(elements.size(), before.size());
  for (size_t e = 0; e < before.size(); ++e) {
    EXPECT_EQ(elements[e].length, before[e].length) << e;
    EXPECT_EQ(elements[e].shear_x, before[e].shear_x) << e;
    EXPECT_EQ(elements[e].shear_y, before[e].shear_y) << e;
  }
  EXPECT_EQ(engine->stats().steps, 1u);
}

// Queries read the last committed state and are answered while a long step runs
// (the soil lock is not held while the backend computes its stages).
TEST_F(SoilEngineTest, AQueryDuringALongStepIsAnsweredFromTheCommittedState) {
  EngineOptions o;
  o.step_threads = 1;
  o.cluster_ratio = 0;  // the direct sum: about 2e8 pairs, seconds on one thread
  TerrainEngine engine(&source_, o);
  ApplyResult r;
  for (int k = 0; k < 3; ++k) ASSERT_TRUE(engine.ApplyLoads(terrain_, Patch(10, 10), 0.05f, &r).ok());
  const double rut = At(&engine, {10.0}, {10.0}).height[0];
  // 2,500 loads over 2.5 m x 2.5 m around the rut.
  std::vector<SurfaceLoad> wide;
  for (int j = 0; j < 50; ++j) {
    for (int i = 0; i < 50; ++i) {
      SurfaceLoad L;
      L.x = 8.75f + 0.05f * i;
      L.y = 8.75f + 0.05f * j;
      L.area = 0.0025f;
      L.fz = 200e3f * L.area;
      wide.push_back(L);
    }
  }
  std::atomic<bool> done{false};
  Status stepped;
  std::thread step([&] {
    stepped = engine.ApplyLoads(terrain_, wide, 0.05f, &r);
    done = true;
  });
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // past the plan and gather
  // Each query sees a committed state: the one before the step, or (once it has
  // committed, a moment before ApplyLoads returns and sets done) the one after it;
  // and queries are answered before the step ends (the old engine's waited for it).
  std::vector<double> seen;
  while (!done) {
    const double h = At(&engine, {10.0}, {10.0}).height[0];
    if (done) break;
    seen.push_back(h);
  }
  step.join();
  ASSERT_TRUE(stepped.ok()) << stepped.ToString();
  const double after = At(&engine, {10.0}, {10.0}).height[0];
  EXPECT_LT(after, rut) << "the step's rut, once committed";
  int before_step = 0;
  for (double h : seen) {
    EXPECT_TRUE(h == rut || h == after) << h << " is neither the state before the step (" << rut << ") nor after it ("
                                        << after << ")";
    before_step += h == rut;
  }
  EXPECT_GT(before_step, 0) << "no query was answered from the state before the step while it ran";
}

// Steps of several sessions that arrive together run in one pass where their ground
// is separate, and the result is that of the steps applied one at a time in the
// order they were numbered: here two vehicles far apart and two on one patch.
TEST_F(SoilEngineTest, BatchedStepsOfSessionsEqualTheirNumberedOrderAppliedOneAtATime) {
  EngineOptions batched_options;
  batched_options.step_threads = 1;  // energy shares summed in one order: results to the bit
  batched_options.batch_window_us = 100000;  // gather the sessions' steps into passes
  TerrainEngine batched(&source_, batched_options);
  const TireParameters tire = CoarsePaperTire();
  const double start_x[4] = {8, 20, 30, 30.02};  // the last two share their ground
  constexpr int kSessions = 4, kSteps = 6;
  struct Record {
    int session = 0;
    WheelState state;
    uint64_t step = 0;
    WheelForces forces;
    double energy = 0;
  };
  auto state_of = [&](int session, int i) {
    WheelState w;
    w.center[0] = start_x[session] + 0.01 * i;
    w.center[1] = 20;
    w.center[2] = tire.radius - 0.02;
    w.velocity[0] = 1.0f;
    w.angular_velocity[1] = float(1.0 / (tire.radius - 0.02));
    return w;
  };
  std::vector<std::vector<Record>> records(kSessions);
  std::atomic<int> ready{0};
  std::vector<std::thread> threads;
  for (int session = 0; session < kSessions; ++session) {
    threads.emplace_back([&, session] {
      std::vector<TireElementState> elements(size_t(tire.element_count()));
      ++ready;
      while (ready < kSessions) std::this_thread::yield();
      for (int i = 0; i < kSteps; ++i) {
        std::vector<WheelInput> wheels(1);
        wheels[0].tire = &tire;
        wheels[0].elements = &elements;
        wheels[0].state = state_of(session, i);
        std::vector<WheelResult> out;
        ApplyResult soil;
        const Status s = batched.StepWheels(terrain_, wheels, 0.01f, &out, &soil);
        ASSERT_TRUE(s.ok()) << s.ToString();
        records[size_t(session)].push_back(Record{session, wheels[0].state, soil.step, out[0].forces, out[0].energy});
      }
    });
  }
  for (std::thread& t : threads) t.join();
  const CacheStats stats = batched.stats();
  ASSERT_EQ(stats.steps, uint64_t(kSessions * kSteps));
  EXPECT_LT(stats.soil_passes, stats.steps) << "steps of separate ground shared passes";
  // The same steps one at a time in their numbered order, on a fresh engine.
  std::vector<Record> order;
  for (const std::vector<Record>& r : records) order.insert(order.end(), r.begin(), r.end());
  std::sort(order.begin(), order.end(), [](const Record& a, const Record& b) { return a.step < b.step; });
  for (size_t k = 0; k < order.size(); ++k) ASSERT_EQ(order[k].step, k + 1) << "each number once";
  EngineOptions serial_options;
  serial_options.step_threads = 1;
  TerrainEngine serial(&source_, serial_options);  // the same (untouched) source: nothing was checkpointed
  ASSERT_EQ(source_.soil_tile_count(), 0u);
  std::vector<std::vector<TireElementState>> elements(kSessions,
                                                      std::vector<TireElementState>(size_t(tire.element_count())));
  for (const Record& r : order) {
    std::vector<WheelInput> wheels(1);
    wheels[0].tire = &tire;
    wheels[0].elements = &elements[size_t(r.session)];
    wheels[0].state = r.state;
    std::vector<WheelResult> out;
    ApplyResult soil;
    ASSERT_TRUE(serial.StepWheels(terrain_, wheels, 0.01f, &out, &soil).ok());
    ASSERT_EQ(soil.step, r.step);
    for (int a = 0; a < 3; ++a) EXPECT_EQ(out[0].forces.force[a], r.forces.force[a]) << "step " << r.step;
    EXPECT_EQ(out[0].energy, r.energy) << "step " << r.step;
  }
  EXPECT_EQ(serial.stats().soil_passes, serial.stats().steps);
  // The same ground after both.
  std::vector<double> x, y;
  for (double x0 : start_x) {
    for (int i = 0; i < 30; ++i) {
      for (double dy : {-0.05, 0.0, 0.05}) {
        x.push_back(x0 - 0.1 + 0.01 * i);
        y.push_back(20 + dy);
      }
    }
  }
  const QueryResult a = At(&batched, x, y), b = At(&serial, x, y);
  size_t rutted = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    EXPECT_EQ(a.height[i], b.height[i]) << "x = " << x[i];
    rutted += a.height_change[i] < -1e-5f ? 1 : 0;
  }
  EXPECT_GT(rutted, x.size() / 4);
}

}  // namespace
}  // namespace vtim
