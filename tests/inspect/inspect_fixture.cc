#include "inspect_fixture.h"

#include "raster.h"
#include "support/demo_database.h"
#include "terrain_import.h"
#include "vtim/cache/terrain_engine.h"
#include "vtim/db/store.h"

namespace vtim {

std::vector<SurfaceLoad> Patch(double x, double y, float bulldoze_x) {
  std::vector<SurfaceLoad> loads;
  for (int j = 0; j < 6; ++j) {
    for (int i = 0; i < 6; ++i) {
      SurfaceLoad L;
      L.x = float(x - 0.125 + 0.05 * i);
      L.y = float(y - 0.125 + 0.05 * j);
      L.area = 0.0025f;
      L.fz = float(kPressure) * L.area;
      L.bulldoze_x = bulldoze_x;
      loads.push_back(L);
    }
  }
  return loads;
}

void InspectTest::SetUpTestSuite() {
  dir_ = new TempDir();
  db_ = dir_->File("loaded.sqlite");
  ASSERT_TRUE(testing::MakeDemoDatabase(db_).ok());
  auto opened = Store::Open(db_);
  ASSERT_TRUE(opened.ok()) << opened.status().ToString();
  Store* store = opened->get();
  // A second terrain from a real DEM, with a real CRS.
  StatusOr<tools::Raster> dem = tools::ReadRaster(std::string(VTIM_SHARED_DATA_DIR) + "/dem/west_bijou_gully.asc");
  ASSERT_TRUE(dem.ok()) << dem.status().ToString();
  TerrainInfo gully;
  gully.name = "gully";
  gully.crs = "EPSG:26913";
  std::string report;
  StatusOr<TerrainRasters> rasters = tools::RastersFromDem(*dem, &gully, &report);
  ASSERT_TRUE(rasters.ok()) << rasters.status().ToString();
  ASSERT_TRUE(tools::WriteNewTerrain(store, &gully, *rasters).ok());
  gully_ = new TerrainInfo(gully);

  TerrainEngine engine(store, EngineOptions{});
  const uint32_t demo = engine.FindTerrain("demo")->grid.terrain;
  ApplyResult r;
  for (int k = 0; k < 20; ++k) {
    ASSERT_TRUE(engine.ApplyLoads(demo, Patch(kRut1X, kRut1Y), 0.05f, &r).ok());
    first_.Add(r);
  }
  ASSERT_TRUE(engine.CreateSnapshot(demo, "first").ok());  // checkpoints first
  current_ = first_;
  for (int k = 0; k < 20; ++k) {
    ASSERT_TRUE(engine.ApplyLoads(demo, Patch(kRut2X, kRut2Y), 0.05f, &r).ok());
    current_.Add(r);
  }
  for (int k = 0; k < 5; ++k) {  // the loaded square pushes 2 cm east each step, in its rut
    ASSERT_TRUE(engine.ApplyLoads(demo, Patch(kRut2X + 0.02 * k, kRut2Y, 0.02f), 0.05f, &r).ok());
    current_.Add(r);
  }
  for (int k = 0; k < 20; ++k) {
    ASSERT_TRUE(engine.ApplyLoads(gully.grid.terrain, Patch(kGullyX, kGullyY), 0.05f, &r).ok());
    gully_applied_.Add(r);
  }
  ASSERT_TRUE(engine.Checkpoint().ok());
}

TempDir* InspectTest::dir_ = nullptr;
std::string InspectTest::db_;
TerrainInfo* InspectTest::gully_ = nullptr;
Applied InspectTest::first_, InspectTest::current_, InspectTest::gully_applied_;

}  // namespace vtim
