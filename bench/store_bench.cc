// The store on its two backends, SQLite file and PostgreSQL (a server this program
// starts, on a Unix socket, fsync on): what the engine pays to page a surface tile in,
// to read a soil tile, and to checkpoint N soil tiles (one durable transaction with
// durable_step), on the demo terrain. Results and floors are in docs/PERFORMANCE.md.
#include <benchmark/benchmark.h>

#include <cstdlib>

#include "demo_terrain.h"
#include "support/pg_server.h"
#include "support/temp_dir.h"
#include "vtim/db/store.h"
#include "vtim/mechanics/soil_state.h"
#include "vtim/tile/tile_codec.h"

namespace vtim {
namespace {

// The demo terrain in a new database of each backend, built once per run.
struct Demo {
  testing::TempDir dir;
  std::unique_ptr<Store> store;
  TerrainInfo info;
  explicit Demo(bool pg) {
    std::string name = dir.File("demo.sqlite");
    if (pg) {
      setenv("VTIM_PG_FSYNC", "on", 1);
      std::string why;
      testing::PgServer* server = testing::PgServer::Get(&why);
      if (!server) return;
      name = server->NewDatabaseUri("bench");
    }
    StoreOptions o;
    o.create_if_missing = true;
    StatusOr<std::unique_ptr<Store>> s = Store::Open(name, o);
    if (!s.ok()) return;
    store = std::move(s).value();
    std::string report;
    if (!tools::BuildDemoTerrain(store.get(), "demo", &report).ok()) std::abort();
    info = *store->FindTerrain("demo");
  }
  static Demo* Get(bool pg) {
    static Demo sqlite(false), postgres(true);
    Demo* d = pg ? &postgres : &sqlite;
    return d->store ? d : nullptr;
  }
};

// A soil tile of the demo's grid, resting at `density`.
SoilTile Tile(const TerrainInfo& info, int tx, int ty, float density) {
  SoilTile t;
  t.key = TileKey{info.grid.terrain, tx, ty};
  t.Resize(info.soil_columns_per_tile, int(info.layer_thickness.size()));
  for (SoilNode& n : t.nodes) n = RestingNode(density);
  return t;
}

void BM_ReadSurfaceTile(benchmark::State& state) {
  Demo* demo = Demo::Get(state.range(0) != 0);
  if (!demo) return state.SkipWithError("no PostgreSQL here");
  const TerrainGrid& g = demo->info.grid;
  SurfaceTile t;
  int i = 0;
  for (auto _ : state) {
    const int n = i++ % (g.tiles_x() * g.tiles_y());
    if (!demo->store->ReadSurfaceTile(TileKey{g.terrain, n % g.tiles_x(), n / g.tiles_x()}, &t).ok()) {
      return state.SkipWithError("read failed");
    }
  }
  state.SetLabel(state.range(0) ? "postgresql" : "sqlite");
  state.SetItemsProcessed(state.iterations());
}

void BM_Checkpoint(benchmark::State& state) {
  Demo* demo = Demo::Get(state.range(0) != 0);
  if (!demo) return state.SkipWithError("no PostgreSQL here");
  const int n = int(state.range(1));
  std::vector<SoilTile> tiles;
  for (int k = 0; k < n; ++k) tiles.push_back(Tile(demo->info, k % 16, k / 16, 1300));
  std::vector<const SoilTile*> ptrs;
  for (const SoilTile& t : tiles) ptrs.push_back(&t);
  uint64_t step = 0;
  for (auto _ : state) {
    if (!demo->store->WriteSoilTiles(ptrs, ++step).ok()) return state.SkipWithError("write failed");
  }
  SoilTile back;
  if (!demo->store->ReadSoilTile(tiles[0].key, &back).ok()) state.SkipWithError("read back failed");
  state.SetLabel(std::string(state.range(0) ? "postgresql" : "sqlite") + ", " +
                 std::to_string(EncodeSoilTile(tiles[0]).size()) + " B a tile");
  state.SetItemsProcessed(state.iterations() * n);
}

void BM_ReadSoilTile(benchmark::State& state) {
  Demo* demo = Demo::Get(state.range(0) != 0);
  if (!demo) return state.SkipWithError("no PostgreSQL here");
  const SoilTile t = Tile(demo->info, 3, 3, 1350);
  if (!demo->store->WriteSoilTiles({&t}, 1).ok()) return state.SkipWithError("write failed");
  SoilTile back;
  for (auto _ : state) {
    if (!demo->store->ReadSoilTile(t.key, &back).ok()) return state.SkipWithError("read failed");
  }
  state.SetLabel(state.range(0) ? "postgresql" : "sqlite");
  state.SetItemsProcessed(state.iterations());
}

BENCHMARK(BM_ReadSurfaceTile)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_ReadSoilTile)->Arg(0)->Arg(1)->Unit(benchmark::kMicrosecond)->UseRealTime();
BENCHMARK(BM_Checkpoint)
    ->Args({0, 1})
    ->Args({1, 1})
    ->Args({0, 16})
    ->Args({1, 16})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime();

}  // namespace
}  // namespace vtim

BENCHMARK_MAIN();
