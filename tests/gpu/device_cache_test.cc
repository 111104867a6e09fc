// The device tile cache and query pipeline against the CPU engine: the same points on
// the same terrains (two tile sizes, NURBS patches across tile edges) give the same
// heights, normals, RCI and USCS; a small pool pages, evicts and reuses slots; a
// batch over more tiles than half the pool is still answered; an OpenCRG road's own
// evaluation is the CPU's. Skips without a device.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "vtim/cache/terrain_engine.h"
#include "device_surface_cache.h"
#include "support/synthetic.h"
#include "vtim/cache/memory_tile_source.h"

namespace vtim {
namespace {

double Hills(double x, double y) { return 2.0 * std::sin(0.11 * x) * std::cos(0.07 * y) + 0.01 * x; }

// A degree-2 patch of 5 x 4 control points with random heights and weights.
NurbsPatch RandomPatch(std::mt19937* rng, float x0, float y0, float x1, float y1) {
  std::uniform_real_distribution<float> height(-0.2f, 0.2f), weight(0.5f, 2.0f);
  NurbsPatch p;
  p.header = NurbsPatchHeader{2, 2, 5, 4, x0, y0, x1, y1};
  const float ku[] = {0, 0, 0, 0.3f, 0.6f, 1, 1, 1};
  const float kv[] = {0, 0, 0, 0.5f, 1, 1, 1};
  p.data.assign(ku, ku + 8);
  p.data.insert(p.data.end(), kv, kv + 7);
  for (int c = 0; c < 5 * 4; ++c) {
    p.data.push_back(height(*rng));
    p.data.push_back(weight(*rng));
  }
  return p;
}

class DeviceCacheTest : public ::testing::Test {
 protected:
  void SetUp() override {
    std::string name;
    if (!CudaBackendAvailable(&name)) GTEST_SKIP() << "no CUDA device here: the GPU tests run on the device machine";
    std::mt19937 rng(3);
    // Terrain 1: 10 x 8 tiles of 16 cells at 0.5 m; terrain 2: 32-cell tiles at 0.25 m.
    const struct { const char* name; int nx, ny; double h; int cells; } specs[] = {
        {"small_tiles", 161, 129, 0.5, 16}, {"large_tiles", 257, 193, 0.25, 32}};
    for (const auto& sp : specs) {
      TerrainInfo info = testing::MakeInfo(sp.name, sp.nx, sp.ny, sp.h, sp.cells);
      TerrainRasters r = testing::MakeRasters(info.grid, Hills);
      const uint32_t id = cpu_source_.AddTerrain(info, r);
      EXPECT_EQ(gpu_source_.AddTerrain(info, r), id);
      info.grid.terrain = id;
      infos_.push_back(info);
      const float w = float(info.grid.width()), hgt = float(info.grid.height());
      for (int k = 0; k < 6; ++k) {
        std::uniform_real_distribution<float> ux(0, w - 12), uy(0, hgt - 9);
        const float x0 = ux(rng), y0 = uy(rng);
        NurbsPatch p = RandomPatch(&rng, x0, y0, x0 + 11.0f, y0 + 8.5f);  // across tile edges
        ASSERT_TRUE(ValidateNurbsPatch(p).ok());
        cpu_source_.AddPatch(id, p);
        gpu_source_.AddPatch(id, p);
      }
    }
    EngineOptions o;
    o.cache_tiles = 16;  // a small pool: batches of up to 8 tiles on the device
    cpu_ = std::make_unique<TerrainEngine>(&cpu_source_, o);
    auto gpu = MakeEngine(Backend::kCuda, &gpu_source_, o);
    ASSERT_TRUE(gpu.ok()) << gpu.status().ToString();
    gpu_ = std::move(gpu).value();
  }

  // Random points in a box (world coordinates) of terrain t.
  void Points(const TerrainInfo& t, double x0, double y0, double size, size_t n, std::vector<double>* x,
              std::vector<double>* y) {
    std::mt19937 rng(uint32_t(n + 17 * x0 + 31 * y0));
    std::uniform_real_distribution<double> u(0, size);
    x->clear();
    y->clear();
    for (size_t i = 0; i < n; ++i) {
      x->push_back(t.grid.origin_x + std::min(t.grid.width(), x0 + u(rng)));
      y->push_back(t.grid.origin_y + std::min(t.grid.height(), y0 + u(rng)));
    }
  }

