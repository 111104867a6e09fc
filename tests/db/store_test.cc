#include "vtim/db/store.h"

#include <gtest/gtest.h>
#include <sqlite3.h>

#include <cmath>
#include <fstream>

#include "support/pg_server.h"
#include "vtim/db/soil_columns.h"
#include "support/synthetic.h"
#include "support/temp_dir.h"
#include "vtim/cache/terrain_engine.h"
#include "vtim/tile/tile_codec.h"

namespace vtim {
namespace {

using testing::MakeInfo;
using testing::MakeRasters;
using testing::PgServer;
using testing::TempDir;

double Slope(double x, double y) { return 0.1 * x - 0.05 * y; }

std::unique_ptr<Store> OpenOrDie(const std::string& path, StoreOptions options = {}) {
  StatusOr<std::unique_ptr<Store>> s = Store::Open(path, options);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return s.ok() ? std::move(s).value() : nullptr;
}

std::unique_ptr<Store> Create(const std::string& path) {
  StoreOptions o;
  o.create_if_missing = true;
  return OpenOrDie(path, o);
}

// Writes a terrain of 3 x 2 tiles of 8 cells; returns its info.
TerrainInfo WriteTerrain(Store* store, const std::string& name = "slope") {
  TerrainInfo info = MakeInfo(name, 25, 17, 1.0, 8);
  TerrainRasters r = MakeRasters(info.grid, Slope);
  EXPECT_TRUE(store->BeginWrite().ok());
  StatusOr<uint32_t> id = store->CreateTerrain(&info);
  EXPECT_TRUE(id.ok()) << id.status().ToString();
  for (int ty = 0; ty < info.grid.tiles_y(); ++ty) {
    for (int tx = 0; tx < info.grid.tiles_x(); ++tx) {
      EXPECT_TRUE(store->PutSurfaceTile(CutSurfaceTile(info.grid, r, tx, ty)).ok());
    }
  }
  EXPECT_TRUE(store->Commit().ok());
  return info;
}

std::string Pragma(const std::string& path, const char* pragma) {
  sqlite3* db = nullptr;
  sqlite3_open(path.c_str(), &db);
  sqlite3_stmt* st = nullptr;
  sqlite3_prepare_v2(db, pragma, -1, &st, nullptr);
  std::string out;
  if (sqlite3_step(st) == SQLITE_ROW) out = reinterpret_cast<const char*>(sqlite3_column_text(st, 0));
  sqlite3_finalize(st);
  sqlite3_close(db);
  return out;
}

// The tests of both backends: each runs on an SQLite file and on a PostgreSQL
// database of a server the test starts (skipped, with the reason, where PostgreSQL
// is not installed). Name() is a database name Store::Open takes; Scalar() runs SQL
// beside the store, as another program would.
class StoreTest : public ::testing::TestWithParam<std::string> {
 protected:
  void SetUp() override {
    if (pg()) {
      std::string why;
      server_ = PgServer::Get(&why);
      if (!server_) VTIM_NO_POSTGRES(why);
    }
  }
  bool pg() const { return GetParam() == "postgresql"; }
  // A new database: a file in the test's folder, or a PostgreSQL database not made yet.
  std::string Name(const std::string& file = "t.sqlite") {
    return pg() ? server_->NewDatabaseUri(file.substr(0, file.find('.'))) : dir_.File(file);
  }
  std::string Scalar(const std::string& name, const std::string& sql) {
    return pg() ? server_->Query(name, sql) : Pragma(name, sql.c_str());
  }
  std::string Version(const std::string& name) {
    return Scalar(name, pg() ? "SELECT value FROM meta WHERE key = 'schema_version'" : "PRAGMA user_version");
  }
  void SetVersion(const std::string& name, int v) {
    Scalar(name, pg() ? "UPDATE meta SET value = '" + std::to_string(v) + "' WHERE key = 'schema_version'"
                      : "PRAGMA user_version = " + std::to_string(v));
  }
  std::string ColumnCount(const std::string& name, const std::string& table, const std::string& column) {
    return Scalar(name, pg() ? "SELECT count(*) FROM information_schema.columns WHERE table_schema = current_schema() "
                               "AND table_name = '" + table + "' AND column_name = '" + column + "'"
                             : "SELECT count(*) FROM pragma_table_info('" + table + "') WHERE name = '" + column + "'");
  }
  std::string TableCount(const std::string& name, const std::string& table) {
    return Scalar(name, pg() ? "SELECT count(*) FROM pg_tables WHERE schemaname = current_schema() AND tablename = '" +
                                   table + "'"
                             : "SELECT count(*) FROM sqlite_master WHERE name = '" + table + "'");
  }

