// Query throughput: points per second for batches of 1, 1e3 and 1e5 points on the
// demo terrain, in-process (TerrainEngine over the SQLite store, warm cache) and over
// gRPC on loopback (a real server). Page-in: tiles per second from SQLite into a
// cold cache. Over an OpenCRG road (the Belgian block of ../shared/data): points on
// the road answered in the road's own frame, against the same points on the grid it
// was resampled onto. Results and their floors are in docs/PERFORMANCE.md.
#include <benchmark/benchmark.h>
#include <grpcpp/grpcpp.h>

#include <random>

#include "crg_reference_line.h"
#include "crg_resample.h"
#include "demo_terrain.h"
#include "opencrg.h"
#include "terrain_import.h"
#include "support/temp_dir.h"
#include "vtim/cache/terrain_engine.h"
#include "vtim/db/store.h"
#include "vtim/server/server.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim {
namespace {

// The demo database, built once per run in a temporary folder.
struct Demo {
  testing::TempDir dir;
  std::string path = dir.File("demo.sqlite");
  std::unique_ptr<Store> store;
  uint32_t terrain = 0;
  Demo() {
    StoreOptions o;
    o.create_if_missing = true;
    store = std::move(Store::Open(path, o)).value();
    std::string report;
    if (!tools::BuildDemoTerrain(store.get(), "demo", &report).ok()) std::abort();
    terrain = store->FindTerrain("demo")->grid.terrain;
  }
  static Demo& Get() {
    static Demo d;
    return d;
  }
};

// n points spread over the whole demo terrain (400 m x 300 m).
void Points(size_t n, std::vector<double>* x, std::vector<double>* y) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> ux(0, 400), uy(0, 300);
  x->resize(n);
  y->resize(n);
  for (size_t i = 0; i < n; ++i) {
    (*x)[i] = ux(rng);
    (*y)[i] = uy(rng);
  }
}

void BM_QueryInProcess(benchmark::State& state) {
  Demo& demo = Demo::Get();
  TerrainEngine engine(demo.store.get(), EngineOptions{});
  std::vector<double> x, y;
  Points(size_t(state.range(0)), &x, &y);
  QueryBatch batch{demo.terrain, x.data(), y.data(), x.size(), kQueryAll};
  QueryResult r;
  if (!engine.Query(batch, &r).ok()) state.SkipWithError("query failed");  // warms the cache
  for (auto _ : state) {
    engine.Query(batch, &r);
    benchmark::DoNotOptimize(r.height.data());
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * state.range(0));
}
BENCHMARK(BM_QueryInProcess)->Arg(1)->Arg(1000)->Arg(100000)->Unit(benchmark::kMicrosecond);

void BM_QueryGrpc(benchmark::State& state) {
  Demo& demo = Demo::Get();
  ServerOptions o;
  o.db_path = demo.path;
  o.listen = "127.0.0.1:0";
  auto server = Server::Start(o);
  if (!server.ok()) {
    state.SkipWithError(server.status().ToString().c_str());
    return;
  }
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  auto stub = v1::Terrain::NewStub(
      grpc::CreateCustomChannel((*server)->address(), grpc::InsecureChannelCredentials(), args));
  std::vector<double> x, y;
  Points(size_t(state.range(0)), &x, &y);
  v1::QueryRequest req;
  req.set_terrain("demo");
  req.mutable_x()->Assign(x.begin(), x.end());
  req.mutable_y()->Assign(y.begin(), y.end());
  v1::QueryResponse resp;
  {
    grpc::ClientContext ctx;
    grpc::Status s = stub->Query(&ctx, req, &resp);
    if (!s.ok()) state.SkipWithError(s.error_message().c_str());
  }
  for (auto _ : state) {
    grpc::ClientContext ctx;
    stub->Query(&ctx, req, &resp);
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * state.range(0));
  (*server)->Shutdown();
  (*server)->Wait();
}
BENCHMARK(BM_QueryGrpc)->Arg(1)->Arg(1000)->Arg(100000)->Unit(benchmark::kMicrosecond)->UseRealTime();

