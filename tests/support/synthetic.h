// Synthetic terrains for tests: rasters filled from a formula, so that results can
// be checked against the formula itself.
#pragma once

#include <functional>

#include "vtim/tile/terrain_info.h"
#include "vtim/tile/terrain_rasters.h"

namespace vtim::testing {

// A terrain of nodes_x x nodes_y nodes at `spacing`, heights h(x, y) (local, m,
// relative to z_reference), RCI = 10 + i (cell column) and USCS cycling through
// GW..CH by cell row.
inline TerrainRasters MakeRasters(const TerrainGrid& g, const std::function<double(double, double)>& h) {
  TerrainRasters r;
  r.Resize(g.nodes_x, g.nodes_y);
  for (int j = 0; j < g.nodes_y; ++j) {
    for (int i = 0; i < g.nodes_x; ++i) r.HeightAt(i, j) = float(h(i * g.spacing, j * g.spacing));
  }
  for (int j = 0; j < g.cells_y(); ++j) {
    for (int i = 0; i < g.cells_x(); ++i) {
      r.rci[size_t(j) * g.cells_x() + i] = float(10 + i);
      r.uscs[size_t(j) * g.cells_x() + i] = uint8_t(1 + j % 13);
    }
  }
  return r;
}

inline TerrainInfo MakeInfo(const std::string& name, int nodes_x, int nodes_y, double spacing, int tile_cells = 16) {
  TerrainInfo info;
  info.name = name;
  info.grid.nodes_x = nodes_x;
  info.grid.nodes_y = nodes_y;
  info.grid.spacing = spacing;
  info.grid.tile_cells = tile_cells;
  info.grid.origin_x = 1000.0;
  info.grid.origin_y = 2000.0;
  info.grid.z_reference = 50.0;
  return info;
}

}  // namespace vtim::testing
