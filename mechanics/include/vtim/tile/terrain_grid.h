// TerrainGrid: where a terrain's base grid lies and how it is cut into tiles.
// Plain data, host and device.
//
// Frames. World coordinates are those of the terrain's coordinate reference (metres,
// x east, y north). Local coordinates are world minus (origin_x, origin_y): grid node
// (i, j) is at local (i * spacing, j * spacing). Heights are stored relative to
// z_reference so that float32 keeps sub-millimetre resolution at any altitude.
//
// Tiles. A tile holds tile_cells x tile_cells cells of the base grid; tile (tx, ty)
// covers local x in [tx * tile_cells * spacing, (tx + 1) * tile_cells * spacing).
// The terrain's extent is the nodes' rectangle, [0, (nodes_x - 1) * spacing] in x.
#pragma once

#include <cmath>
#include <cstdint>

#include "vtim/base/hostdev.h"
#include "vtim/tile/tile_key.h"

namespace vtim {

struct TerrainGrid {
  uint32_t terrain = 0;   // terrain id
  double origin_x = 0;    // world x of node (0, 0), m
  double origin_y = 0;    // world y of node (0, 0), m
  double z_reference = 0; // stored heights are relative to this, m
  double spacing = 1;     // base grid spacing, m
  int32_t nodes_x = 0;    // number of grid nodes east
  int32_t nodes_y = 0;    // number of grid nodes north
  int32_t tile_cells = 64;  // cells per tile side

  VTIM_HOSTDEV int32_t cells_x() const { return nodes_x - 1; }
  VTIM_HOSTDEV int32_t cells_y() const { return nodes_y - 1; }
  VTIM_HOSTDEV int32_t tiles_x() const { return (cells_x() + tile_cells - 1) / tile_cells; }
  VTIM_HOSTDEV int32_t tiles_y() const { return (cells_y() + tile_cells - 1) / tile_cells; }
  VTIM_HOSTDEV double tile_size() const { return tile_cells * spacing; }
  VTIM_HOSTDEV double width() const { return cells_x() * spacing; }
  VTIM_HOSTDEV double height() const { return cells_y() * spacing; }

  // True when the local point lies in the terrain's extent (edges included).
  VTIM_HOSTDEV bool ContainsLocal(double lx, double ly) const {
    return lx >= 0 && ly >= 0 && lx <= width() && ly <= height();
  }

  // The tile that answers a local point; points on the far edge of the extent belong
  // to the last tile. REQUIRES: ContainsLocal(lx, ly).
  VTIM_HOSTDEV TileKey TileOfLocal(double lx, double ly) const {
    int32_t tx = int32_t(floor(lx / tile_size()));
    int32_t ty = int32_t(floor(ly / tile_size()));
    if (tx >= tiles_x()) tx = tiles_x() - 1;
    if (ty >= tiles_y()) ty = tiles_y() - 1;
    if (tx < 0) tx = 0;
    if (ty < 0) ty = 0;
    return TileKey{terrain, tx, ty};
  }
};

}  // namespace vtim
