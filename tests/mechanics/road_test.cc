// A road in its own (u, v) frame (tile/road_block.h, mechanics/road.h): the blocks
// cut for the tiles under a road, and OpenCRG's evaluation from them, against the
// road's nodes, its own geometry and finite differences.
#include <gtest/gtest.h>

#include <cmath>
#include <cstring>
#include <random>

#include "vtim/mechanics/road.h"
#include "vtim/tile/road_block.h"
#include "vtim/tile/tile_codec.h"

namespace vtim {
namespace {

constexpr double kPi = 3.14159265358979323846;

// A road along a polyline of `points`, long sections at `v`, heights z(r, c).
RoadGrid MakeRoad(const std::vector<std::pair<double, double>>& points, const std::vector<double>& v,
                  double (*z)(int, int)) {
  RoadGrid g;
  g.rows = int32_t(points.size());
  g.cols = int32_t(v.size());
  for (const auto& [x, y] : points) {
    g.x.push_back(x);
    g.y.push_back(y);
  }
  g.v = v;
  for (int r = 0; r < g.rows; ++r) {
    for (int c = 0; c < g.cols; ++c) g.z.push_back(z(r, c));
  }
  return g;
}

double Bumpy(int r, int c) { return 0.05 * std::sin(0.7 * r) + 0.01 * c * c - 0.002 * r * c; }

// 41 cross sections 0.5 m apart on an arc of 12 m radius, 3 m wide, long sections
// spaced unevenly (as the OpenCRG distribution's curved example).
RoadGrid Arc() {
  std::vector<std::pair<double, double>> p;
  const double R = 12, du = 0.5;
  for (int r = 0; r <= 40; ++r) {
    const double a = r * du / R;
    p.emplace_back(2 + R * std::sin(a), 2.5 + R * (1 - std::cos(a)));
  }
  return MakeRoad(p, {-1.5, -1.25, -1.0, 0.0, 1.0, 1.25, 1.5}, Bumpy);
}

TerrainGrid Grid(double spacing, int tile_cells, int nodes) {
  TerrainGrid g;
  g.terrain = 1;
  g.spacing = spacing;
  g.tile_cells = tile_cells;
  g.nodes_x = g.nodes_y = nodes;
  return g;
}

// The point of cell (r, r + 1) at fraction s along it and distance v from its line,
// in OpenCRG's geometry: between the normals of the chords P_r-1 P_r+1 through P_r
// and P_r P_r+2 through P_r+1, on the line at v from the segment.
void CellPoint(const RoadGrid& g, int r, double s, double v, double* x, double* y) {
  const int n = g.rows;
  const double dx = g.x[r + 1] - g.x[r], dy = g.y[r + 1] - g.y[r], len = std::hypot(dx, dy);
  const double nx = -dy / len, ny = dx / len;
  auto corner = [&](int at, int from, int to, double* cx, double* cy) {
    const double tx = g.x[to] - g.x[from], ty = g.y[to] - g.y[from], tl = std::hypot(tx, ty);
    const double mx = -ty / tl, my = tx / tl, cos = mx * nx + my * ny;
    *cx = g.x[at] + v * mx / cos;
    *cy = g.y[at] + v * my / cos;
  };
  double ax, ay, bx, by;
  corner(r, std::max(r - 1, 0), r + 1, &ax, &ay);
  corner(r + 1, r, std::min(r + 2, n - 1), &bx, &by);
  *x = (1 - s) * ax + s * bx;
  *y = (1 - s) * ay + s * by;
}

// The bilinear height of cell (r, c) at (s, t).
double CellHeight(const RoadGrid& g, int r, int c, double s, double t) {
  auto Z = [&](int rr, int cc) { return g.z[size_t(rr) * g.cols + cc]; };
  return (1 - s) * ((1 - t) * Z(r, c) + t * Z(r, c + 1)) + s * ((1 - t) * Z(r + 1, c) + t * Z(r + 1, c + 1));
}

struct Blocks {
  TerrainGrid grid;
  std::vector<TileRoadBlock> blocks;
  const float* At(int32_t tx, int32_t ty) const {
    for (const TileRoadBlock& b : blocks) {
      if (b.tx == tx && b.ty == ty) return b.block.data();
    }
    return nullptr;
  }
  bool Evaluate(double x, double y, SurfaceSample* s) const {
    const TileKey k = grid.TileOfLocal(x, y);
    return EvaluateRoad(At(k.tx, k.ty), float(x), float(y), s);
  }
};

Blocks Cut(const RoadGrid& road, const TerrainGrid& grid) {
  EXPECT_TRUE(ValidateRoadGrid(road).ok());
  Blocks b{grid, CutRoadBlocks(road, grid)};
  for (const TileRoadBlock& t : b.blocks) EXPECT_TRUE(ValidateRoadBlock(t.block).ok()) << t.tx << ", " << t.ty;
  return b;
}

TEST(RoadBlock, PointsBetweenTheNodesAreTheBilinearPatchOfTheirCell) {
  const RoadGrid road = Arc();
  const Blocks b = Cut(road, Grid(0.25, 16, 97));
  ASSERT_GT(b.blocks.size(), 4u);
  std::mt19937 rng(3);
  std::uniform_real_distribution<double> unit(0.01, 0.99);
  double worst = 0;
  for (int r = 0; r + 1 < road.rows; ++r) {
    for (int c = 0; c + 1 < road.cols; ++c) {
      for (int k = 0; k < 6; ++k) {
        const double s = unit(rng), t = unit(rng), v = road.v[c] + t * (road.v[c + 1] - road.v[c]);
        double x, y;
        CellPoint(road, r, s, v, &x, &y);
        SurfaceSample got;
        ASSERT_TRUE(b.Evaluate(x, y, &got)) << r << ", " << c;
        worst = std::max(worst, std::fabs(got.height - CellHeight(road, r, c, s, t)));
      }
    }
  }
  EXPECT_LT(worst, 2e-6);
}

TEST(RoadBlock, SlopesAreTheDerivativesOfTheHeights) {
  const RoadGrid road = Arc();
  const Blocks b = Cut(road, Grid(0.25, 16, 97));
  std::mt19937 rng(5);
  std::uniform_real_distribution<double> unit(0.1, 0.9);
  const double h = 1e-3;
  for (int k = 0; k < 400; ++k) {
    const int r = int(rng() % uint32_t(road.rows - 1)), c = int(rng() % uint32_t(road.cols - 1));
    const double s = unit(rng), v = road.v[c] + unit(rng) * (road.v[c + 1] - road.v[c]);
    double x, y;
    CellPoint(road, r, s, v, &x, &y);
    SurfaceSample at, e, w, n, so;
    ASSERT_TRUE(b.Evaluate(x, y, &at) && b.Evaluate(x + h, y, &e) && b.Evaluate(x - h, y, &w) &&
                b.Evaluate(x, y + h, &n) && b.Evaluate(x, y - h, &so));
    EXPECT_NEAR(at.dhdx, (e.height - w.height) / (2 * h), 2e-3) << r << ", " << c;
    EXPECT_NEAR(at.dhdy, (n.height - so.height) / (2 * h), 2e-3) << r << ", " << c;
  }
}

TEST(RoadBlock, NeighbouringTilesAgreeOnTheirCommonEdge) {
  const RoadGrid road = Arc();
  const Blocks b = Cut(road, Grid(0.25, 16, 97));
  int compared = 0;
  for (double y = 0; y < 16; y += 0.01) {
    const double x = 8.0;  // the edge between tiles 1 and 2
    SurfaceSample left, right;
    const TileKey k = b.grid.TileOfLocal(x, y);
    const bool in_left = EvaluateRoad(b.At(k.tx - 1, k.ty), float(x), float(y), &left);
    const bool in_right = EvaluateRoad(b.At(k.tx, k.ty), float(x), float(y), &right);
    EXPECT_EQ(in_left, in_right) << y;
    if (!in_left || !in_right) continue;
    EXPECT_NEAR(left.height, right.height, 1e-6) << y;
    EXPECT_NEAR(left.dhdx, right.dhdx, 1e-4) << y;
    ++compared;
  }
  EXPECT_GT(compared, 100);
}

TEST(RoadBlock, PointsBeyondTheRoadsEdgesAndEndsAreLeftToTheGrid) {
  const RoadGrid road = Arc();
  const Blocks b = Cut(road, Grid(0.25, 16, 97));
  double x, y;
  SurfaceSample s;
  CellPoint(road, 10, 0.5, 1.6, &x, &y);  // beyond the left edge
  EXPECT_FALSE(b.Evaluate(x, y, &s));
  CellPoint(road, 10, 0.5, -1.6, &x, &y);  // beyond the right edge
  EXPECT_FALSE(b.Evaluate(x, y, &s));
  EXPECT_FALSE(b.Evaluate(road.x[0] - 0.1, road.y[0], &s));  // before the start
  CellPoint(road, 10, 0.5, 1.49, &x, &y);
  EXPECT_TRUE(b.Evaluate(x, y, &s));
}

// A hairpin: out along y = 1, round a half circle, back along y = 7. The first tile
// holds both straights but not the turn: two pieces, each branch answered by its own
// cross sections.
TEST(RoadBlock, ARoadThatPassesATileTwiceGivesItTwoPieces) {
  std::vector<std::pair<double, double>> p;
  for (int k = 0; k <= 22; ++k) p.emplace_back(1 + 0.5 * k, 1.0);  // to x = 12
  for (int k = 1; k < 19; ++k) {
    const double a = -kPi / 2 + kPi * k / 19;
    p.emplace_back(12 + 3 * std::cos(a), 4 + 3 * std::sin(a));
  }
  for (int k = 0; k <= 22; ++k) p.emplace_back(12 - 0.5 * k, 7.0);
  const RoadGrid road = MakeRoad(p, {-1, 0, 1}, [](int r, int c) { return 0.01 * r + 0.001 * c; });
  const Blocks b = Cut(road, Grid(0.25, 32, 81));
  const float* first = b.At(0, 0);
  ASSERT_NE(first, nullptr);
  RoadBlockHeader h;
  std::memcpy(static_cast<void*>(&h), first, sizeof(h));
  EXPECT_EQ(h.piece_count, 2);
  SurfaceSample out, back;
  ASSERT_TRUE(b.Evaluate(4.25, 1.0, &out));
  ASSERT_TRUE(b.Evaluate(4.25, 7.0, &back));
  EXPECT_NEAR(out.height, 0.01 * 6.5 + 0.001, 1e-6);                 // row 6.5 of the way out, v = 0
  EXPECT_NEAR(back.height, 0.01 * (22 + 18 + 1 + 15.5) + 0.001, 1e-6);  // row 56.5 on the way back
  // With tiles of 16 m the whole hairpin is one piece: OpenCRG's search from the
  // nearest reference point still answers each branch from its own rows.
  const Blocks whole = Cut(road, Grid(0.25, 64, 81));
  std::memcpy(static_cast<void*>(&h), whole.At(0, 0), sizeof(h));
  EXPECT_EQ(h.piece_count, 1);
  for (double x = 1.1; x < 11.9; x += 0.37) {
    ASSERT_TRUE(whole.Evaluate(x, 1.0, &out)) << x;
    ASSERT_TRUE(whole.Evaluate(x, 7.0, &back)) << x;
    EXPECT_NEAR(out.height, 0.01 * (x - 1) / 0.5 + 0.001, 1e-5) << x;
    EXPECT_NEAR(back.height, 0.01 * (41 + (12 - x) / 0.5) + 0.001, 1e-5) << x;
  }
}

TEST(RoadBlock, AStoredBlockIsCheckedBeforeItIsRead) {
  const RoadGrid road = Arc();
  const Blocks b = Cut(road, Grid(0.25, 16, 97));
  const TileKey key{1, b.blocks[0].tx, b.blocks[0].ty};
  const std::string stored = EncodeRoadBlock(key, b.blocks[0].block);
  std::vector<float> back;
  ASSERT_TRUE(DecodeRoadBlock(stored, key, &back).ok());
  EXPECT_EQ(back, b.blocks[0].block);
  EXPECT_EQ(DecodeRoadBlock(stored, TileKey{1, key.tx + 1, key.ty}, &back).code(), Status::Code::kCorruption);
  // A piece whose data would run past the block's end, sealed with a good checksum.
  std::vector<float> bad = b.blocks[0].block;
  RoadPieceHeader p;
  std::memcpy(static_cast<void*>(&p), bad.data() + 8, sizeof(p));
  p.data_offset = int32_t(bad.size()) - 4;
  std::memcpy(bad.data() + 8, &p, sizeof(p));
  const Status s = DecodeRoadBlock(EncodeRoadBlock(key, bad), key, &back);
  EXPECT_EQ(s.code(), Status::Code::kCorruption);
  EXPECT_NE(s.message().find("outside the block"), std::string::npos) << s.ToString();
}

}  // namespace
}  // namespace vtim