  void ExpectSame(const TerrainInfo& t, const std::vector<double>& x, const std::vector<double>& y) {
    QueryResult a, b;
    const QueryBatch batch{t.grid.terrain, x.data(), y.data(), x.size(), kQueryAll};
    ASSERT_TRUE(cpu_->Query(batch, &a).ok());
    Status s = gpu_->Query(batch, &b);
    ASSERT_TRUE(s.ok()) << s.ToString();
    ASSERT_EQ(b.height.size(), x.size());
    double worst_h = 0, worst_n = 0;
    for (size_t i = 0; i < x.size(); ++i) {
      worst_h = std::max(worst_h, std::abs(a.height[i] - b.height[i]));
      worst_h = std::max(worst_h, std::abs(a.undisturbed_height[i] - b.undisturbed_height[i]));
      worst_n = std::max(worst_n, double(std::abs(a.normal_x[i] - b.normal_x[i])));
      worst_n = std::max(worst_n, double(std::abs(a.normal_y[i] - b.normal_y[i])));
      worst_n = std::max(worst_n, double(std::abs(a.normal_z[i] - b.normal_z[i])));
      ASSERT_EQ(a.rci[i], b.rci[i]) << "point " << i;
      ASSERT_EQ(a.uscs[i], b.uscs[i]) << "point " << i;
    }
    // Float evaluation on both sides; only the order of fused operations differs.
    EXPECT_LT(worst_h, 2e-5) << t.name;
    EXPECT_LT(worst_n, 2e-5) << t.name;
    worst_height_ = std::max(worst_height_, worst_h);
  }

