// vtim-import copy: a terrain with soil state in several versions, snapshots, NURBS
// patches, sessions and their step tags, a filled-node mask, and a terrain of schema
// 7's geometry (bilinear, an edge margin, filled nodes) move whole from SQLite to
// PostgreSQL and back, byte for byte (digests equal, tiles read back equal, the same
// vtim-inspect summary on both); a damaged payload or a taken name stops the copy
// with nothing written.
#include <gtest/gtest.h>
#include <sqlite3.h>

#include <filesystem>
#include <sstream>

#include "copy_terrain.h"
#include "import_support.h"
#include "support/pg_server.h"
#include "support/synthetic.h"
#include "support/temp_dir.h"
#include "vtim/mechanics/soil_state.h"
#include "vtim/tile/tile_codec.h"

namespace vtim {
namespace {

using testing::Import;
using testing::PgServer;
using testing::TempDir;

SoilTile Soil(uint32_t terrain, int tx, int ty, float density) {
  SoilTile t;
  t.key = TileKey{terrain, tx, ty};
  t.Resize(4, 3);
  for (SoilNode& n : t.nodes) n = RestingNode(density);
  return t;
}

// The filled-node mask of the demo's tile (1, 1) in MakeSource.
const std::vector<uint8_t> kMask = {0x01, 0x80, 0x00, 0x11};

// The demo terrain, with soil state in three versions, a snapshot, a reset, sessions
// and their step tags (one of a session recorded on no terrain), a filled-node mask;
// and a terrain "road" with schema 7's geometry.
void MakeSource(const std::string& path) {
  ASSERT_EQ(Import("demo --db " + path).code, 0);
  StatusOr<std::unique_ptr<Store>> s = Store::Open(path);
  ASSERT_TRUE(s.ok()) << s.status().ToString();
  Store* store = s->get();
  const uint32_t id = store->FindTerrain("demo")->grid.terrain;
  const SoilTile a = Soil(id, 0, 0, 1300), b = Soil(id, 1, 0, 1310);
  ASSERT_TRUE(store->WriteSoilTiles({&a, &b}, 40).ok());
  ASSERT_TRUE(store->CreateSnapshot(id, "morning").ok());
  const SoilTile a2 = Soil(id, 0, 0, 1400);
  ASSERT_TRUE(store->WriteSoilTiles({&a2}, 41, {StepTag{"s-1", 7, 41}, StepTag{"s-unrecorded", 2, 40}}).ok());
  ASSERT_TRUE(store->PutFilledNodes(TileKey{id, 1, 1}, kMask).ok());
  TerrainInfo road = testing::MakeInfo("road", 9, 9, 0.5, 8);
  road.grid.interpolation = BaseInterpolation::kBilinear;
  road.grid.edge_margin = 0.25;
  road.filled_nodes = 3;
  ASSERT_TRUE(store->CreateTerrain(&road).ok());
  ASSERT_TRUE(store->CreateSnapshot(id, "noon").ok());
  ASSERT_TRUE(store->ResetToSnapshot(id, "morning").ok());
  SoilParameters sm = DefaultSoilParameters(Uscs::kSM);
  sm.cohesion = 2500;
  ASSERT_TRUE(store->PutSoilClass(id, Uscs::kSM, sm).ok());
  ASSERT_TRUE(store->RecordSessions({SessionRecord{"s-1", id, "truck", "2026-12-21T09:00:00Z", "2026-12-21T09:30:00Z",
                                                   "closed", 1200, 4, 5.5e4}})
                  .ok());
}

std::unique_ptr<Store> OpenRead(const std::string& name) {
  StoreOptions o;
  o.read_only = true;
  StatusOr<std::unique_ptr<Store>> s = Store::Open(name, o);
  EXPECT_TRUE(s.ok()) << s.status().ToString();
  return s.ok() ? std::move(s).value() : nullptr;
}

uint64_t Digest(const std::string& name, tools::TerrainCopy* counts = nullptr, const std::string& terrain = "demo") {
  auto store = OpenRead(name);
  if (!store) return 0;
  StatusOr<TerrainInfo> t = store->FindTerrain(terrain);
  EXPECT_TRUE(t.ok()) << t.status().ToString();
  if (!t.ok()) return 0;
  StatusOr<uint64_t> d = tools::TerrainDigest(store.get(), t->grid.terrain, counts);
  EXPECT_TRUE(d.ok()) << d.status().ToString();
  return d.ok() ? *d : 0;
}

// What a reader of the copy sees: the present state, a snapshot's, a soil class.
void ExpectSameContent(const std::string& a_name, const std::string& b_name) {
  auto a = OpenRead(a_name), b = OpenRead(b_name);
  ASSERT_TRUE(a && b);
  const TerrainInfo ta = *a->FindTerrain("demo"), tb = *b->FindTerrain("demo");
  EXPECT_EQ(ta.grid.nodes_x, tb.grid.nodes_x);
  EXPECT_EQ(ta.nurbs_patch_count, tb.nurbs_patch_count);
  SurfaceTile sa, sb;
  ASSERT_TRUE(a->ReadSurfaceTile(TileKey{ta.grid.terrain, 1, 1}, &sa).ok());
  ASSERT_TRUE(b->ReadSurfaceTile(TileKey{tb.grid.terrain, 1, 1}, &sb).ok());
  EXPECT_EQ(sa.height, sb.height);
  SoilTile now, noon;
  ASSERT_TRUE(b->ReadSoilTile(TileKey{tb.grid.terrain, 0, 0}, &now).ok());
  EXPECT_FLOAT_EQ(now.nodes[0].density, 1300) << "the reset to 'morning' is the present state";
  ASSERT_TRUE(b->ReadSoilTileAt(TileKey{tb.grid.terrain, 0, 0}, *b->SoilVersion(tb.grid.terrain, "noon"), &noon).ok());
  EXPECT_FLOAT_EQ(noon.nodes[0].density, 1400);
  EXPECT_DOUBLE_EQ(b->GetSoilClass(tb.grid.terrain, Uscs::kSM)->cohesion, 2500);
  std::vector<SessionRecord> sessions;
  ASSERT_TRUE(b->ListSessions(tb.grid.terrain, &sessions).ok());
  ASSERT_EQ(sessions.size(), 1u);
  EXPECT_EQ(sessions[0].steps, 1200);
  EXPECT_EQ(*b->DurableStep(), 41u);
  std::vector<uint8_t> bits;
  ASSERT_TRUE(b->ReadFilledNodes(TileKey{tb.grid.terrain, 1, 1}, &bits).ok());
  EXPECT_EQ(bits, kMask);
  ASSERT_TRUE(b->ReadFilledNodes(TileKey{tb.grid.terrain, 0, 0}, &bits).ok());
  EXPECT_TRUE(bits.empty());
  StatusOr<StepTag> tag = b->LastStepTag("s-1");
  ASSERT_TRUE(tag.ok()) << "the step tag of the demo's session is carried: " << tag.status().ToString();
  EXPECT_EQ(tag->sequence, 7u);
  EXPECT_EQ(tag->step, 41u);
  EXPECT_TRUE(b->CheckIntegrity().ok());
}

// The terrain "road" of MakeSource, as the copy `name` serves it.
void ExpectRoad(const std::string& name) {
  auto b = OpenRead(name);
  ASSERT_TRUE(b);
  StatusOr<TerrainInfo> road = b->FindTerrain("road");
  ASSERT_TRUE(road.ok()) << road.status().ToString();
  EXPECT_EQ(road->grid.interpolation, BaseInterpolation::kBilinear);
  EXPECT_EQ(road->grid.edge_margin, 0.25);
  EXPECT_EQ(road->filled_nodes, 3);
}

// vtim-inspect summary of the demo terrain's pristine state (the test's soil tiles
// are smaller than its soil grid, which summary refuses): the same text from any copy.
std::string Summary(const std::string& name) {
  const testing::CommandResult r =
      testing::Shell(std::string(VTIM_INSPECT_BIN) + " summary --db '" + name + "' --terrain demo --snapshot pristine");
  EXPECT_EQ(r.code, 0) << r.output;
  // Without the lines that name the database itself.
  std::string out;
  std::istringstream in(r.output);
  for (std::string line; std::getline(in, line);) {
    if (line.find(name) == std::string::npos) out += line + "\n";
  }
  return out;
}

TEST(ImportCopy, ATerrainMovesWholeBetweenTwoSqliteFiles) {
  TempDir dir;
  const std::string a = dir.File("a.sqlite"), b = dir.File("b.sqlite");
  MakeSource(a);
  const testing::CommandResult r = Import("copy --from " + a + " --to " + b);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("equals the source's"), std::string::npos) << r.output;
  tools::TerrainCopy counts;
  EXPECT_EQ(Digest(a, &counts), Digest(b));
  EXPECT_EQ(counts.soil_rows, 4) << "two tiles in version 1, one in 2, the reset's row in 3";
  EXPECT_EQ(counts.snapshots, 3);
  EXPECT_EQ(counts.filled_tiles, 1);
  EXPECT_NE(r.output.find("2 step tags"), std::string::npos) << "every terrain, every tag: " << r.output;
  ExpectSameContent(a, b);
  ExpectRoad(b);
  auto copy = OpenRead(b);
  ASSERT_TRUE(copy);
  EXPECT_EQ(copy->LastStepTag("s-unrecorded")->sequence, 2u);
}

// An OpenCRG road's own grid (its road blocks, schema 8) goes with its terrain: the
// copy answers the road as OpenCRG evaluates it, not from the grid alone.
TEST(ImportCopy, AnOpenCrgRoadsOwnGridGoesWithIt) {
  const std::string road = std::string(VTIM_SHARED_DATA_DIR) + "/opencrg/handmade_curved.crg";
  if (!std::filesystem::exists(road)) GTEST_SKIP() << "no real data at " << road;
  TempDir dir;
  const std::string a = dir.File("a.sqlite"), b = dir.File("b.sqlite");
  ASSERT_EQ(Import("crg --db " + a + " --terrain curved --file " + road).code, 0);
  ASSERT_EQ(Import("demo --db " + b).code, 0);  // the copy gets another terrain id
  const testing::CommandResult r = Import("copy --from " + a + " --to " + b);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("2 road blocks"), std::string::npos) << r.output;
  tools::TerrainCopy counts;
  EXPECT_EQ(Digest(a, &counts, "curved"), Digest(b, nullptr, "curved"));
  EXPECT_EQ(counts.road_blocks, 2);
  auto from = OpenRead(a), to = OpenRead(b);
  ASSERT_TRUE(from && to);
  const uint32_t src = from->FindTerrain("curved")->grid.terrain, dst = to->FindTerrain("curved")->grid.terrain;
  EXPECT_NE(src, dst);
  for (int32_t tx = 0; tx < 2; ++tx) {
    std::vector<float> x, y;
    ASSERT_TRUE(from->ReadRoadBlock(TileKey{src, tx, 0}, &x).ok());
    ASSERT_TRUE(to->ReadRoadBlock(TileKey{dst, tx, 0}, &y).ok());
    EXPECT_FALSE(x.empty()) << tx;
    EXPECT_EQ(x, y) << tx;
  }
}

