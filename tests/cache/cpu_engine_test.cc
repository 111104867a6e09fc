#include "vtim/cache/terrain_engine.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <thread>

#include "support/synthetic.h"
#include "vtim/cache/memory_tile_source.h"
#include "vtim/mechanics/bicubic.h"

namespace vtim {
namespace {

using testing::MakeInfo;
using testing::MakeRasters;

double Hills(double x, double y) { return 2.0 * std::sin(0.05 * x) * std::cos(0.07 * y) + 0.01 * x; }

class CpuEngineTest : public ::testing::Test {
 protected:
  void SetUp() override {
    info_ = MakeInfo("hills", 161, 97, 0.5, 16);  // 10 x 6 tiles
    rasters_ = MakeRasters(info_.grid, Hills);
    terrain_ = source_.AddTerrain(info_, rasters_);
    info_.grid.terrain = terrain_;
  }
  std::unique_ptr<Engine> MakeEngineWith(uint32_t tiles) {
    EngineOptions o;
    o.cache_tiles = tiles;
    return std::make_unique<TerrainEngine>(&source_, o);
  }
  QueryResult Query(Engine* e, const std::vector<double>& x, const std::vector<double>& y,
                    uint32_t fields = kQueryAll, Status* status = nullptr) {
    QueryBatch b{terrain_, x.data(), y.data(), x.size(), fields};
    QueryResult r;
    Status s = e->Query(b, &r);
    if (status) *status = s;
    else EXPECT_TRUE(s.ok()) << s.ToString();
    return r;
  }
  // Bicubic over the whole raster (halo by clamping): what the tiles must reproduce.
  double Reference(double lx, double ly) const {
    const int nx = rasters_.nodes_x, ny = rasters_.nodes_y;
    std::vector<float> padded(size_t(nx + 3) * (ny + 3));
    for (int j = -1; j <= ny + 1; ++j) {
      for (int i = -1; i <= nx + 1; ++i) {
        padded[size_t(j + 1) * (nx + 3) + i + 1] =
            rasters_.HeightAt(std::clamp(i, 0, nx - 1), std::clamp(j, 0, ny - 1));
      }
    }
    HaloGridView v{padded.data(), nx + 3, 1, nx - 1, float(info_.grid.spacing)};
    return info_.grid.z_reference + SampleBicubic(v, float(lx), float(ly)).height;
  }