// Cold cache: one point in each of the demo's 130 tiles, each paged in from SQLite.
void BM_PageInFromSqlite(benchmark::State& state) {
  Demo& demo = Demo::Get();
  std::vector<double> x, y;
  for (int ty = 0; ty < 10; ++ty) {
    for (int tx = 0; tx < 13; ++tx) {
      x.push_back(std::min(399.0, tx * 32.0 + 16.0));
      y.push_back(std::min(299.0, ty * 32.0 + 16.0));
    }
  }
  QueryBatch batch{demo.terrain, x.data(), y.data(), x.size(), kQueryAll};
  uint64_t bytes = 0;
  for (auto _ : state) {
    TerrainEngine engine(demo.store.get(), EngineOptions{});
    QueryResult r;
    engine.Query(batch, &r);
    bytes += engine.stats().bytes_paged_in;
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(x.size()));
  state.SetBytesProcessed(int64_t(bytes));
}
BENCHMARK(BM_PageInFromSqlite)->Unit(benchmark::kMillisecond);

// The Belgian block imported twice: "road" with its own grid for the tiles under it,
// "grid" without (every point from the resampled grid, as before schema version 8);
// and points on the road, spread over its cells.
struct BelgianBlock {
  testing::TempDir dir;
  std::unique_ptr<Store> store;
  uint32_t road = 0, grid = 0;
  std::vector<double> x, y;  // world m, 8,000 points on the road
  bool ok = false;
  BelgianBlock() {
    StoreOptions o;
    o.create_if_missing = true;
    store = std::move(Store::Open(dir.File("roads.sqlite"), o)).value();
    tools::CrgReadOptions read;
    read.restore_carriage_returns = true;
    StatusOr<tools::CrgRoad> crg =
        tools::ReadCrgFile(std::string(VTIM_SHARED_DATA_DIR) + "/opencrg/belgian_block.crg", read);
    if (!crg.ok()) return;
    const tools::CrgReferenceLine line = tools::BuildReferenceLine(*crg);
    tools::CrgGridOptions grid_options;
    grid_options.margin = 0.5;
    for (const char* name : {"road", "grid"}) {
      TerrainInfo info;
      info.name = name;
      std::string report;
      StatusOr<TerrainRasters> r = tools::RastersFromCrg(*crg, line, grid_options, &info, &report);
      if (!r.ok()) return;
      if (std::string(name) == "grid") r->road_blocks.clear();
      if (!tools::WriteNewTerrain(store.get(), &info, *r).ok()) return;
      (std::string(name) == "road" ? road : grid) = info.grid.terrain;
    }
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> unit(0, 1);
    const size_t nv = crg->v.size();
    for (int k = 0; k < 8000; ++k) {
      const size_t r = size_t(unit(rng) * double(crg->rows - 1));
      const double t = unit(rng), v = crg->v[0] + unit(rng) * (crg->v[nv - 1] - crg->v[0]);
      x.push_back((1 - t) * line.NodeX(r, v) + t * line.NodeX(r + 1, v));
      y.push_back((1 - t) * line.NodeY(r, v) + t * line.NodeY(r + 1, v));
    }
    ok = true;
  }
  static BelgianBlock& Get() {
    static BelgianBlock b;
    return b;
  }
};

// Arg 0: the road's own frame; arg 1: the resampled grid. 8,000 points on the road:
// below the engine's pooled-query size, so one thread evaluates them all and the CPU
// time is the evaluation's.
void BM_QueryOverARoad(benchmark::State& state) {
  BelgianBlock& b = BelgianBlock::Get();
  if (!b.ok) {
    state.SkipWithError("no ../shared/data/opencrg/belgian_block.crg");
    return;
  }
  TerrainEngine engine(b.store.get(), EngineOptions{});
  QueryBatch batch{state.range(0) == 0 ? b.road : b.grid, b.x.data(), b.y.data(), b.x.size(), kQueryAll};
  QueryResult r;
  if (!engine.Query(batch, &r).ok()) state.SkipWithError("query failed");  // warms the cache
  for (auto _ : state) {
    engine.Query(batch, &r);
    benchmark::DoNotOptimize(r.height.data());
  }
  state.SetItemsProcessed(int64_t(state.iterations()) * int64_t(b.x.size()));
  state.SetLabel(state.range(0) == 0 ? "road frame" : "grid");
}
BENCHMARK(BM_QueryOverARoad)->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace vtim

BENCHMARK_MAIN();