  TempDir dir_;
  PgServer* server_ = nullptr;
};

INSTANTIATE_TEST_SUITE_P(Backends, StoreTest, ::testing::Values("sqlite", "postgresql"),
                         [](const ::testing::TestParamInfo<std::string>& i) { return i.param; });

TEST_P(StoreTest, OpeningAMissingDatabaseWithoutCreateIsNotFound) {
  const std::string name = Name("none.sqlite");
  Status s = Store::Open(name).status();
  EXPECT_EQ(s.code(), Status::Code::kNotFound) << s.ToString();
  EXPECT_NE(s.message().find(RedactUriPassword(name)), std::string::npos) << s.message();
}

TEST_P(StoreTest, NewDatabaseIsAtTheCurrentSchemaVersion) {
  const std::string name = Name();
  {
    auto store = Create(name);
    ASSERT_TRUE(store);
    EXPECT_EQ(store->schema_version(), kSchemaVersion);
    EXPECT_STREQ(store->backend(), GetParam().c_str());
    EXPECT_TRUE(store->CheckIntegrity().ok());
  }
  EXPECT_EQ(Version(name), std::to_string(kSchemaVersion));
}

TEST(Store, NewFileIsInWalModeAtTheCurrentSchemaVersion) {
  TempDir dir;
  const std::string path = dir.File("t.sqlite");
  {
    auto store = Create(path);
    ASSERT_TRUE(store);
    EXPECT_EQ(store->schema_version(), kSchemaVersion);
    EXPECT_TRUE(store->CheckIntegrity().ok());
  }
  EXPECT_EQ(Pragma(path, "PRAGMA journal_mode"), "wal");
  EXPECT_EQ(Pragma(path, "PRAGMA user_version"), std::to_string(kSchemaVersion));
}

TEST_P(StoreTest, TilesAndTerrainSurviveReopen) {
  const std::string path = Name();
  TerrainInfo written;
  {
    auto store = Create(path);
    written = WriteTerrain(store.get());
  }
  auto store = OpenOrDie(path);
  StatusOr<TerrainInfo> info = store->FindTerrain("slope");
  ASSERT_TRUE(info.ok()) << info.status().ToString();
  EXPECT_EQ(info->grid.nodes_x, 25);
  EXPECT_EQ(info->grid.tile_cells, 8);
  EXPECT_DOUBLE_EQ(info->grid.origin_x, 1000.0);
  EXPECT_DOUBLE_EQ(info->soil_grid_spacing, kDefaultSoilGridSpacing);
  ASSERT_EQ(info->layer_thickness.size(), size_t(kDefaultLayerCount));
  EXPECT_GE(info->soil_depth(), kMinSoilDepth);
  SurfaceTile t;
  ASSERT_TRUE(store->ReadSurfaceTile(TileKey{info->grid.terrain, 2, 1}, &t).ok());
  EXPECT_FLOAT_EQ(t.HeightAt(0, 0), float(Slope(16, 8)));
  EXPECT_FLOAT_EQ(t.HeightAt(8, 8), float(Slope(24, 16)));
  EXPECT_FLOAT_EQ(t.HeightAt(9, 9), float(Slope(24, 16)));  // beyond the edge: the edge node
  EXPECT_EQ(store->ReadSurfaceTile(TileKey{info->grid.terrain, 3, 0}, &t).code(), Status::Code::kNotFound);
  EXPECT_EQ(*store->CountSoilStateTiles(info->grid.terrain), 0);
}

TEST_P(StoreTest, ADuplicateTerrainNameIsRefusedAndNothingChanges) {
  auto store = Create(Name());
  WriteTerrain(store.get());
  TerrainInfo again = MakeInfo("slope", 5, 5, 1.0);
  EXPECT_EQ(store->CreateTerrain(&again).status().code(), Status::Code::kAlreadyExists);
  std::vector<TerrainInfo> all;
  ASSERT_TRUE(store->ListTerrains(&all).ok());
  EXPECT_EQ(all.size(), 1u);
}

TEST_P(StoreTest, ARolledBackImportLeavesNoTrace) {
  auto store = Create(Name());
  ASSERT_TRUE(store->BeginWrite().ok());
  TerrainInfo info = MakeInfo("gone", 9, 9, 1.0, 8);
  ASSERT_TRUE(store->CreateTerrain(&info).ok());
  ASSERT_TRUE(store->PutSurfaceTile(CutSurfaceTile(info.grid, MakeRasters(info.grid, Slope), 0, 0)).ok());
  store->Rollback();
  EXPECT_EQ(store->FindTerrain("gone").status().code(), Status::Code::kNotFound);
  SurfaceTile t;
  EXPECT_EQ(store->ReadSurfaceTile(TileKey{info.grid.terrain, 0, 0}, &t).code(), Status::Code::kNotFound);
}

TEST_P(StoreTest, ACorruptTileIsReportedWithItsTerrainAndTileAndTheRestStillServes) {
  const std::string path = Name();
  TerrainInfo info;
  {
    auto store = Create(path);
    info = WriteTerrain(store.get());
  }
  if (pg()) {  // Flip one byte of tile (1, 0)'s heights behind the store's back.
    bool ok = false;
    server_->Query(path,
                   "UPDATE surface_tile SET payload = set_byte(payload, 100, get_byte(payload, 100) # 4) "
                   "WHERE tx = 1 AND ty = 0",
                   &ok);
    ASSERT_TRUE(ok);
  } else {
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(path.c_str(), &db), SQLITE_OK);
    sqlite3_stmt* st = nullptr;
    sqlite3_prepare_v2(db, "SELECT payload FROM surface_tile WHERE tx = 1 AND ty = 0", -1, &st, nullptr);
    ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
    std::string blob(static_cast<const char*>(sqlite3_column_blob(st, 0)), size_t(sqlite3_column_bytes(st, 0)));
    sqlite3_finalize(st);
    blob[100] = char(blob[100] ^ 0x04);
    sqlite3_prepare_v2(db, "UPDATE surface_tile SET payload = ? WHERE tx = 1 AND ty = 0", -1, &st, nullptr);
    sqlite3_bind_blob(st, 1, blob.data(), int(blob.size()), SQLITE_TRANSIENT);
    ASSERT_EQ(sqlite3_step(st), SQLITE_DONE);
    sqlite3_finalize(st);
    sqlite3_close(db);
  }
  auto store = OpenOrDie(path);
  if (pg()) {  // PostgreSQL's integrity check decodes every payload
    Status check = store->CheckIntegrity();
    EXPECT_EQ(check.code(), Status::Code::kCorruption);
    EXPECT_NE(check.message().find("terrain 'slope' tile (1, 0)"), std::string::npos) << check.message();
  }
  SurfaceTile t;
  Status s = store->ReadSurfaceTile(TileKey{info.grid.terrain, 1, 0}, &t);
  EXPECT_EQ(s.code(), Status::Code::kCorruption);
  EXPECT_NE(s.message().find("terrain 'slope' tile (1, 0)"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("checksum"), std::string::npos) << s.message();

  // Through the engine: a query touching the tile fails as corrupt; others are served.
  TerrainEngine engine(store.get(), EngineOptions{});
  const double bad_x = 1000 + 10.0, good_x = 1000 + 2.0, y = 2000 + 3.0;
  QueryResult r;
  EXPECT_EQ(engine.Query(QueryBatch{info.grid.terrain, &bad_x, &y, 1, kQueryAll}, &r).code(),
            Status::Code::kCorruption);
  ASSERT_TRUE(engine.Query(QueryBatch{info.grid.terrain, &good_x, &y, 1, kQueryAll}, &r).ok());
  EXPECT_NEAR(r.height[0], 50.0 + Slope(2, 3), 1e-5);
}

TEST_P(StoreTest, MigratesAVersionOneDatabaseForward) {
  const std::string path = Name("old.sqlite");
  {
    StoreOptions o;
    o.create_if_missing = true;
    o.target_schema_version = 1;
    auto store = OpenOrDie(path, o);
    ASSERT_EQ(store->schema_version(), 1);
    WriteTerrain(store.get(), "old");
  }
  EXPECT_EQ(Version(path), "1");
  {  // Read-only cannot migrate.
    StoreOptions ro;
    ro.read_only = true;
    EXPECT_EQ(Store::Open(path, ro).status().code(), Status::Code::kFailedPrecondition);
  }
  auto store = OpenOrDie(path);
  EXPECT_EQ(store->schema_version(), kSchemaVersion);
  StatusOr<TerrainInfo> info = store->FindTerrain("old");
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->layer_thickness.size(), size_t(kDefaultLayerCount));  // filled by the migration
  StatusOr<SoilParameters> cl = store->GetSoilClass(info->grid.terrain, Uscs::kCL);
  ASSERT_TRUE(cl.ok()) << cl.status().ToString();
  EXPECT_DOUBLE_EQ(cl->vcc_stress, DefaultSoilParameters(Uscs::kCL).vcc_stress);
  SurfaceTile t;
  EXPECT_TRUE(store->ReadSurfaceTile(TileKey{info->grid.terrain, 0, 0}, &t).ok());
  EXPECT_TRUE(store->CheckIntegrity().ok());
}

TEST_P(StoreTest, RefusesADatabaseFromANewerVersion) {
  const std::string path = Name("new.sqlite");
  Create(path);
  SetVersion(path, 99);
  Status s = Store::Open(path).status();
  EXPECT_EQ(s.code(), Status::Code::kFailedPrecondition);
  EXPECT_NE(s.message().find("99"), std::string::npos);
}

TEST(Store, RefusesAFileThatIsNotADatabase) {
  TempDir dir;
  const std::string path = dir.File("junk.sqlite");
  std::ofstream(path) << "this is not an SQLite database, not even close; it is just text.";
  Status s = Store::Open(path).status();
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find(path), std::string::npos) << s.message();
}

TEST_P(StoreTest, RefusesAnotherProgramsDatabase) {
  const std::string path = Name("other.sqlite");
  if (pg()) {
    const size_t at = path.find("@/") + 2;
    const std::string db = path.substr(at, path.find('?') - at);
    bool ok = false;
    server_->Query(server_->UriFor("postgres"), "CREATE DATABASE " + db, &ok);
    ASSERT_TRUE(ok);
  }
  Scalar(path, "CREATE TABLE accounts(id INTEGER)");
  for (bool create : {false, true}) {
    StoreOptions o;
    o.create_if_missing = create;
    Status s = Store::Open(path, o).status();
    EXPECT_EQ(s.code(), Status::Code::kFailedPrecondition);
    EXPECT_NE(s.message().find("not a vtim terrain database"), std::string::npos) << s.message();
  }
  EXPECT_EQ(TableCount(path, "accounts"), "1");
  EXPECT_EQ(TableCount(path, "meta"), "0") << "nothing was added";
}

TEST_P(StoreTest, FindsOnlyThePatchesThatOverlapABox) {
  auto store = Create(Name());
  TerrainInfo info = WriteTerrain(store.get());
  for (float x0 : {1.0f, 10.0f, 20.0f}) {
    NurbsPatch p;
    p.header = NurbsPatchHeader{1, 1, 2, 2, x0, 1.0f, x0 + 2.0f, 3.0f};
    p.data = {0, 0, 1, 1, 0, 0, 1, 1, 0.1f, 1, 0.1f, 1, 0.1f, 1, 0.1f, 1};
    ASSERT_TRUE(store->AddNurbsPatch(info.grid.terrain, &p).ok());
  }
  std::vector<NurbsPatch> found;
  ASSERT_TRUE(store->FindPatches(info.grid.terrain, LocalBox{9, 0, 21, 8}, &found).ok());
  ASSERT_EQ(found.size(), 2u);
  EXPECT_LT(found[0].id, found[1].id);
  EXPECT_FLOAT_EQ(found[0].header.x_min, 10.0f);
  EXPECT_FLOAT_EQ(found[1].header.x_min, 20.0f);
  ASSERT_TRUE(store->FindPatches(info.grid.terrain, LocalBox{4, 4, 8, 8}, &found).ok());
  EXPECT_TRUE(found.empty());
  EXPECT_EQ(store->FindTerrain("slope")->nurbs_patch_count, 3);
  NurbsPatch bad;
  bad.header = NurbsPatchHeader{1, 1, 2, 2, 5.0f, 1.0f, 4.0f, 3.0f};  // x_max < x_min
  bad.data.assign(16, 1.0f);
  EXPECT_EQ(store->AddNurbsPatch(info.grid.terrain, &bad).code(), Status::Code::kInvalidArgument);
}