  MemoryTileSource source_;
  TerrainInfo info_;
  TerrainRasters rasters_;
  uint32_t terrain_ = 0;
};

TEST_F(CpuEngineTest, HeightsAtNodesAreTheStoredHeights) {
  auto engine = MakeEngineWith(64);
  std::vector<double> x, y;
  for (int j = 0; j < 97; j += 7) {
    for (int i = 0; i < 161; i += 9) {
      x.push_back(info_.grid.origin_x + i * 0.5);
      y.push_back(info_.grid.origin_y + j * 0.5);
    }
  }
  QueryResult r = Query(engine.get(), x, y);
  for (size_t k = 0; k < x.size(); ++k) {
    const double lx = x[k] - info_.grid.origin_x, ly = y[k] - info_.grid.origin_y;
    EXPECT_NEAR(r.height[k], 50.0 + Hills(lx, ly), 2e-5);
    EXPECT_NEAR(r.undisturbed_height[k], r.height[k], 0);
    EXPECT_EQ(r.height_change[k], 0.0f);
  }
}

TEST_F(CpuEngineTest, TilesAnswerLikeOneWholeGridAcrossTheirEdges) {
  auto engine = MakeEngineWith(64);
  std::vector<double> x, y;
  // Points straddling the tile edges at multiples of 8 m, and random points.
  for (int e = 1; e < 10; ++e) {
    for (double d : {-1e-4, 0.0, 1e-4, 0.13, -0.13}) {
      x.push_back(info_.grid.origin_x + 8.0 * e + d);
      y.push_back(info_.grid.origin_y + 20.3);
    }
  }
  std::mt19937 rng(6);
  std::uniform_real_distribution<double> ux(0, 80), uy(0, 48);
  for (int k = 0; k < 500; ++k) {
    x.push_back(info_.grid.origin_x + ux(rng));
    y.push_back(info_.grid.origin_y + uy(rng));
  }
  QueryResult r = Query(engine.get(), x, y);
  for (size_t k = 0; k < x.size(); ++k) {
    EXPECT_NEAR(r.height[k], Reference(x[k] - info_.grid.origin_x, y[k] - info_.grid.origin_y), 2e-5) << k;
  }
}

TEST_F(CpuEngineTest, RciAndUscsComeFromTheCellUnderThePoint) {
  auto engine = MakeEngineWith(64);
  const std::vector<double> x = {info_.grid.origin_x + 0.25, info_.grid.origin_x + 10.74, info_.grid.origin_x + 80.0};
  const std::vector<double> y = {info_.grid.origin_y + 0.25, info_.grid.origin_y + 3.1, info_.grid.origin_y + 48.0};
  QueryResult r = Query(engine.get(), x, y, kQueryRci | kQueryUscs);
  EXPECT_TRUE(r.height.empty());
  EXPECT_EQ(r.rci[0], 10.0f);
  EXPECT_EQ(r.uscs[0], 1);
  EXPECT_EQ(r.rci[1], 10.0f + 21);           // cell column 21
  EXPECT_EQ(r.uscs[1], uint8_t(1 + 6 % 13));  // cell row 6
  EXPECT_EQ(r.rci[2], 10.0f + 159);           // the far corner belongs to the last cell
}

TEST_F(CpuEngineTest, EachTileIsPagedInOncePerQueryAndThenHits) {
  auto engine = MakeEngineWith(64);
  std::vector<double> x(1000), y(1000);
  for (int k = 0; k < 1000; ++k) {  // 1000 points in tile (2, 1) only
    x[k] = info_.grid.origin_x + 16.0 + 7.9 * (k % 100) / 100.0;
    y[k] = info_.grid.origin_y + 8.0 + 7.9 * (k / 100) / 10.0;
  }
  Query(engine.get(), x, y);
  CacheStats s = engine->stats();
  EXPECT_EQ(s.misses, 1u);
  EXPECT_EQ(s.hits, 0u);
  EXPECT_EQ(source_.tile_reads(), 1u);
  Query(engine.get(), x, y);
  s = engine->stats();
  EXPECT_EQ(s.misses, 1u);
  EXPECT_EQ(s.hits, 1u);
  EXPECT_EQ(source_.tile_reads(), 1u);
  EXPECT_GT(s.bytes_paged_in, 0u);
}

TEST_F(CpuEngineTest, ASmallPoolEvictsAndStillAnswersEveryPoint) {
  auto small = MakeEngineWith(4);
  auto big = MakeEngineWith(256);
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> ux(0, 80), uy(0, 48);
  std::vector<double> x(3000), y(3000);
  for (int k = 0; k < 3000; ++k) {
    x[k] = info_.grid.origin_x + ux(rng);
    y[k] = info_.grid.origin_y + uy(rng);
  }
  QueryResult a = Query(small.get(), x, y), b = Query(big.get(), x, y);
  EXPECT_EQ(a.height, b.height);
  EXPECT_EQ(a.normal_z, b.normal_z);
  EXPECT_GT(small->stats().evictions, 0u);
  EXPECT_LE(small->stats().resident_tiles, 4u);
}

TEST_F(CpuEngineTest, ConcurrentQueriesMatchASingleThread) {
  auto shared = MakeEngineWith(8);
  auto reference = MakeEngineWith(256);
  std::vector<std::vector<double>> xs(4), ys(4);
  std::vector<QueryResult> expected(4), got(4);
  for (int t = 0; t < 4; ++t) {
    std::mt19937 rng(100 + t);
    std::uniform_real_distribution<double> ux(0, 80), uy(0, 48);
    for (int k = 0; k < 2000; ++k) {
      xs[t].push_back(info_.grid.origin_x + ux(rng));
      ys[t].push_back(info_.grid.origin_y + uy(rng));
    }
    expected[t] = Query(reference.get(), xs[t], ys[t]);
  }
  std::vector<std::thread> threads;
  std::vector<Status> status(4);
  for (int t = 0; t < 4; ++t) {
    threads.emplace_back([&, t] {
      for (int round = 0; round < 5; ++round) got[t] = Query(shared.get(), xs[t], ys[t], kQueryAll, &status[t]);
    });
  }
  for (auto& th : threads) th.join();
  for (int t = 0; t < 4; ++t) {
    // 8 slots, 4 threads pinning up to 4 each: a query that finds the pool full waits.
    ASSERT_TRUE(status[t].ok()) << status[t].ToString();
    EXPECT_EQ(got[t].height, expected[t].height) << "thread " << t;
  }
}

TEST_F(CpuEngineTest, RefusesNonFiniteAndOutsidePointsNamingThem) {
  auto engine = MakeEngineWith(16);
  Status s;
  QueryResult r = Query(engine.get(), {info_.grid.origin_x + 1, NAN}, {info_.grid.origin_y + 1, info_.grid.origin_y},
                        kQueryAll, &s);
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("x[1]"), std::string::npos) << s.message();
  EXPECT_TRUE(r.height.empty());
  Query(engine.get(), {info_.grid.origin_x + 1, info_.grid.origin_x + 80.01}, {info_.grid.origin_y, info_.grid.origin_y},
        kQueryAll, &s);
  EXPECT_EQ(s.code(), Status::Code::kOutOfRange);
  EXPECT_NE(s.message().find("point 1"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find("hills"), std::string::npos) << s.message();
}

TEST_F(CpuEngineTest, NurbsPatchesAddTheirDetail) {
  NurbsPatch p;
  p.header = NurbsPatchHeader{1, 1, 2, 2, 10.0f, 10.0f, 20.0f, 14.0f};  // spans tiles 0 and 1 in x
  p.data = {0, 0, 1, 1, 0, 0, 1, 1, 0.5f, 1, 0.5f, 1, 0.5f, 1, 0.5f, 1};  // a flat 0.5 m plateau
  ASSERT_TRUE(ValidateNurbsPatch(p).ok());
  source_.AddPatch(terrain_, p);
  auto engine = MakeEngineWith(16);
  const double ox = info_.grid.origin_x, oy = info_.grid.origin_y;
  QueryResult r = Query(engine.get(), {ox + 12, ox + 18, ox + 25}, {oy + 12, oy + 12, oy + 12});
  EXPECT_NEAR(r.height[0], 50.0 + Hills(12, 12) + 0.5, 2e-5);
  EXPECT_NEAR(r.height[1], 50.0 + Hills(18, 12) + 0.5, 2e-5);
  EXPECT_NEAR(r.height[2], 50.0 + Hills(25, 12), 2e-5);
}

TEST_F(CpuEngineTest, UnknownTerrainIsNotFound) {
  auto engine = MakeEngineWith(16);
  const double x = 0, y = 0;
  QueryBatch b{99, &x, &y, 1, kQueryAll};
  QueryResult r;
  EXPECT_EQ(engine->Query(b, &r).code(), Status::Code::kNotFound);
  EXPECT_EQ(engine->FindTerrain("nope").status().code(), Status::Code::kNotFound);
  EXPECT_TRUE(engine->FindTerrain("hills").ok());
}

TEST(EngineOptionsTest, DeviceSoilTilesIsZeroOrAtLeastFourAndTheErrorSaysSo) {
  EngineOptions o;
  EXPECT_TRUE(o.Validate().ok());  // 0: twice soil_cache_tiles
  o.device_soil_tiles = 4;
  EXPECT_TRUE(o.Validate().ok());
  o.device_soil_tiles = 3;
  const Status s = o.Validate();
  EXPECT_EQ(s.code(), Status::Code::kInvalidArgument);
  EXPECT_NE(s.message().find("device_soil_tiles"), std::string::npos) << s.message();
  EXPECT_NE(s.message().find(">= 4"), std::string::npos) << s.message();
}

}  // namespace
}  // namespace vtim