  MemoryTileSource cpu_source_, gpu_source_;
  std::vector<TerrainInfo> infos_;
  std::unique_ptr<Engine> cpu_, gpu_;
  double worst_height_ = 0;
};

TEST_F(DeviceCacheTest, QueriesMatchTheCpuOnBothTileSizesWithPatches) {
  std::vector<double> x, y;
  for (const TerrainInfo& t : infos_) {
    // Boxes of up to 4 tiles each, wandering over the terrain: the 16-slot pool pages
    // and evicts as it goes.
    const double tile = t.grid.tile_size();
    for (int k = 0; k < 12; ++k) {
      const double x0 = std::fmod(k * 1.37 * tile, t.grid.width() - 1.5 * tile);
      const double y0 = std::fmod(k * 0.91 * tile, t.grid.height() - 1.5 * tile);
      Points(t, x0, y0, 1.5 * tile, 20000, &x, &y);
      ExpectSame(t, x, y);
    }
    // The extent's far edges belong to the last tiles.
    x = {t.grid.origin_x + t.grid.width(), t.grid.origin_x, t.grid.origin_x + t.grid.width()};
    y = {t.grid.origin_y + t.grid.height(), t.grid.origin_y + t.grid.height(), t.grid.origin_y};
    ExpectSame(t, x, y);
  }
  const CacheStats s = gpu_->stats();
  std::printf("device cache: %llu hits, %llu misses, %llu evictions, %llu bytes paged in; worst height "
              "difference %.3g m\n",
              (unsigned long long)s.hits, (unsigned long long)s.misses, (unsigned long long)s.evictions,
              (unsigned long long)s.bytes_paged_in, worst_height_);
  EXPECT_GT(s.misses, 16u);
  EXPECT_GT(s.evictions, 0u);
  EXPECT_LE(s.resident_tiles, 2u * 16u);  // one pool per tile size
  EXPECT_EQ(s.capacity_tiles, 16u);
}

// An OpenCRG road in its own frame (road blocks with the tiles): the device answers
// the points over it, and around it, as the CPU does.
TEST_F(DeviceCacheTest, AnOpenCrgRoadIsAnsweredAsOnTheCpu) {
  TerrainInfo info = testing::MakeInfo("road", 161, 129, 0.25, 16);
  info.grid.interpolation = BaseInterpolation::kBilinear;
  TerrainRasters r = testing::MakeRasters(info.grid, Hills);
  RoadGrid road;  // 61 cross sections 0.5 m apart on an arc of 15 m radius, 3 m wide
  road.rows = 61;
  road.v = {-1.5, -1.25, -1.0, 0.0, 1.0, 1.25, 1.5};
  road.cols = int32_t(road.v.size());
  for (int k = 0; k < road.rows; ++k) {
    const double a = k * 0.5 / 15;
    road.x.push_back(3 + 15 * std::sin(a));
    road.y.push_back(2 + 15 * (1 - std::cos(a)));
    for (int c = 0; c < road.cols; ++c) road.z.push_back(0.03 * std::sin(0.9 * k) + 0.02 * c - 0.5);
  }
  ASSERT_TRUE(ValidateRoadGrid(road).ok());
  r.road_blocks = CutRoadBlocks(road, info.grid);
  ASSERT_FALSE(r.road_blocks.empty());
  const uint32_t id = cpu_source_.AddTerrain(info, r);
  ASSERT_EQ(gpu_source_.AddTerrain(info, r), id);
  info.grid.terrain = id;
  // Points inside the road's cells and inside the grid's cells, at least 1 % of a
  // cell from its edges: slopes jump at cell edges (as OpenCRG's do), and a point a
  // rounding away from one may fall in either cell on either side.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> inner(0.01, 0.99);
  std::vector<double> x, y;
  for (int k = 0; k < 40000; ++k) {
    const int rr = int(rng() % uint32_t(road.rows - 1)), c = int(rng() % uint32_t(road.cols - 1));
    const double s = inner(rng), v = road.v[c] + inner(rng) * (road.v[c + 1] - road.v[c]);
    // OpenCRG's geometry: between the normals of the chords through the cell's cross
    // sections, on the line at v from its segment.
    const double dx = road.x[rr + 1] - road.x[rr], dy = road.y[rr + 1] - road.y[rr], len = std::hypot(dx, dy);
    auto corner = [&](int at, int from, int to, double* cx, double* cy) {
      const double tx = road.x[to] - road.x[from], ty = road.y[to] - road.y[from], tl = std::hypot(tx, ty);
      const double cos = (-ty * -dy + tx * dx) / (tl * len);
      *cx = road.x[at] + v * (-ty / tl) / cos;
      *cy = road.y[at] + v * (tx / tl) / cos;
    };
    double ax, ay, bx, by;
    corner(rr, std::max(rr - 1, 0), rr + 1, &ax, &ay);
    corner(rr + 1, rr, std::min(rr + 2, road.rows - 1), &bx, &by);
    x.push_back(info.grid.origin_x + (1 - s) * ax + s * bx);
    y.push_back(info.grid.origin_y + (1 - s) * ay + s * by);
  }
  for (int k = 0; k < 20000; ++k) {
    const double h = info.grid.spacing;
    x.push_back(info.grid.origin_x + (double(rng() % 150) + inner(rng)) * h);
    y.push_back(info.grid.origin_y + (double(rng() % 120) + inner(rng)) * h);
  }
  ExpectSame(info, x, y);
  // The road answers its own nodes (here a node inside the road: row 20, v = 0).
  QueryResult on;
  const double nx = info.grid.origin_x + road.x[20], ny = info.grid.origin_y + road.y[20];
  const QueryBatch batch{id, &nx, &ny, 1, kQueryAll};
  ASSERT_TRUE(gpu_->Query(batch, &on).ok());
  EXPECT_NEAR(on.undisturbed_height[0], info.grid.z_reference + 0.03 * std::sin(0.9 * 20) + 0.02 * 3 - 0.5, 1e-5);
}

TEST_F(DeviceCacheTest, ARepeatedBatchIsAnsweredWithoutPagingIn) {
  const TerrainInfo& t = infos_[0];
  std::vector<double> x, y;
  Points(t, 3, 3, 20, 50000, &x, &y);
  ExpectSame(t, x, y);
  const CacheStats first = gpu_->stats();
  const uint64_t reads = gpu_source_.tile_reads();
  ExpectSame(t, x, y);
  const CacheStats second = gpu_->stats();
  EXPECT_EQ(gpu_source_.tile_reads(), reads);  // nothing read from the source again
  EXPECT_EQ(second.misses, first.misses);
  EXPECT_EQ(second.bytes_paged_in, first.bytes_paged_in);
  EXPECT_GT(second.hits, first.hits);
}

TEST_F(DeviceCacheTest, ABatchOverMoreTilesThanHalfThePoolIsStillAnswered) {
  // Uniform over the whole terrain: 80 tiles against a 16-slot pool.
  const TerrainInfo& t = infos_[0];
  std::vector<double> x, y;
  Points(t, 0, 0, std::max(t.grid.width(), t.grid.height()), 30000, &x, &y);
  ExpectSame(t, x, y);
}

TEST_F(DeviceCacheTest, LeastRecentlyUsedTilesAreTheOnesEvicted) {
  // Tiles A (4 of them) used every round, B-boxes elsewhere each once: A stays resident.
  const TerrainInfo& t = infos_[0];
  const double tile = t.grid.tile_size();
  std::vector<double> ax, ay, x, y;
  Points(t, 0.2 * tile, 0.2 * tile, 1.5 * tile, 4000, &ax, &ay);
  ExpectSame(t, ax, ay);
  for (int round = 0; round < 6; ++round) {
    Points(t, (3 + round) * tile * 0.9, 4.5 * tile, 1.2 * tile, 4000, &x, &y);
    ExpectSame(t, x, y);
    const uint64_t misses = gpu_->stats().misses;
    ExpectSame(t, ax, ay);
    EXPECT_EQ(gpu_->stats().misses, misses) << "round " << round << ": the recently used tiles were evicted";
  }
}

// More patches than the arena first holds (4 entries a slot): it grows while tiles
// are paged in, and every patch still evaluates as on the CPU.
TEST_F(DeviceCacheTest, ManyPatchesGrowThePatchArena) {
  const TerrainInfo& t = infos_[0];
  std::mt19937 rng(11);
  std::uniform_real_distribution<float> u(0.0f, 30.0f);
  for (int k = 0; k < 150; ++k) {  // 150 patches over 4 x 4 tiles of 8 m
    const float x0 = u(rng), y0 = u(rng);
    NurbsPatch p = RandomPatch(&rng, x0, y0, x0 + 3.0f, y0 + 2.5f);
    cpu_source_.AddPatch(t.grid.terrain, p);
    gpu_source_.AddPatch(t.grid.terrain, p);
  }
  EngineOptions o;
  o.cache_tiles = 16;
  cpu_ = std::make_unique<TerrainEngine>(&cpu_source_, o);
  auto gpu = MakeEngine(Backend::kCuda, &gpu_source_, o);
  ASSERT_TRUE(gpu.ok()) << gpu.status().ToString();
  gpu_ = std::move(gpu).value();
  std::vector<double> x, y;
  for (int k = 0; k < 4; ++k) {
    Points(t, 16.0 * (k % 2), 16.0 * (k / 2), 16.0, 20000, &x, &y);  // 4 tiles a batch
    ExpectSame(t, x, y);
  }
}

// The pipeline alone: for 1e5 points the hash, de-duplication and look-up kernels,
// and the evaluation, timed with CUDA events (warm cache). Prints; the benchmark
// (gpu_query_bench) is where the numbers are recorded.
TEST(DeviceSurfaceCacheTest, PipelineTimingsArePlausible) {
  std::string name;
  if (!CudaBackendAvailable(&name)) GTEST_SKIP() << "no CUDA device here: the GPU tests run on the device machine";
  MemoryTileSource source;
  TerrainInfo info = testing::MakeInfo("t", 257, 257, 1.0, 64);
  info.grid.terrain = source.AddTerrain(info, testing::MakeRasters(info.grid, Hills));
  auto cache = DeviceSurfaceCache::Create(64, 100000, [&](const TerrainGrid&, const TileKey& k, SurfaceTile* tile,
                                                           std::vector<NurbsPatch>* patches) {
    patches->clear();
    return source.ReadSurfaceTile(k, tile);
  });
  ASSERT_TRUE(cache.ok()) << cache.status().ToString();
  std::vector<double> x(100000), y(100000), base(100000);
  std::vector<float> sx(100000), sy(100000);
  std::mt19937 rng(1);
  std::uniform_real_distribution<double> u(0, 256);
  for (size_t i = 0; i < x.size(); ++i) {
    x[i] = u(rng);
    y[i] = u(rng);
  }
  DeviceQueryTiming cold, warm;
  ASSERT_TRUE((*cache)->Evaluate(info.grid, x.data(), y.data(), x.size(), base.data(), sx.data(), sy.data(), nullptr,
                                 nullptr, &cold).ok());
  ASSERT_TRUE((*cache)->Evaluate(info.grid, x.data(), y.data(), x.size(), base.data(), sx.data(), sy.data(), nullptr,
                                 nullptr, &warm).ok());
  EXPECT_EQ(cold.unique_tiles, 16u);
  EXPECT_EQ(cold.missed_tiles, 16u);
  EXPECT_EQ(warm.missed_tiles, 0u);
  for (size_t i = 0; i < x.size(); i += 997) EXPECT_NEAR(base[i], 50.0 + Hills(x[i], y[i]), 0.02) << i;
  std::printf("1e5 points, warm: keys %.3f ms, evaluate %.3f ms, upload %.3f ms, download %.3f ms, total %.3f ms\n",
              warm.keys_ms, warm.evaluate_ms, warm.upload_ms, warm.download_ms, warm.total_ms);
}

}  // namespace
}  // namespace vtim
