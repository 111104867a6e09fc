// The engine's query path over an OpenCRG road whose blocks come with its tiles (a
// MemoryTileSource; the GPU test compares the device with this): points inside the
// road's cells are the bilinear patch of their cell in the road's own frame, and a
// node is answered with its height.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "support/synthetic.h"
#include "vtim/cache/memory_tile_source.h"
#include "vtim/cache/terrain_engine.h"

namespace vtim {
namespace {

double Hills(double x, double y) { return 2.0 * std::sin(0.11 * x) * std::cos(0.07 * y) + 0.01 * x; }

TEST(CpuEngine, AnOpenCrgRoadIsAnsweredInItsOwnFrameFromItsTilesBlocks) {
  MemoryTileSource src;
  TerrainInfo info = testing::MakeInfo("road", 161, 129, 0.25, 16);
  info.grid.interpolation = BaseInterpolation::kBilinear;
  TerrainRasters r = testing::MakeRasters(info.grid, Hills);
  RoadGrid road;
  road.rows = 61;  // cross sections 0.5 m apart on an arc of 15 m radius, 3 m wide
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
  const uint32_t id = src.AddTerrain(info, r);
  info.grid.terrain = id;
  EngineOptions o;
  o.cache_tiles = 16;
  TerrainEngine cpu(&src, o);
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> inner(0.01, 0.99);
  double worst = 0;
  for (int k = 0; k < 4000; ++k) {
    const int rr = int(rng() % uint32_t(road.rows - 1)), c = int(rng() % uint32_t(road.cols - 1));
    const double s = inner(rng), t = inner(rng), v = road.v[c] + t * (road.v[c + 1] - road.v[c]);
    const double dx = road.x[rr + 1] - road.x[rr], dy = road.y[rr + 1] - road.y[rr], len = std::hypot(dx, dy);
    // OpenCRG's geometry: between the normals of the chords through the cell's cross
    // sections, on the line at v from its segment.
    auto corner = [&](int at, int from, int to, double* cx, double* cy) {
      const double tx = road.x[to] - road.x[from], ty = road.y[to] - road.y[from], tl = std::hypot(tx, ty);
      const double cos = (-ty * -dy + tx * dx) / (tl * len);
      *cx = road.x[at] + v * (-ty / tl) / cos;
      *cy = road.y[at] + v * (tx / tl) / cos;
    };
    double ax, ay, bx, by;
    corner(rr, std::max(rr - 1, 0), rr + 1, &ax, &ay);
    corner(rr + 1, rr, std::min(rr + 2, road.rows - 1), &bx, &by);
    const double px = info.grid.origin_x + (1 - s) * ax + s * bx, py = info.grid.origin_y + (1 - s) * ay + s * by;
    auto Z = [&](int a, int b) { return road.z[size_t(a) * road.cols + b]; };
    const double want = info.grid.z_reference + (1 - s) * ((1 - t) * Z(rr, c) + t * Z(rr, c + 1)) +
                        s * ((1 - t) * Z(rr + 1, c) + t * Z(rr + 1, c + 1));
    QueryResult q;
    const QueryBatch b{id, &px, &py, 1, kQueryAll};
    ASSERT_TRUE(cpu.Query(b, &q).ok());
    worst = std::max(worst, std::fabs(q.undisturbed_height[0] - want));
  }
  EXPECT_LT(worst, 1e-5);
  QueryResult on;
  const double nx = info.grid.origin_x + road.x[20], ny = info.grid.origin_y + road.y[20];
  const QueryBatch batch{id, &nx, &ny, 1, kQueryAll};
  ASSERT_TRUE(cpu.Query(batch, &on).ok());
  EXPECT_NEAR(on.undisturbed_height[0], info.grid.z_reference + 0.03 * std::sin(0.9 * 20) + 0.02 * 3 - 0.5, 1e-5);
}

}  // namespace
}  // namespace vtim