TEST_P(StoreTest, SoilGridAndClassesValidateAndRoundTrip) {
  auto store = Create(Name());
  TerrainInfo info = WriteTerrain(store.get());
  const uint32_t id = info.grid.terrain;
  Status shallow = store->SetSoilGrid(id, 0.05, {0.1, 0.1});
  EXPECT_EQ(shallow.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(shallow.message().find("0.6"), std::string::npos) << shallow.message();
  EXPECT_EQ(store->SetSoilGrid(id, 0.0, {0.6}).code(), Status::Code::kInvalidArgument);
  ASSERT_TRUE(store->SetSoilGrid(id, 0.00508, std::vector<double>(24, 0.0254)).ok());
  StatusOr<TerrainInfo> back = store->GetTerrain(id);
  EXPECT_DOUBLE_EQ(back->soil_grid_spacing, 0.00508);
  EXPECT_EQ(back->layer_thickness.size(), 24u);

  SoilParameters p = DefaultSoilParameters(Uscs::kSM);
  p.cohesion = 2500;
  ASSERT_TRUE(store->PutSoilClass(id, Uscs::kSM, p).ok());
  EXPECT_DOUBLE_EQ(store->GetSoilClass(id, Uscs::kSM)->cohesion, 2500);
  p.friction_angle = -1;
  EXPECT_EQ(store->PutSoilClass(id, Uscs::kSM, p).code(), Status::Code::kInvalidArgument);
  EXPECT_DOUBLE_EQ(store->GetSoilClass(id, Uscs::kSM)->friction_angle, DefaultSoilParameters(Uscs::kSM).friction_angle);
}

SoilTile Soil(uint32_t terrain, int tx, float density) {
  SoilTile t;
  t.key = TileKey{terrain, tx, 0};
  t.Resize(4, 3);
  for (SoilNode& n : t.nodes) n = RestingNode(density);
  return t;
}

TEST_P(StoreTest, SnapshotsShareUntouchedTilesAndResetBringsTheirStateBack) {
  const std::string path = Name();
  auto Rows = [&](const std::string& name) { return std::stoll(Scalar(name, "SELECT count(*) FROM soil_tile")); };
  auto store = Create(path);
  const uint32_t id = WriteTerrain(store.get()).grid.terrain;
  const SoilTile a1 = Soil(id, 0, 1300), b1 = Soil(id, 1, 1310);
  ASSERT_TRUE(store->WriteSoilTiles({&a1, &b1}, 1).ok());
  ASSERT_TRUE(store->CreateSnapshot(id, "first").ok());
  EXPECT_EQ(store->CreateSnapshot(id, "first").code(), Status::Code::kAlreadyExists);
  const SoilTile a2 = Soil(id, 0, 1400);  // only tile 0 changes after the snapshot
  ASSERT_TRUE(store->WriteSoilTiles({&a2}, 2).ok());
  EXPECT_EQ(Rows(path), 3) << "the untouched tile is shared, not copied";
  SoilTile got;
  ASSERT_TRUE(store->ReadSoilTile(a1.key, &got).ok());
  EXPECT_FLOAT_EQ(got.nodes[0].density, 1400);
  ASSERT_TRUE(store->ResetToSnapshot(id, "first").ok());
  ASSERT_TRUE(store->ReadSoilTile(a1.key, &got).ok());
  EXPECT_FLOAT_EQ(got.nodes[0].density, 1300);
  ASSERT_TRUE(store->ReadSoilTile(b1.key, &got).ok());
  EXPECT_FLOAT_EQ(got.nodes[0].density, 1310);
  EXPECT_EQ(*store->CountSoilStateTiles(id), 2);
  ASSERT_TRUE(store->ResetToSnapshot(id, kPristineSnapshot).ok());
  EXPECT_EQ(store->ReadSoilTile(a1.key, &got).code(), Status::Code::kNotFound);
  EXPECT_EQ(*store->CountSoilStateTiles(id), 0);
  // "first" still holds its state after a reset to an older snapshot.
  ASSERT_TRUE(store->ResetToSnapshot(id, "first").ok());
  ASSERT_TRUE(store->ReadSoilTile(a1.key, &got).ok());
  EXPECT_FLOAT_EQ(got.nodes[0].density, 1300);
  std::vector<SnapshotInfo> list;
  ASSERT_TRUE(store->ListSnapshots(id, &list).ok());
  ASSERT_EQ(list.size(), 2u);
  EXPECT_EQ(list[0].name, kPristineSnapshot);
  EXPECT_EQ(list[1].name, "first");
  EXPECT_EQ(store->ResetToSnapshot(id, "never").code(), Status::Code::kNotFound);
  EXPECT_TRUE(store->CheckIntegrity().ok());
}

TEST_P(StoreTest, MigratesAVersionThreeDatabaseForwardWithAnEmptySessionTable) {
  const std::string path = Name("v3.sqlite");
  uint32_t id = 0;
  {
    StoreOptions o;
    o.create_if_missing = true;
    o.target_schema_version = 3;
    auto store = OpenOrDie(path, o);
    ASSERT_EQ(store->schema_version(), 3);
    id = WriteTerrain(store.get(), "v3").grid.terrain;
    const SoilTile a = Soil(id, 0, 1320);
    ASSERT_TRUE(store->WriteSoilTiles({&a}, 1).ok());
    EXPECT_EQ(store->RecordSessions({SessionRecord{}}).code(), Status::Code::kFailedPrecondition);
  }
  EXPECT_EQ(Version(path), "3");
  EXPECT_EQ(TableCount(path, "session"), "0");
  auto store = OpenOrDie(path);
  EXPECT_EQ(store->schema_version(), kSchemaVersion);
  EXPECT_EQ(Version(path), std::to_string(kSchemaVersion));
  EXPECT_EQ(Scalar(path, "SELECT count(*) FROM step_tag"), "0");
  EXPECT_EQ(store->LastStepTag("a session").status().code(), Status::Code::kNotFound);
  std::vector<SessionRecord> sessions;
  ASSERT_TRUE(store->ListSessions(id, &sessions).ok());
  EXPECT_TRUE(sessions.empty());
  SoilTile got;  // the soil state of version 3 is untouched
  ASSERT_TRUE(store->ReadSoilTile(TileKey{id, 0, 0}, &got).ok());
  EXPECT_FLOAT_EQ(got.nodes[0].density, 1320);
  EXPECT_TRUE(store->CheckIntegrity().ok());
}

// Schema version 9: soil_tile is a rowid table, so its payloads stay out of the key's
// b-tree (a WITHOUT ROWID table read whole payloads at every seek). Migrating keeps
// every row, versions and reset (NULL) rows too, byte for byte.
TEST(Store, MigrationNineKeepsEverySoilRowAndTakesThePayloadsOutOfTheKeysBTree) {
  TempDir dir;
  const std::string path = dir.File("v8.sqlite");
  const char* rows =
      "SELECT group_concat(r, ';') FROM (SELECT terrain_id || ',' || tx || ',' || ty || ',' || version || ',' || "
      "CASE WHEN payload IS NULL THEN 'NULL' ELSE hex(payload) END AS r FROM soil_tile ORDER BY terrain_id, tx, ty, version)";
  const char* table = "SELECT sql FROM sqlite_master WHERE name = 'soil_tile'";
  uint32_t id = 0;
  std::string before;
  {
    StoreOptions o;
    o.create_if_missing = true;
    o.target_schema_version = 8;
    auto store = OpenOrDie(path, o);
    ASSERT_EQ(store->schema_version(), 8);
    id = WriteTerrain(store.get(), "v8").grid.terrain;
    const SoilTile a1 = Soil(id, 0, 1300), b1 = Soil(id, 1, 1310), a2 = Soil(id, 0, 1400);
    ASSERT_TRUE(store->WriteSoilTiles({&a1, &b1}, 1).ok());
    ASSERT_TRUE(store->CreateSnapshot(id, "first").ok());
    ASSERT_TRUE(store->WriteSoilTiles({&a2}, 2).ok());
    ASSERT_TRUE(store->CreateSnapshot(id, "second").ok());
    ASSERT_TRUE(store->ResetToSnapshot(id, "first").ok());  // NULL rows where a tile had no state then
    const SoilTile c = Soil(id, 2, 1500);
    ASSERT_TRUE(store->WriteSoilTiles({&c}, 3).ok());
    ASSERT_TRUE(store->ResetToSnapshot(id, "second").ok());
    before = Pragma(path, rows);
  }
  ASSERT_NE(Pragma(path, table).find("WITHOUT ROWID"), std::string::npos);
  ASSERT_NE(before.find("NULL"), std::string::npos);
  auto store = OpenOrDie(path);
  ASSERT_EQ(store->schema_version(), kSchemaVersion);
  EXPECT_EQ(Pragma(path, table).find("WITHOUT ROWID"), std::string::npos) << Pragma(path, table);
  EXPECT_TRUE(Pragma(path, rows) == before) << "every row, byte for byte";
  // Read as before: the snapshots' states, and no state at a tile with no row.
  ASSERT_TRUE(store->ResetToSnapshot(id, "first").ok());
  SoilTile got;
  ASSERT_TRUE(store->ReadSoilTile(TileKey{id, 0, 0}, &got).ok());
  EXPECT_FLOAT_EQ(got.nodes[0].density, 1300);
  ASSERT_TRUE(store->ResetToSnapshot(id, "second").ok());
  ASSERT_TRUE(store->ReadSoilTile(TileKey{id, 0, 0}, &got).ok());
  EXPECT_FLOAT_EQ(got.nodes[0].density, 1400);
  EXPECT_EQ(store->ReadSoilTile(TileKey{id, 2, 0}, &got).code(), Status::Code::kNotFound);
  EXPECT_TRUE(store->CheckIntegrity().ok());
}

TEST_P(StoreTest, StepTagsAreWrittenWithTheTilesAndAFailedWriteWritesNone) {
  const std::string path = Name("tags.sqlite");
  uint32_t id = 0;
  {
    auto store = Create(path);
    id = WriteTerrain(store.get(), "tags").grid.terrain;
    const SoilTile a = Soil(id, 0, 1320);
    ASSERT_TRUE(store->WriteSoilTiles({&a}, 5, {StepTag{"s1", 3, 5}, StepTag{"s2", 9, 4}}).ok());
    StatusOr<StepTag> s1 = store->LastStepTag("s1");
    ASSERT_TRUE(s1.ok());
    EXPECT_EQ(s1->sequence, 3u);
    EXPECT_EQ(s1->step, 5u);
    // A write that fails (a tile of no terrain) is rolled back whole: tiles, step and tags.
    SoilTile stray = Soil(id, 0, 1400);
    stray.key.terrain = id + 7;
    EXPECT_FALSE(store->WriteSoilTiles({&a, &stray}, 6, {StepTag{"s1", 4, 6}}).ok());
    EXPECT_EQ(store->LastStepTag("s1")->sequence, 3u);
    EXPECT_EQ(*store->DurableStep(), 5u);
    ASSERT_TRUE(store->WriteSoilTiles({&a}, 7, {StepTag{"s1", 5, 7}}).ok());
  }
  auto store = OpenOrDie(path);
  EXPECT_EQ(store->LastStepTag("s1")->sequence, 5u) << "a session's row is replaced";
  EXPECT_EQ(store->LastStepTag("s2")->step, 4u);
  EXPECT_EQ(store->LastStepTag("s3").status().code(), Status::Code::kNotFound);
}

// SoilParameters::cerruti_form (schema version 6): stored and read back per class; a
// version-5 database's classes read as the project's form, and a database not yet
// migrated refuses the paper's form instead of dropping it.
TEST_P(StoreTest, KeepsASoilClassesCerrutiFormAndMigratesVersionFiveClassesToTheDefault) {
  const std::string path = Name("v5.sqlite");
  uint32_t id = 0;
  SoilParameters paper = DefaultSoilParameters(Uscs::kCL);
  paper.cerruti_form = CerrutiForm::kPaper;
  {
    StoreOptions o;
    o.create_if_missing = true;
    o.target_schema_version = 5;
    auto store = OpenOrDie(path, o);
    id = WriteTerrain(store.get(), "v5").grid.terrain;
    Status refused = store->PutSoilClass(id, Uscs::kCL, paper);
    EXPECT_EQ(refused.code(), Status::Code::kFailedPrecondition);
    EXPECT_NE(refused.message().find("cerruti_form"), std::string::npos) << refused.message();
    SoilParameters p = DefaultSoilParameters(Uscs::kCL);
    p.cohesion = 1234;
    ASSERT_TRUE(store->PutSoilClass(id, Uscs::kCL, p).ok());
  }
  EXPECT_EQ(ColumnCount(path, "soil_class", "cerruti_form"), "0");
  auto store = OpenOrDie(path);
  ASSERT_EQ(store->schema_version(), kSchemaVersion);
  StatusOr<SoilParameters> migrated = store->GetSoilClass(id, Uscs::kCL);
  ASSERT_TRUE(migrated.ok()) << migrated.status().ToString();
  EXPECT_EQ(migrated->cerruti_form, CerrutiForm::kMomentEquilibrium);
  EXPECT_DOUBLE_EQ(migrated->cohesion, 1234);
  paper.cohesion = 1234;
  ASSERT_TRUE(store->PutSoilClass(id, Uscs::kCL, paper).ok());
  EXPECT_EQ(store->GetSoilClass(id, Uscs::kCL)->cerruti_form, CerrutiForm::kPaper);
  std::vector<SoilParameters> classes;
  ASSERT_TRUE(store->ReadSoilClasses(id, &classes).ok());
  EXPECT_EQ(classes[size_t(Uscs::kCL)].cerruti_form, CerrutiForm::kPaper);
  EXPECT_EQ(classes[size_t(Uscs::kSM)].cerruti_form, CerrutiForm::kMomentEquilibrium);
  EXPECT_EQ(Scalar(path, "SELECT cerruti_form FROM soil_class WHERE uscs = " + std::to_string(int(Uscs::kCL))), "1");
  paper.cerruti_form = CerrutiForm(2);
  EXPECT_EQ(store->PutSoilClass(id, Uscs::kCL, paper).code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(store->GetSoilClass(id, Uscs::kCL)->cerruti_form, CerrutiForm::kPaper);
  EXPECT_TRUE(store->CheckIntegrity().ok());
}

// Version 7 (issue 14): a terrain says how its base grid is interpolated, how far its
// served extent reaches beyond its outer nodes, and which nodes were filled. Terrains
// of an older database stay as they were served (bicubic, no margin, all measured); an
// older database cannot keep the new kinds.
TEST_P(StoreTest, MigratesAVersionSixDatabaseForwardKeepingItsTerrainsAsServed) {
  const std::string path = Name("v6.sqlite");
  {
    StoreOptions o;
    o.create_if_missing = true;
    o.target_schema_version = 6;
    auto store = OpenOrDie(path, o);
    ASSERT_EQ(store->schema_version(), 6);
    WriteTerrain(store.get(), "v4");
    TerrainInfo road = MakeInfo("road", 9, 9, 0.5, 8);
    road.grid.interpolation = BaseInterpolation::kBilinear;
    const StatusOr<uint32_t> refused = store->CreateTerrain(&road);
    EXPECT_EQ(refused.status().code(), Status::Code::kFailedPrecondition) << refused.status().ToString();
    TerrainInfo dem = MakeInfo("dem", 9, 9, 0.5, 8);
    dem.grid.edge_margin = 0.25;
    EXPECT_EQ(store->CreateTerrain(&dem).status().code(), Status::Code::kFailedPrecondition);
    EXPECT_EQ(store->PutFilledNodes(TileKey{1, 0, 0}, {1}).code(), Status::Code::kFailedPrecondition);
  }
  EXPECT_EQ(TableCount(path, "filled_node"), "0");
  auto store = OpenOrDie(path);
  EXPECT_EQ(store->schema_version(), kSchemaVersion);
  EXPECT_EQ(Version(path), std::to_string(kSchemaVersion));
  StatusOr<TerrainInfo> old = store->FindTerrain("v4");
  ASSERT_TRUE(old.ok()) << old.status().ToString();
  EXPECT_EQ(old->grid.interpolation, BaseInterpolation::kBicubic);
  EXPECT_EQ(old->grid.edge_margin, 0.0);
  EXPECT_EQ(old->filled_nodes, 0);
  std::vector<uint8_t> bits = {9};
  ASSERT_TRUE(store->ReadFilledNodes(TileKey{old->grid.terrain, 0, 0}, &bits).ok());
  EXPECT_TRUE(bits.empty());
  TerrainInfo road = MakeInfo("road", 9, 9, 0.5, 8);
  road.grid.interpolation = BaseInterpolation::kBilinear;
  ASSERT_TRUE(store->CreateTerrain(&road).ok());
  TerrainInfo dem = MakeInfo("dem", 9, 9, 0.5, 8);
  dem.grid.edge_margin = 0.25;
  dem.filled_nodes = 2;
  ASSERT_TRUE(store->CreateTerrain(&dem).ok());
  const std::vector<uint8_t> mask = {0x05, 0x00, 0x80};
  ASSERT_TRUE(store->PutFilledNodes(TileKey{dem.grid.terrain, 0, 0}, mask).ok());
  // Out of bounds: a margin beyond half a cell, more filled nodes than nodes.
  TerrainInfo wide = MakeInfo("wide", 9, 9, 0.5, 8);
  wide.grid.edge_margin = 0.3;
  EXPECT_EQ(store->CreateTerrain(&wide).status().code(), Status::Code::kInvalidArgument);
  wide.grid.edge_margin = 0;
  wide.filled_nodes = 82;
  EXPECT_EQ(store->CreateTerrain(&wide).status().code(), Status::Code::kInvalidArgument);
  store.reset();
  StoreOptions ro;
  ro.read_only = true;
  store = OpenOrDie(path, ro);
  EXPECT_EQ(store->FindTerrain("road")->grid.interpolation, BaseInterpolation::kBilinear);
  EXPECT_EQ(store->FindTerrain("v4")->grid.interpolation, BaseInterpolation::kBicubic);
  StatusOr<TerrainInfo> back = store->FindTerrain("dem");
  ASSERT_TRUE(back.ok());
  EXPECT_EQ(back->grid.edge_margin, 0.25);
  EXPECT_EQ(back->filled_nodes, 2);
  ASSERT_TRUE(store->ReadFilledNodes(TileKey{back->grid.terrain, 0, 0}, &bits).ok());
  EXPECT_EQ(bits, mask);
  EXPECT_TRUE(FilledNodeBit(bits, 8, 0, 0));
  EXPECT_FALSE(FilledNodeBit(bits, 8, 1, 0));
  EXPECT_TRUE(FilledNodeBit(bits, 8, 2, 0));
  EXPECT_TRUE(FilledNodeBit(bits, 8, 5, 2));  // bit 23 = 2 * 9 + 5
  EXPECT_FALSE(FilledNodeBit(bits, 8, 8, 8));  // beyond the stored bytes: measured
  ASSERT_TRUE(store->ReadFilledNodes(TileKey{back->grid.terrain, 1, 0}, &bits).ok());
  EXPECT_TRUE(bits.empty());
  EXPECT_TRUE(store->CheckIntegrity().ok());
}

// The soil_class table of a new database has exactly the columns of
// kSoilClassColumns, in its order, after its three key columns: a row added to the
// list without its column in the backend's migrations (or the other way) fails here.
TEST_P(StoreTest, SoilClassColumnsAreTheList) {
  const std::string path = Name("columns.sqlite");
  ASSERT_TRUE(Create(path));
  const std::string keys = "'terrain_id', 'uscs', 'code'";
  const std::string columns =
      pg() ? Scalar(path, "SELECT string_agg(column_name, ', ' ORDER BY ordinal_position) FROM "
                          "information_schema.columns WHERE table_schema = current_schema() AND "
                          "table_name = 'soil_class' AND column_name NOT IN (" + keys + ")")
           : Scalar(path, "SELECT group_concat(name, ', ') FROM (SELECT name FROM pragma_table_info('soil_class') "
                          "WHERE name NOT IN (" + keys + ") ORDER BY cid)");
  EXPECT_EQ(columns, SoilClassColumnNames(kSchemaVersion));
  EXPECT_EQ(SoilClassColumnCount(kSchemaVersion), int(std::size(kSoilClassColumns)));
}

// Each column alone changed from the class's default comes back from both reads
// (GetSoilClass, ReadSoilClasses) with every other column unchanged: a store that
// drops a column or binds two in each other's places fails here.
TEST_P(StoreTest, EverySoilClassColumnRoundTripsAlone) {
  const std::string path = Name("soil_columns.sqlite");
  auto store = Create(path);
  const uint32_t id = WriteTerrain(store.get(), "columns").grid.terrain;
  for (const SoilClassColumn& column : kSoilClassColumns) {
    SCOPED_TRACE(column.name);
    SoilParameters p = DefaultSoilParameters(Uscs::kCL);
    const double was = column.get(p);
    bool changed = false;
    for (double v : column.integer ? std::vector<double>{was == 0 ? 1.0 : 0.0}
                                   : std::vector<double>{was * 1.01, was * 0.99, was + 1e-3}) {
      SoilParameters q = p;
      column.set(&q, v);
      if (column.get(q) != was && q.Validate().ok()) {
        p = q;
        changed = true;
        break;
      }
    }
    ASSERT_TRUE(changed) << "no valid value other than the default";
    ASSERT_TRUE(store->PutSoilClass(id, Uscs::kCL, p).ok());
    StatusOr<SoilParameters> got = store->GetSoilClass(id, Uscs::kCL);
    ASSERT_TRUE(got.ok()) << got.status().ToString();
    std::vector<SoilParameters> all;
    ASSERT_TRUE(store->ReadSoilClasses(id, &all).ok());
    for (const SoilClassColumn& c : kSoilClassColumns) {
      EXPECT_EQ(c.get(*got), c.get(p)) << c.name << " read by GetSoilClass";
      EXPECT_EQ(c.get(all[size_t(Uscs::kCL)]), c.get(p)) << c.name << " read by ReadSoilClasses";
    }
  }
}

// Schema version 8 keeps OpenCRG roads in their own frame (road_block). A version 7
// file refuses road blocks, migrates forward with its terrains answered as before (no
// block), and then keeps them; a stored block is checked before it is read.
TEST_P(StoreTest, RoadBlocksComeWithVersionEightAndAreCheckedWhenRead) {
  const std::string path = Name("v7.sqlite");
  RoadGrid road;
  road.rows = 3;
  road.cols = 2;
  road.x = {1, 2, 3};
  road.y = {1, 1, 1};
  road.v = {-0.5, 0.5};
  road.z = {0, 0.1, 0.2, 0.3, 0.4, 0.5};
  uint32_t id = 0;
  {
    StoreOptions o;
    o.create_if_missing = true;
    o.target_schema_version = 7;
    auto store = OpenOrDie(path, o);
    id = WriteTerrain(store.get(), "v7").grid.terrain;
    TerrainGrid g;
    g.spacing = 0.5;
    g.nodes_x = g.nodes_y = 9;
    g.tile_cells = 8;
    const std::vector<TileRoadBlock> blocks = CutRoadBlocks(road, g);
    ASSERT_EQ(blocks.size(), 1u);
    EXPECT_EQ(store->PutRoadBlock(TileKey{id, 0, 0}, blocks[0].block).code(), Status::Code::kFailedPrecondition);
  }
  EXPECT_EQ(TableCount(path, "road_block"), "0");
  auto store = OpenOrDie(path);
  EXPECT_EQ(store->schema_version(), kSchemaVersion);
  std::vector<float> block = {1.0f};
  ASSERT_TRUE(store->ReadRoadBlock(TileKey{id, 0, 0}, &block).ok());
  EXPECT_TRUE(block.empty());  // a terrain of before: no road block
  TerrainGrid g;
  g.spacing = 0.5;
  g.nodes_x = g.nodes_y = 9;
  g.tile_cells = 8;
  const std::vector<float> cut = CutRoadBlocks(road, g)[0].block;
  ASSERT_TRUE(store->PutRoadBlock(TileKey{id, 0, 0}, cut).ok());
  ASSERT_TRUE(store->ReadRoadBlock(TileKey{id, 0, 0}, &block).ok());
  EXPECT_EQ(block, cut);
  ASSERT_TRUE(store->ReadRoadBlock(TileKey{id, 1, 0}, &block).ok());
  EXPECT_TRUE(block.empty());
  // Not a block: refused before anything is written.
  std::vector<float> bad = cut;
  bad[2] = 1e9f;  // words
  EXPECT_EQ(store->PutRoadBlock(TileKey{id, 1, 0}, bad).code(), Status::Code::kCorruption);
  // A stored row that fails its checks: Corruption naming terrain and tile.
  store.reset();
  Scalar(path, pg() ? "UPDATE road_block SET payload = substring(payload from 1 for 40)"
                    : "UPDATE road_block SET payload = substr(payload, 1, 40)");
  store = OpenOrDie(path);
  const Status s = store->ReadRoadBlock(TileKey{id, 0, 0}, &block);
  EXPECT_EQ(s.code(), Status::Code::kCorruption) << s.ToString();
  EXPECT_NE(s.message().find("tile (0, 0)"), std::string::npos) << s.ToString();
}

TEST_P(StoreTest, SessionRecordsAreReplacedByIdAndListedByTerrain) {
  const std::string path = Name();
  auto store = Create(path);
  const uint32_t a = WriteTerrain(store.get(), "a").grid.terrain;
  const uint32_t b = WriteTerrain(store.get(), "b").grid.terrain;
  SessionRecord open{"s-1", a, "truck", "2026-12-12T10:00:00Z", "", "", 5, 4, 12.5};
  SessionRecord other{"s-2", b, "quad", "2026-12-12T10:00:01Z", "2026-12-12T10:05:00Z", "expired", 2, 4, 1.0};
  ASSERT_TRUE(store->RecordSessions({open, other}).ok());
  open.steps = 9;
  open.energy = 20.25;
  open.closed_utc = "2026-12-12T10:10:00Z";
  open.end_reason = "closed";
  ASSERT_TRUE(store->RecordSessions({open}).ok());
  std::vector<SessionRecord> list;
  ASSERT_TRUE(store->ListSessions(a, &list).ok());
  ASSERT_EQ(list.size(), 1u);
  EXPECT_EQ(list[0].id, "s-1");
  EXPECT_EQ(list[0].client_name, "truck");
  EXPECT_EQ(list[0].steps, 9);
  EXPECT_EQ(list[0].wheels, 4);
  EXPECT_DOUBLE_EQ(list[0].energy, 20.25);
  EXPECT_EQ(list[0].closed_utc, "2026-12-12T10:10:00Z");
  EXPECT_EQ(list[0].end_reason, "closed");
  // An open session is stored with NULL close fields, and read back empty.
  EXPECT_EQ(Scalar(path, "SELECT count(*) FROM session WHERE closed_utc IS NULL"), "0");
  SessionRecord half{"s-3", a, "", "2026-12-12T11:00:00Z", "", "", 0, 0, 0};
  ASSERT_TRUE(store->RecordSessions({half}).ok());
  EXPECT_EQ(Scalar(path, "SELECT count(*) FROM session WHERE closed_utc IS NULL AND end_reason IS NULL"), "1");
  // A record for no terrain is refused whole: the good one beside it is not written.
  SessionRecord orphan{"s-4", 999, "", "2026-12-12T12:00:00Z", "", "", 0, 0, 0};
  SessionRecord fine{"s-5", a, "", "2026-12-12T12:00:00Z", "", "", 0, 0, 0};
  EXPECT_FALSE(store->RecordSessions({fine, orphan}).ok());
  ASSERT_TRUE(store->ListSessions(a, &list).ok());
  EXPECT_EQ(list.size(), 2u);
}

TEST_P(StoreTest, SoilTilesAreReadAtASnapshotsVersion) {
  auto store = Create(Name());
  const uint32_t id = WriteTerrain(store.get()).grid.terrain;
  const SoilTile a1 = Soil(id, 0, 1300);
  ASSERT_TRUE(store->WriteSoilTiles({&a1}, 1).ok());
  ASSERT_TRUE(store->CreateSnapshot(id, "one").ok());
  const SoilTile a2 = Soil(id, 0, 1400), b2 = Soil(id, 1, 1410);
  ASSERT_TRUE(store->WriteSoilTiles({&a2, &b2}, 2).ok());
  const int64_t one = *store->SoilVersion(id, "one"), now = *store->SoilVersion(id, kCurrentState);
  EXPECT_EQ(*store->SoilVersion(id, kPristineSnapshot), 0);
  EXPECT_LT(one, now);
  EXPECT_EQ(store->SoilVersion(id, "two").status().code(), Status::Code::kNotFound);
  std::vector<TileKey> keys;
  ASSERT_TRUE(store->ListSoilTiles(id, one, &keys).ok());
  ASSERT_EQ(keys.size(), 1u);
  EXPECT_EQ(keys[0].tx, 0);
  ASSERT_TRUE(store->ListSoilTiles(id, now, &keys).ok());
  EXPECT_EQ(keys.size(), 2u);
  ASSERT_TRUE(store->ListSoilTiles(id, 0, &keys).ok());
  EXPECT_TRUE(keys.empty());
  SoilTile got;
  ASSERT_TRUE(store->ReadSoilTileAt(a1.key, one, &got).ok());
  EXPECT_FLOAT_EQ(got.nodes[0].density, 1300);
  ASSERT_TRUE(store->ReadSoilTileAt(a1.key, now, &got).ok());
  EXPECT_FLOAT_EQ(got.nodes[0].density, 1400);
  EXPECT_EQ(store->ReadSoilTileAt(b2.key, one, &got).code(), Status::Code::kNotFound);
  // After a reset to pristine, the present state lists nothing; "one" still has its tile.
  ASSERT_TRUE(store->ResetToSnapshot(id, kPristineSnapshot).ok());
  ASSERT_TRUE(store->ListSoilTiles(id, *store->SoilVersion(id, kCurrentState), &keys).ok());
  EXPECT_TRUE(keys.empty());
  ASSERT_TRUE(store->ListSoilTiles(id, one, &keys).ok());
  EXPECT_EQ(keys.size(), 1u);
}

TEST_P(StoreTest, AReadOnlyStoreRefusesWrites) {
  const std::string path = Name();
  Create(path);
  StoreOptions ro;
  ro.read_only = true;
  auto store = OpenOrDie(path, ro);
  TerrainInfo info = MakeInfo("x", 5, 5, 1.0);
  EXPECT_EQ(store->CreateTerrain(&info).status().code(), Status::Code::kFailedPrecondition);
  EXPECT_EQ(store->CheckWritable().code(), Status::Code::kFailedPrecondition);
}

TEST_P(StoreTest, ASecondWriterIsRefusedNamingTheHolderAndReadersAreNot) {
  const std::string path = Name();
  auto first = Create(path);
  ASSERT_TRUE(first);
  WriteTerrain(first.get());
  Status second = Store::Open(path).status();
  EXPECT_EQ(second.code(), Status::Code::kFailedPrecondition) << second.ToString();
  EXPECT_NE(second.message().find("pid " + std::to_string(getpid())), std::string::npos) << second.message();
  StoreOptions ro;
  ro.read_only = true;
  auto reader = OpenOrDie(path, ro);
  ASSERT_TRUE(reader);
  EXPECT_TRUE(reader->FindTerrain("slope").ok());
  first.reset();  // the lock goes with the writer
  EXPECT_TRUE(Store::Open(path).ok());
}

TEST_P(StoreTest, StoredRowsRoundTripByteForByte) {
  const std::string path = Name();
  auto store = Create(path);
  const uint32_t id = WriteTerrain(store.get()).grid.terrain;
  const SoilTile a1 = Soil(id, 0, 1300);
  ASSERT_TRUE(store->WriteSoilTiles({&a1}, 7).ok());
  ASSERT_TRUE(store->CreateSnapshot(id, "one").ok());
  ASSERT_TRUE(store->ResetToSnapshot(id, kPristineSnapshot).ok());  // a row without payload
  std::vector<StoredTile> soil, surface;
  ASSERT_TRUE(store->ScanTiles(id, TileTable::kSoil, [&](const StoredTile& t) {
    soil.push_back(t);
    return Status::Ok();
  }).ok());
  ASSERT_TRUE(store->ScanTiles(id, TileTable::kSurface, [&](const StoredTile& t) {
    surface.push_back(t);
    return Status::Ok();
  }).ok());
  ASSERT_EQ(soil.size(), 2u);
  EXPECT_TRUE(soil[0].has_payload);
  EXPECT_EQ(soil[0].payload, EncodeSoilTile(a1));
  EXPECT_FALSE(soil[1].has_payload);
  EXPECT_GT(soil[1].version, soil[0].version);
  ASSERT_EQ(surface.size(), 6u);
  EXPECT_EQ(surface[1].tx, 1);  // ordered by ty, then tx

  // Into a second database, where the terrain gets the same id: the payloads name it.
  const std::string other = Name("other.sqlite");
  auto dest = Create(other);
  ASSERT_TRUE(dest);
  TerrainInfo copy = MakeInfo("slope", 25, 17, 1.0, 8);
  ASSERT_TRUE(dest->CreateTerrain(&copy).ok());
  const uint32_t c = copy.grid.terrain;
  ASSERT_EQ(c, id);
  ASSERT_TRUE(dest->PutStoredTiles(c, TileTable::kSoil, soil).ok());
  ASSERT_TRUE(dest->PutStoredTiles(c, TileTable::kSurface, surface).ok());
  ASSERT_TRUE(dest->PutSnapshotRecord(c, SnapshotInfo{"one", *store->SoilVersion(id, "one"), "2026-12-21T10:00:00Z"})
                  .ok());
  ASSERT_TRUE(dest->SetSoilVersion(c, *store->SoilVersion(id, kCurrentState)).ok());
  SoilTile got;
  EXPECT_EQ(dest->ReadSoilTile(TileKey{c, 0, 0}, &got).code(), Status::Code::kNotFound) << "reset to pristine";
  ASSERT_TRUE(dest->ReadSoilTileAt(TileKey{c, 0, 0}, *dest->SoilVersion(c, "one"), &got).ok());
  EXPECT_FLOAT_EQ(got.nodes[0].density, 1300);
  SurfaceTile a, b;
  ASSERT_TRUE(store->ReadSurfaceTile(TileKey{id, 2, 1}, &a).ok());
  ASSERT_TRUE(dest->ReadSurfaceTile(TileKey{c, 2, 1}, &b).ok());
  EXPECT_EQ(a.height, b.height);
  std::vector<SnapshotInfo> snaps;
  ASSERT_TRUE(dest->ListSnapshots(c, &snaps).ok());
  ASSERT_EQ(snaps.size(), 2u);
  EXPECT_EQ(snaps[1].created_utc, "2026-12-21T10:00:00Z");
  std::vector<StoredTile> back;
  ASSERT_TRUE(dest->ScanTiles(c, TileTable::kSoil, [&](const StoredTile& t) {
    back.push_back(t);
    return Status::Ok();
  }).ok());
  ASSERT_EQ(back.size(), soil.size());
  EXPECT_EQ(back[0].payload, soil[0].payload);
  EXPECT_FALSE(back[1].has_payload);
  EXPECT_EQ(store->SetSoilVersion(999, 3).code(), Status::Code::kNotFound);
  EXPECT_EQ(*store->DurableStep(), 7u);
}

// Filled-node masks as stored rows (TileTable::kFilledNodes: the bits, version 0) and
// the step tags as listed: what vtim-import copy reads from one store and writes into
// another.
TEST_P(StoreTest, FilledNodeRowsAndStepTagsRoundTripAsStored) {
  auto store = Create(Name());
  const uint32_t id = WriteTerrain(store.get()).grid.terrain;
  const std::vector<uint8_t> m10 = {0x03, 0x00, 0xff}, m01 = {0x80};
  ASSERT_TRUE(store->PutFilledNodes(TileKey{id, 1, 0}, m10).ok());
  ASSERT_TRUE(store->PutFilledNodes(TileKey{id, 0, 1}, m01).ok());
  const SoilTile a = Soil(id, 0, 1300);
  ASSERT_TRUE(store->WriteSoilTiles({&a}, 9, {StepTag{"zeta", 4, 9}, StepTag{"alpha", 1, 8}}).ok());
  std::vector<StoredTile> rows;
  ASSERT_TRUE(store->ScanTiles(id, TileTable::kFilledNodes, [&](const StoredTile& t) {
    rows.push_back(t);
    return Status::Ok();
  }).ok());
  ASSERT_EQ(rows.size(), 2u);
  EXPECT_EQ(rows[0].tx, 1);  // (1, 0) before (0, 1): by ty, then tx
  EXPECT_EQ(rows[0].payload, std::string(m10.begin(), m10.end()));
  EXPECT_EQ(rows[1].payload, std::string(m01.begin(), m01.end()));
  std::vector<StepTag> tags;
  ASSERT_TRUE(store->ListStepTags(&tags).ok());
  ASSERT_EQ(tags.size(), 2u);
  EXPECT_EQ(tags[0].session, "alpha");
  EXPECT_EQ(tags[1].sequence, 4u);
  EXPECT_EQ(tags[1].step, 9u);

  auto dest = Create(Name("other.sqlite"));
  ASSERT_TRUE(dest);
  TerrainInfo copy = MakeInfo("slope", 25, 17, 1.0, 8);
  ASSERT_TRUE(dest->CreateTerrain(&copy).ok());
  ASSERT_TRUE(dest->PutStoredTiles(copy.grid.terrain, TileTable::kFilledNodes, rows).ok());
  std::vector<uint8_t> bits;
  ASSERT_TRUE(dest->ReadFilledNodes(TileKey{copy.grid.terrain, 1, 0}, &bits).ok());
  EXPECT_EQ(bits, m10);
  ASSERT_TRUE(dest->ReadFilledNodes(TileKey{copy.grid.terrain, 1, 1}, &bits).ok());
  EXPECT_TRUE(bits.empty());
  ASSERT_TRUE(dest->WriteSoilTiles({}, 9, tags).ok());
  std::vector<StepTag> back;
  ASSERT_TRUE(dest->ListStepTags(&back).ok());
  ASSERT_EQ(back.size(), 2u);
  EXPECT_EQ(back[1].session, "zeta");
  EXPECT_EQ(dest->LastStepTag("alpha")->step, 8u);

  // A database before schema 7 has no masks to give, and takes none.
  auto old = [&] {
    StoreOptions o;
    o.create_if_missing = true;
    o.target_schema_version = 6;
    return OpenOrDie(Name("six.sqlite"), o);
  }();
  ASSERT_TRUE(old);
  const uint32_t o = WriteTerrain(old.get()).grid.terrain;
  EXPECT_EQ(old->PutStoredTiles(o, TileTable::kFilledNodes, rows).code(), Status::Code::kFailedPrecondition);
  int seen = 0;
  ASSERT_TRUE(old->ScanTiles(o, TileTable::kFilledNodes, [&](const StoredTile&) {
    ++seen;
    return Status::Ok();
  }).ok());
  EXPECT_EQ(seen, 0);
}

// A writer whose connection ends (a server restart, a network cut, an administrator's
// pg_terminate_backend) has lost its advisory lock: it must not write again, even if
// libpqxx could connect again, since another writer may have the database by then.
TEST(PostgresStore, AWriterWhoseConnectionEndedWritesNothingMore) {
  VTIM_REQUIRE_POSTGRES(pg);
  const std::string uri = pg->NewDatabaseUri("cut");
  StoreOptions o;
  o.create_if_missing = true;
  StatusOr<std::unique_ptr<Store>> first = Store::Open(uri, o);
  ASSERT_TRUE(first.ok()) << first.status().ToString();
  TerrainInfo info = WriteTerrain(first->get());
  bool ok = false;
  pg->Query(uri,
            "SELECT pg_terminate_backend(pid) FROM pg_stat_activity WHERE datname = current_database() AND "
            "application_name LIKE 'vtim pid %'",
            &ok);
  ASSERT_TRUE(ok);
  StatusOr<std::unique_ptr<Store>> second = Store::Open(uri);
  ASSERT_TRUE(second.ok()) << "the lock ended with the connection: " << second.status().ToString();
  const SoilTile t = [&] {
    SoilTile s;
    s.key = TileKey{info.grid.terrain, 0, 0};
    s.Resize(4, 3);
    for (SoilNode& n : s.nodes) n = RestingNode(1300);
    return s;
  }();
  Status w = (*first)->WriteSoilTiles({&t}, 5);
  EXPECT_FALSE(w.ok());
  EXPECT_FALSE((*first)->WriteSoilTiles({&t}, 6).ok()) << "and not after trying again either";
  EXPECT_FALSE((*first)->CheckWritable().ok());
  EXPECT_EQ(*(*second)->CountSoilStateTiles(info.grid.terrain), 0);
  EXPECT_EQ(*(*second)->DurableStep(), 0u);
  EXPECT_TRUE((*second)->WriteSoilTiles({&t}, 7).ok());
}

// An empty PostgreSQL database (made by createdb) is not a terrain database until a
// store made with create gives it the schema: opened without, it is NotFound.
TEST(PostgresStore, AnEmptyDatabaseIsNotFoundUntilCreateGivesItTheSchema) {
  VTIM_REQUIRE_POSTGRES(pg);
  const std::string uri = pg->NewDatabaseUri("empty");
  const size_t at = uri.find("@/") + 2;
  bool ok = false;
  pg->Query(pg->UriFor("postgres"), "CREATE DATABASE " + uri.substr(at, uri.find('?') - at), &ok);
  ASSERT_TRUE(ok);
  StoreOptions ro;
  ro.read_only = true;
  for (const StoreOptions& o : {StoreOptions{}, ro}) {
    Status s = Store::Open(uri, o).status();
    EXPECT_EQ(s.code(), Status::Code::kNotFound) << s.ToString();
    EXPECT_NE(s.message().find("holds no vtim terrain tables"), std::string::npos) << s.message();
  }
  EXPECT_EQ(pg->Query(uri, "SELECT count(*) FROM pg_tables WHERE schemaname = 'public'"), "0");
  StoreOptions create;
  create.create_if_missing = true;
  EXPECT_TRUE(Store::Open(uri, create).ok());
  EXPECT_EQ(pg->Query(uri, "SELECT value FROM meta WHERE key = 'schema_version'"), std::to_string(kSchemaVersion));
}

// A store's connection ends when the store does (pqxx 6 closes a connection only
// when it is deleted as its own type): a server or tool that opens and closes stores
// does not pile up PostgreSQL backends, nor keep a writer's lock past its store.
TEST(PostgresStore, AClosedStoreLeavesNoConnectionBehind) {
  VTIM_REQUIRE_POSTGRES(pg);
  const std::string uri = pg->NewDatabaseUri("closed");
  const std::string db = uri.substr(uri.find("@/") + 2, uri.find('?') - uri.find("@/") - 2);
  const std::string count =
      "SELECT count(*) FROM pg_stat_activity WHERE datname = '" + db + "' AND pid <> pg_backend_pid()";
  for (bool read_only : {false, true}) {
    {
      StoreOptions o;
      o.create_if_missing = !read_only;
      o.read_only = read_only;
      auto store = OpenOrDie(uri, o);
      ASSERT_TRUE(store);
      EXPECT_EQ(pg->Query(pg->UriFor("postgres"), count), "1") << "the store's own connection";
    }
    // The server ends a backend just after its client has gone.
    std::string left;
    for (int i = 0; i < 100 && (left = pg->Query(pg->UriFor("postgres"), count)) != "0"; ++i) {
      usleep(20000);
    }
    EXPECT_EQ(left, "0") << (read_only ? "a reader's" : "a writer's") << " connection outlived its store";
  }
}

// The first primitive of several servers on one terrain (docs/ARCHITECTURE.md,
// "Several servers, one terrain"): shared writers coexist, an exclusive one is
// refused beside them; a soil tile is owned by one connection at a time, a claim of
// a tile owned elsewhere names the owner, and the ownership ends when the owner
// gives the tile back, closes its store, or loses its connection.
TEST(PostgresStore, ATileIsOwnedByOneConnectionAtATimeAndFreedWhenItEnds) {
  VTIM_REQUIRE_POSTGRES(pg);
  const std::string uri = pg->NewDatabaseUri("owners");
  uint32_t id = 0;
  {
    auto store = Create(uri);
    ASSERT_TRUE(store);
    id = WriteTerrain(store.get()).grid.terrain;
  }
  StoreOptions shared;
  shared.shared_writer = true;
  auto a = OpenOrDie(uri, shared), b = OpenOrDie(uri, shared);
  ASSERT_TRUE(a && b) << "shared writers coexist";
  const Status exclusive = Store::Open(uri).status();
  EXPECT_EQ(exclusive.code(), Status::Code::kFailedPrecondition) << exclusive.ToString();
  EXPECT_NE(exclusive.message().find("another writer"), std::string::npos) << exclusive.message();

  const TileKey t12{id, 1, 2}, t22{id, 2, 2}, t33{id, 3, 3};
  ASSERT_TRUE(a->ClaimTile(t12).ok());
  ASSERT_TRUE(a->ClaimTile(t12).ok()) << "claiming an owned tile again";
  const Status taken = b->ClaimTile(t12);
  EXPECT_EQ(taken.code(), Status::Code::kFailedPrecondition) << taken.ToString();
  EXPECT_NE(taken.message().find("tile (1, 2)"), std::string::npos) << taken.message();
  EXPECT_NE(taken.message().find("owned by 'vtim pid " + std::to_string(getpid())), std::string::npos)
      << taken.message();
  EXPECT_TRUE(b->ClaimTile(t22).ok()) << "another tile is free";
  EXPECT_EQ(a->ClaimTile(t22).code(), Status::Code::kFailedPrecondition);

  // Given back: the other may take it.
  ASSERT_TRUE(a->ReleaseTile(t12).ok());
  EXPECT_TRUE(b->ClaimTile(t12).ok());
  EXPECT_EQ(a->ClaimTile(t12).code(), Status::Code::kFailedPrecondition);
  // A closed store's tiles are free.
  b.reset();
  EXPECT_TRUE(a->ClaimTile(t12).ok());
  EXPECT_TRUE(a->ClaimTile(t22).ok());

  // A connection that ends (a killed server's) takes its tiles' ownership with it,
  // and that store writes nothing more.
  auto c = OpenOrDie(uri, shared);
  ASSERT_TRUE(c);
  ASSERT_TRUE(c->ClaimTile(t33).ok());
  EXPECT_EQ(a->ClaimTile(t33).code(), Status::Code::kFailedPrecondition);
  EXPECT_EQ(pg->Query(uri, "SELECT count(pg_terminate_backend(pid)) FROM pg_locks WHERE locktype = 'advisory' "
                           "AND objsubid = 2 AND objid = " + std::to_string((3 << 16) | 3)),
            "1");
  Status freed = a->ClaimTile(t33);
  for (int i = 0; i < 100 && !freed.ok(); ++i) {
    usleep(20000);
    freed = a->ClaimTile(t33);
  }
  EXPECT_TRUE(freed.ok()) << freed.ToString();
  EXPECT_FALSE(c->ClaimTile(TileKey{id, 0, 0}).ok()) << "its connection ended";
  const SoilTile late = Soil(id, 0, 1300);
  EXPECT_EQ(c->WriteSoilTiles({&late}, 3).code(), Status::Code::kFailedPrecondition);

  EXPECT_EQ(a->ClaimTile(TileKey{id, 65536, 0}).code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(a->ClaimTile(TileKey{id, 0, -1}).code(), Status::Code::kInvalidArgument);
  // An exclusive writer (an import, a lone server) keeps shared ones out.
  a.reset();
  c.reset();
  auto lone = OpenOrDie(uri);
  ASSERT_TRUE(lone);
  EXPECT_EQ(Store::Open(uri, shared).status().code(), Status::Code::kFailedPrecondition);
  EXPECT_TRUE(lone->ClaimTile(t33).ok()) << "a lone writer owns every tile";
}

// Shared writers number their steps from blocks of the sequence step_block: disjoint
// between writers, above the durable step a lone writer left, and the durable step
// row keeps the largest any shared writer wrote. A refused claim names the owner.
TEST(PostgresStore, SharedWritersNumberStepsFromDisjointBlocksAboveTheDurableStep) {
  VTIM_REQUIRE_POSTGRES(pg);
  const std::string uri = pg->NewDatabaseUri("blocks");
  uint32_t id = 0;
  {
    auto lone = Create(uri);
    ASSERT_TRUE(lone);
    id = WriteTerrain(lone.get()).grid.terrain;
    const SoilTile t = Soil(id, 0, 1300);
    ASSERT_TRUE(lone->WriteSoilTiles({&t}, 10000).ok());  // a lone server's steps went to 10000
    uint64_t first = 0, last = 0;
    EXPECT_EQ(lone->ReserveStepNumbers(&first, &last).code(), Status::Code::kUnimplemented);
    EXPECT_FALSE(lone->SharesSoilTiles());
  }
  StoreOptions shared;
  shared.shared_writer = true;
  auto a = OpenOrDie(uri, shared), b = OpenOrDie(uri, shared);
  ASSERT_TRUE(a && b);
  EXPECT_TRUE(a->SharesSoilTiles());
  uint64_t a0 = 0, a1 = 0, b0 = 0, b1 = 0, c0 = 0, c1 = 0;
  ASSERT_TRUE(a->ReserveStepNumbers(&a0, &a1).ok());
  ASSERT_TRUE(b->ReserveStepNumbers(&b0, &b1).ok());
  ASSERT_TRUE(a->ReserveStepNumbers(&c0, &c1).ok());
  EXPECT_GT(a0, 10000u) << "a block below the lone writer's durable step";
  EXPECT_EQ(a1 - a0 + 1, 4096u);
  EXPECT_TRUE(b0 > a1 || b1 < a0) << "blocks overlap";
  EXPECT_TRUE(c0 > b1 && c0 > a1);
  // A third writer, opened now, does not move the sequence back.
  auto c = OpenOrDie(uri, shared);
  ASSERT_TRUE(c);
  uint64_t d0 = 0, d1 = 0;
  ASSERT_TRUE(c->ReserveStepNumbers(&d0, &d1).ok());
  EXPECT_GT(d0, c1);
  // Durable steps: the largest written stays.
  const SoilTile t = Soil(id, 1, 1300);
  ASSERT_TRUE(b->WriteSoilTiles({&t}, b1).ok());
  ASSERT_TRUE(a->WriteSoilTiles({&t}, a0).ok());
  EXPECT_EQ(*a->DurableStep(), std::max(a0, b1));
  // A claim refused names the owner's application_name, which a server sets.
  ASSERT_TRUE(a->SetClientName("vtim-server 127.0.0.1:1234 pid 7").ok());
  ASSERT_TRUE(a->ClaimTile(TileKey{id, 4, 4}).ok());
  std::string owner;
  const Status taken = b->ClaimTile(TileKey{id, 4, 4}, &owner);
  EXPECT_EQ(taken.code(), Status::Code::kFailedPrecondition);
  EXPECT_EQ(owner, "vtim-server 127.0.0.1:1234 pid 7");
  EXPECT_TRUE(a->CheckConnection().ok());
}

// SQLite keeps one writer: shared writers are refused, and its writer owns every tile.
TEST(Store, AnSqliteFileRefusesSharedWritersAndItsWriterOwnsEveryTile) {
  TempDir dir;
  const std::string path = dir.File("t.sqlite");
  auto store = Create(path);
  ASSERT_TRUE(store);
  const uint32_t id = WriteTerrain(store.get()).grid.terrain;
  EXPECT_TRUE(store->ClaimTile(TileKey{id, 1, 1}).ok());
  EXPECT_TRUE(store->ReleaseTile(TileKey{id, 1, 1}).ok());
  store.reset();
  StoreOptions shared;
  shared.shared_writer = true;
  const Status s = Store::Open(path, shared).status();
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument) << s.ToString();
  EXPECT_NE(s.message().find("PostgreSQL"), std::string::npos) << s.message();
}

TEST(StoreNames, APostgresUriIsToldFromAFileAndItsPasswordIsNotRepeated) {
  EXPECT_TRUE(IsPostgresUri("postgresql://h/db"));
  EXPECT_TRUE(IsPostgresUri("postgres:///db?host=/tmp"));
  EXPECT_FALSE(IsPostgresUri("site.sqlite"));
  EXPECT_FALSE(IsPostgresUri("./postgresql://x"));
  EXPECT_EQ(RedactUriPassword("postgresql://ann:s3cret@db.example:5432/site"), "postgresql://ann@db.example:5432/site");
  EXPECT_EQ(RedactUriPassword("postgresql://db/site?password=s3cret&sslmode=require"),
            "postgresql://db/site?sslmode=require");
  EXPECT_EQ(RedactUriPassword("postgresql:///site?password=x"), "postgresql:///site");
  EXPECT_EQ(RedactUriPassword("postgresql://ann@h/site"), "postgresql://ann@h/site");
  EXPECT_EQ(RedactUriPassword("a:b@c.sqlite"), "a:b@c.sqlite");
}

}  // namespace
}  // namespace vtim