// The digest covers the filled-node masks: a mask changed after a copy tells the copy
// from its source.
TEST(ImportCopy, TheDigestSeesAChangedFilledNodeMask) {
  TempDir dir;
  const std::string a = dir.File("a.sqlite"), b = dir.File("b.sqlite");
  MakeSource(a);
  ASSERT_EQ(Import("copy --from " + a + " --to " + b).code, 0);
  ASSERT_EQ(Digest(a), Digest(b));
  {
    StatusOr<std::unique_ptr<Store>> s = Store::Open(b);
    ASSERT_TRUE(s.ok()) << s.status().ToString();
    const uint32_t id = (*s)->FindTerrain("demo")->grid.terrain;
    std::vector<uint8_t> other = kMask;
    other[1] ^= 0x02;
    ASSERT_TRUE((*s)->PutFilledNodes(TileKey{id, 1, 1}, other).ok());
  }
  EXPECT_NE(Digest(a), Digest(b));
}

TEST(ImportCopy, ATerrainGoesToPostgresAndBackByteForByte) {
  std::string why;
  PgServer* pg = PgServer::Get(&why);
  if (!pg) VTIM_NO_POSTGRES(why);
  TempDir dir;
  const std::string a = dir.File("a.sqlite"), back = dir.File("back.sqlite");
  const std::string uri = pg->NewDatabaseUri("copy");
  MakeSource(a);
  // A terrain there already: the copy gets id 2 there, and its payloads are re-keyed.
  ASSERT_EQ(Import("demo --db '" + uri + "' --terrain first").code, 0);
  testing::CommandResult r = Import("copy --from " + a + " --to '" + uri + "'");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("(id 1 -> 2)"), std::string::npos) << r.output;
  EXPECT_EQ(Digest(a), Digest(uri));
  ExpectSameContent(a, uri);
  ExpectRoad(uri);
  EXPECT_EQ(pg->Query(uri, "SELECT count(*) FROM step_tag"), "2");
  EXPECT_EQ(Summary(uri), Summary(a)) << "vtim-inspect reads the PostgreSQL copy as the file";
  r = Import("copy --from '" + uri + "' --to " + back + " --terrain demo");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("(id 2 -> 1)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("1 step tags"), std::string::npos) << "the demo's session's tag only: " << r.output;
  EXPECT_EQ(Digest(a), Digest(back));
  ExpectSameContent(a, back);
  EXPECT_EQ(Summary(back), Summary(a));

  // Again into the same database: the name is taken, and nothing changes there.
  r = Import("copy --from " + a + " --to '" + uri + "'");
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("already has a terrain named 'demo'"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("nothing was copied"), std::string::npos) << r.output;
  EXPECT_EQ(pg->Query(uri, "SELECT count(*) FROM terrain"), "3") << "first, demo and road";
}

