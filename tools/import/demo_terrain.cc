#include "demo_terrain.h"

#include <cmath>

#include "terrain_import.h"

namespace vtim::tools {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kWidth = 400, kDepth = 300, kSpacing = 0.5, kDatum = 100;

// Clamped uniform knots for `count` control points of degree 3 on [0, 1].
std::vector<float> ClampedKnots(int count) {
  std::vector<float> k;
  const int spans = count - 3;
  for (int i = 0; i < 4; ++i) k.push_back(0.0f);
  for (int i = 1; i < spans; ++i) k.push_back(float(i) / float(spans));
  for (int i = 0; i < 4; ++i) k.push_back(1.0f);
  return k;
}

NurbsPatch MakePatch(float x0, float y0, float x1, float y1, int cu, int cv, const std::vector<float>& z,
                     const std::vector<float>& w) {
  NurbsPatch p;
  p.header = NurbsPatchHeader{3, 3, cu, cv, x0, y0, x1, y1};
  p.data = ClampedKnots(cu);
  const std::vector<float> kv = ClampedKnots(cv);
  p.data.insert(p.data.end(), kv.begin(), kv.end());
  for (size_t k = 0; k < z.size(); ++k) {
    p.data.push_back(z[k]);
    p.data.push_back(w[k]);
  }
  return p;
}

}  // namespace

double DemoBaseHeight(double x, double y) {
  return kDatum + 3.0 * std::sin(2 * kPi * x / 180.0) * std::cos(2 * kPi * y / 140.0) +
         1.5 * std::sin(2 * kPi * (x + y) / 90.0) + 0.01 * x;
}

NurbsPatch MakeBumpPatch(float x0, float y0, float size, float height) {
  // 7 x 7 control points; the two outer rings are zero, so value and slope vanish on
  // the border and the bump joins the base surface smoothly (C1).
  const int n = 7;
  std::vector<float> z(n * n, 0.0f), w(n * n, 1.0f);
  for (int j = 2; j <= 4; ++j) {
    for (int i = 2; i <= 4; ++i) z[j * n + i] = (i == 3 && j == 3) ? 1.6f * height : 0.8f * height;
  }
  return MakePatch(x0, y0, x0 + size, y0 + size, n, n, z, w);
}

Status BuildDemoTerrain(Store* store, const std::string& name, std::string* report) {
  TerrainInfo info;
  info.name = name;
  info.crs = "LOCAL";
  info.description = "vtim demo: rolling hills, NURBS bumps and washboard, CL and SM soils, RCI 40 to 160";
  TerrainGrid& g = info.grid;
  g.spacing = kSpacing;
  g.nodes_x = int32_t(kWidth / kSpacing) + 1;
  g.nodes_y = int32_t(kDepth / kSpacing) + 1;
  g.z_reference = kDatum;
  g.tile_cells = 64;
  TerrainRasters r;
  r.Resize(g.nodes_x, g.nodes_y);
  for (int j = 0; j < g.nodes_y; ++j) {
    for (int i = 0; i < g.nodes_x; ++i) r.HeightAt(i, j) = float(DemoBaseHeight(i * kSpacing, j * kSpacing) - kDatum);
  }
  for (int j = 0; j < g.cells_y(); ++j) {
    for (int i = 0; i < g.cells_x(); ++i) {
      const double x = (i + 0.5) * kSpacing, y = (j + 0.5) * kSpacing;
      const size_t c = size_t(j) * g.cells_x() + i;
      r.rci[c] = float(40.0 + 120.0 * x / kWidth);
      const double boundary = 200.0 + 20.0 * std::sin(2 * kPi * y / 150.0);
      r.uscs[c] = uint8_t(x < boundary ? Uscs::kCL : Uscs::kSM);
    }
  }
  VTIM_RETURN_IF_ERROR(store->BeginWrite());
  Status s = [&]() -> Status {
    StatusOr<uint32_t> id = store->CreateTerrain(&info);
    if (!id.ok()) return id.status();
    float lo = 1e30f, hi = -1e30f;
    for (float h : r.height) {
      lo = std::min(lo, h);
      hi = std::max(hi, h);
    }
    VTIM_RETURN_IF_ERROR(store->SetHeightRange(*id, kDatum + lo, kDatum + hi));
    // A soil grid the CPU backend steps at simulator rates: 10 cm columns, 12 layers of
    // 5 cm to 0.6 m (the paper's 0.2 in x 24 in grid is for the GPU).
    VTIM_RETURN_IF_ERROR(store->SetSoilGrid(*id, kDemoSoilSpacing, std::vector<double>(kDemoLayers, kDemoLayer)));
    VTIM_RETURN_IF_ERROR(RewriteTiles(store, info, r));
    int patches = 0;
    // A bump course: eight 4 m bumps, 12 cm high, across the track at y = 150 m.
    for (int k = 0; k < 8; ++k) {
      NurbsPatch p = MakeBumpPatch(float(120 + 8 * k), 148.0f, 4.0f, 0.12f);
      VTIM_RETURN_IF_ERROR(store->AddNurbsPatch(*id, &p));
      ++patches;
    }
    // A rational washboard: 24 m x 8 m of 3 cm ridges, heavier weights on the ridges.
    const int cu = 27, cv = 7;
    std::vector<float> z(cu * cv, 0.0f), w(cu * cv, 1.0f);
    for (int j = 2; j < cv - 2; ++j) {
      for (int i = 2; i < cu - 2; ++i) {
        z[j * cu + i] = (i % 2 == 0) ? 0.03f : -0.03f;
        w[j * cu + i] = (i % 2 == 0) ? 2.0f : 1.0f;
      }
    }
    NurbsPatch wash = MakePatch(240.0f, 120.0f, 264.0f, 128.0f, cu, cv, z, w);
    VTIM_RETURN_IF_ERROR(store->AddNurbsPatch(*id, &wash));
    ++patches;
    *report += "demo terrain '" + name + "': " + std::to_string(g.nodes_x) + " x " + std::to_string(g.nodes_y) +
               " nodes at " + std::to_string(kSpacing) + " m, " + std::to_string(g.tiles_x() * g.tiles_y()) +
               " tiles, " + std::to_string(patches) + " NURBS patches\n";
    return Status::Ok();
  }();
  if (!s.ok()) {
    store->Rollback();
    return s;
  }
  return store->Commit();
}

}  // namespace vtim::tools
