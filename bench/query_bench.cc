// Query throughput: points per second for batches of 1, 1e3 and 1e5 points on the
// demo terrain, in-process (TerrainEngine over the SQLite store, warm cache) and over
// gRPC on loopback (a real server). Page-in: tiles per second from SQLite into a
// cold cache. Results and their floors are in docs/PERFORMANCE.md.
#include <benchmark/benchmark.h>
#include <grpcpp/grpcpp.h>

#include <random>

#include "demo_terrain.h"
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

}  // namespace
}  // namespace vtim

BENCHMARK_MAIN();