// A payload damaged in the source fails its checksum in the destination before the
// commit: the copy stops naming the tile, and the new database holds no terrain.
TEST(ImportCopy, ADamagedPayloadStopsTheCopyAndNothingIsWritten) {
  TempDir dir;
  const std::string a = dir.File("a.sqlite");
  MakeSource(a);
  {  // Flip a byte in the middle of soil tile (1, 0)'s payload behind the store's back.
    sqlite3* db = nullptr;
    ASSERT_EQ(sqlite3_open(a.c_str(), &db), SQLITE_OK);
    sqlite3_stmt* st = nullptr;
    sqlite3_prepare_v2(db, "SELECT payload FROM soil_tile WHERE tx = 1 AND ty = 0", -1, &st, nullptr);
    ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
    std::string blob(static_cast<const char*>(sqlite3_column_blob(st, 0)), size_t(sqlite3_column_bytes(st, 0)));
    sqlite3_finalize(st);
    ASSERT_GT(blob.size(), 64u);
    blob[blob.size() / 2] = char(blob[blob.size() / 2] ^ 0x10);
    sqlite3_prepare_v2(db, "UPDATE soil_tile SET payload = ? WHERE tx = 1 AND ty = 0", -1, &st, nullptr);
    sqlite3_bind_blob(st, 1, blob.data(), int(blob.size()), SQLITE_TRANSIENT);
    ASSERT_EQ(sqlite3_step(st), SQLITE_DONE);
    sqlite3_finalize(st);
    sqlite3_close(db);
  }
  std::vector<std::string> targets = {dir.File("b.sqlite")};
  std::string why;
  PgServer* pg = PgServer::Get(&why);
  if (pg) {
    targets.push_back(pg->NewDatabaseUri("damaged"));
  } else if (PgServer::Required()) {
    ADD_FAILURE() << "PostgreSQL: " << why << " (VTIM_PG_REQUIRED=1)";
  }
  for (const std::string& to : targets) {
    const testing::CommandResult r = Import("copy --from " + a + " --to '" + to + "'");
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find("Corruption"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("tile (1, 0)"), std::string::npos) << r.output;
    EXPECT_NE(r.output.find("nothing was copied"), std::string::npos) << r.output;
    if (IsPostgresUri(to)) {
      EXPECT_EQ(pg->Query(to, "SELECT count(*) FROM terrain"), "0");
    } else {
      EXPECT_FALSE(std::filesystem::exists(to)) << "the file made for the copy went with it";
    }
  }
  if (!pg) GTEST_SKIP() << "checked SQLite only; PostgreSQL: " << why;
}

TEST(ImportCopy, MissingOrSameDatabasesAreNamed) {
  TempDir dir;
  const std::string a = dir.File("a.sqlite");
  testing::CommandResult r = Import("copy --from " + a + " --to " + dir.File("b.sqlite"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("--from: " + a), std::string::npos) << r.output;
  MakeSource(a);
  r = Import("copy --from " + a + " --to " + a);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("same database"), std::string::npos) << r.output;
  r = Import("copy --from " + a + " --to " + dir.File("b.sqlite") + " --terrain nowhere");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("nowhere"), std::string::npos) << r.output;
  r = Import("copy --from " + a);
  EXPECT_EQ(r.code, 2) << "a bad command line, as in every tool";
  EXPECT_NE(r.output.find("--to is required"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace vtim
