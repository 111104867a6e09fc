#include "vtim/tile/terrain_rasters.h"

#include <algorithm>

namespace vtim {

SurfaceTile CutSurfaceTile(const TerrainGrid& grid, const TerrainRasters& r, int32_t tx, int32_t ty) {
  const int n = grid.tile_cells;
  SurfaceTile t;
  t.key = TileKey{grid.terrain, tx, ty};
  t.Resize(n);
  const int i0 = tx * n, j0 = ty * n;
  for (int j = -kHaloLow; j <= n + kHaloHigh - 1; ++j) {
    const int gj = std::clamp(j0 + j, 0, r.nodes_y - 1);
    for (int i = -kHaloLow; i <= n + kHaloHigh - 1; ++i) {
      const int gi = std::clamp(i0 + i, 0, r.nodes_x - 1);
      t.HeightAt(i, j) = r.HeightAt(gi, gj);
    }
  }
  for (int j = 0; j < n; ++j) {
    const int gj = std::clamp(j0 + j, 0, r.cells_y() - 1);
    for (int i = 0; i < n; ++i) {
      const int gi = std::clamp(i0 + i, 0, r.cells_x() - 1);
      t.rci[size_t(j) * n + i] = r.rci[size_t(gj) * r.cells_x() + gi];
      t.uscs[size_t(j) * n + i] = r.uscs[size_t(gj) * r.cells_x() + gi];
    }
  }
  return t;
}

std::vector<uint8_t> CutFilledNodes(const TerrainGrid& grid, const TerrainRasters& r, int32_t tx, int32_t ty) {
  if (r.filled.empty()) return {};
  const int n = grid.tile_cells;
  const int i0 = tx * n, j0 = ty * n;
  std::vector<uint8_t> bits((size_t(n + 1) * size_t(n + 1) + 7) / 8, 0);
  bool any = false;
  for (int j = 0; j <= n; ++j) {
    const int gj = std::min(j0 + j, r.nodes_y - 1);  // beyond the terrain: its edge node
    for (int i = 0; i <= n; ++i) {
      const int gi = std::min(i0 + i, r.nodes_x - 1);
      if (!r.filled[size_t(gj) * r.nodes_x + gi]) continue;
      const size_t b = size_t(j) * size_t(n + 1) + size_t(i);
      bits[b / 8] |= uint8_t(1u << (b % 8));
      any = true;
    }
  }
  if (!any) bits.clear();
  return bits;
}

void PasteSurfaceTile(const TerrainGrid& grid, const SurfaceTile& t, TerrainRasters* r) {
  const int n = grid.tile_cells;
  const int i0 = t.key.tx * n, j0 = t.key.ty * n;
  for (int j = 0; j <= n; ++j) {
    if (j0 + j >= r->nodes_y) break;
    for (int i = 0; i <= n; ++i) {
      if (i0 + i >= r->nodes_x) break;
      r->HeightAt(i0 + i, j0 + j) = t.HeightAt(i, j);
    }
  }
  for (int j = 0; j < n && j0 + j < r->cells_y(); ++j) {
    for (int i = 0; i < n && i0 + i < r->cells_x(); ++i) {
      r->rci[size_t(j0 + j) * r->cells_x() + i0 + i] = t.rci[size_t(j) * n + i];
      r->uscs[size_t(j0 + j) * r->cells_x() + i0 + i] = t.uscs[size_t(j) * n + i];
    }
  }
}

}  // namespace vtim
