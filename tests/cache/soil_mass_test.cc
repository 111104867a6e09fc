// The terrain's soil mass through bulldozing, on a real SQLite terrain stepped by the
// CPU engine and written back by its checkpoint: the soil a rut wall loses is the
// soil its berm gains, counted once (layers plus bulldozed mass).
#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "support/synthetic.h"
#include "support/temp_dir.h"
#include "vtim/cache/terrain_engine.h"
#include "vtim/db/store.h"
#include "vtim/tile/terrain_rasters.h"

namespace vtim {
namespace {

struct SoilMass {
  double layers = 0;  // kg, sum of initial_density x H0 x A over every node
  double cut = 0;     // kg, the columns that lost soil to bulldozing (> 0)
  double heaped = 0;  // kg, the columns that gained it
  double removed_volume = 0, berm_volume = 0;  // m^3, as the columns' heights record them
  // kg, over the columns that lost soil on balance (berm < removed): their net lost
  // volume times their top layer's density, what `cut` should be near.
  double cut_at_top_density = 0;
  double total() const { return layers + heaped - cut; }
};

SoilMass Weigh(Store* store, const TerrainInfo& info) {
  SoilMass m;
  const double area = info.soil_grid_spacing * info.soil_grid_spacing;
  StatusOr<int64_t> version = store->SoilVersion(info.grid.terrain, "current");
  EXPECT_TRUE(version.ok());
  std::vector<TileKey> keys;
  EXPECT_TRUE(store->ListSoilTiles(info.grid.terrain, *version, &keys).ok());
  for (const TileKey& key : keys) {
    SoilTile t;
    EXPECT_TRUE(store->ReadSoilTileAt(key, *version, &t).ok());
    for (size_t c = 0; c < t.column.size(); ++c) {
      for (int k = 0; k < t.layers; ++k) {
        m.layers += double(t.nodes[c * size_t(t.layers) + size_t(k)].initial_density) * info.layer_thickness[size_t(k)] * area;
      }
      const SoilColumn& col = t.column[c];
      if (col.bulldozed_mass > 0) m.heaped += double(col.bulldozed_mass) * area;
      if (col.bulldozed_mass < 0) m.cut -= double(col.bulldozed_mass) * area;
      if (col.berm < col.removed) {
        m.cut_at_top_density += double(col.removed - col.berm) * area * t.nodes[c * size_t(t.layers)].density;
      }
      m.removed_volume += double(col.removed) * area;
      m.berm_volume += double(col.berm) * area;
    }
  }
  return m;
}

// A 20 cm x 20 cm patch of 16 contacts at 300 kPa centred at local (x, y), moving
// `push` m along x this step.
std::vector<SurfaceLoad> Patch(float x, float y, float push) {
  std::vector<SurfaceLoad> loads;
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 4; ++i) {
      SurfaceLoad L;
      L.x = x - 0.075f + 0.05f * i;
      L.y = y - 0.075f + 0.05f * j;
      L.area = 0.0025f;
      L.fz = 300e3f * L.area;
      L.shear_x = 0.05f;
      L.bulldoze_x = push;
      loads.push_back(L);
    }
  }
  return loads;
}

TEST(SoilMass, BulldozingKeepsTheTerrainsSoilMassThroughAStepSequence) {
  testing::TempDir dir;
  StoreOptions so;
  so.create_if_missing = true;
  StatusOr<std::unique_ptr<Store>> opened = Store::Open(dir.File("flat.sqlite"), so);
  ASSERT_TRUE(opened.ok()) << opened.status().ToString();
  Store* store = opened->get();
  TerrainInfo info = testing::MakeInfo("flat", 41, 41, 0.5, 16);  // 20 m x 20 m
  TerrainRasters rasters = testing::MakeRasters(info.grid, [](double, double) { return 0.0; });
  for (auto& c : rasters.uscs) c = uint8_t(Uscs::kSM);
  for (auto& v : rasters.rci) v = 40.0f;
  ASSERT_TRUE(store->BeginWrite().ok());
  StatusOr<uint32_t> id = store->CreateTerrain(&info);
  ASSERT_TRUE(id.ok()) << id.status().ToString();
  for (int ty = 0; ty < info.grid.tiles_y(); ++ty) {
    for (int tx = 0; tx < info.grid.tiles_x(); ++tx) {
      ASSERT_TRUE(store->PutSurfaceTile(CutSurfaceTile(info.grid, rasters, tx, ty)).ok());
    }
  }
  ASSERT_TRUE(store->SetSoilGrid(*id, 0.05, std::vector<double>(12, 0.05)).ok());
  ASSERT_TRUE(store->Commit().ok());
  StatusOr<TerrainInfo> stored = store->GetTerrain(*id);
  ASSERT_TRUE(stored.ok());
  info = *stored;

  EngineOptions o;
  o.soil_cache_tiles = 64;
  TerrainEngine engine(store, o);
  ApplyResult r;
  // Sink a rut, then drive the patch 0.3 m along x: its front pushes the rut's end.
  float x = 10.0f;
  for (int k = 0; k < 10; ++k) ASSERT_TRUE(engine.ApplyLoads(*id, Patch(x, 10.0f, 0.0f), 0.05f, &r).ok());
  ASSERT_TRUE(engine.Checkpoint().ok());
  const SoilMass before = Weigh(store, info);
  double bulldozed = 0;
  for (int k = 0; k < 30; ++k) {
    x += 0.01f;
    ASSERT_TRUE(engine.ApplyLoads(*id, Patch(x, 10.0f, 0.01f), 0.05f, &r).ok());
    bulldozed += r.totals.bulldozed_volume;
  }
  ASSERT_TRUE(engine.Checkpoint().ok());
  const SoilMass after = Weigh(store, info);

  ASSERT_GT(bulldozed, 1e-6) << "the sequence must bulldoze";
  EXPECT_NEAR(after.removed_volume, bulldozed, 1e-3 * bulldozed);
  // The soil moved is counted where it went and taken from where it came from, at the
  // density it had there (a heap cut again leaves at its column's top density, so the
  // net is near, not at, the net volume times the top density) ...
  EXPECT_NEAR(after.cut, after.cut_at_top_density, 0.05 * after.cut);
  EXPECT_NEAR(after.berm_volume, after.removed_volume, 1e-4 * after.removed_volume);
  EXPECT_NEAR(after.heaped, after.cut, 1e-5 * after.cut);
  // ... so the terrain's soil (of the same columns: new ones add their own) is the same.
  const double moved = after.cut;
  EXPECT_GT(moved, 1e-3);
  EXPECT_NEAR(after.total() - (after.layers - before.layers), before.total(), 1e-4 * moved);
}

}  // namespace
}  // namespace vtim
