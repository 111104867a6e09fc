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
// The nodes' rectangle is [0, (nodes_x - 1) * spacing] in x. The terrain's served
// extent reaches edge_margin beyond it on every side: half a pixel for a DEM, whose
// nodes are its pixel centres and whose pixels are areas (the raster's own extent is
// served, cell edges included); 0 for other terrains. Within the margin the ground is
// the edge's, carried outward (the point is clamped into the nodes' rectangle).
// Soil columns, and so loads, cover the nodes' rectangle.
//
// Interpolation. Between nodes the base heights are interpolated bicubically
// (Catmull-Rom, the default: C1, for DEMs and point clouds) or bilinearly (as OpenCRG
// evaluates its roads: a step between two nodes stays a ramp across one cell, with no
// overshoot). docs/MODEL.md, "Base grid".
#pragma once

#include <cmath>
#include <cstdint>

#include "vtim/base/hostdev.h"
#include "vtim/tile/tile_key.h"

namespace vtim {

enum class BaseInterpolation : int32_t {
  kBicubic = 0,   // cubic convolution, a = -1/2 (mechanics/bicubic.h)
  kBilinear = 1,  // bilinear within each cell (OpenCRG's evaluation)
};

struct TerrainGrid {
  uint32_t terrain = 0;   // terrain id
  double origin_x = 0;    // world x of node (0, 0), m
  double origin_y = 0;    // world y of node (0, 0), m
  double z_reference = 0; // stored heights are relative to this, m
  double spacing = 1;     // base grid spacing, m
  int32_t nodes_x = 0;    // number of grid nodes east
  int32_t nodes_y = 0;    // number of grid nodes north
  int32_t tile_cells = 64;  // cells per tile side
  BaseInterpolation interpolation = BaseInterpolation::kBicubic;  // between base-grid nodes
  double edge_margin = 0;  // m the served extent reaches beyond the outer nodes, [0, spacing / 2]

  VTIM_HOSTDEV int32_t cells_x() const { return nodes_x - 1; }
  VTIM_HOSTDEV int32_t cells_y() const { return nodes_y - 1; }
  VTIM_HOSTDEV int32_t tiles_x() const { return (cells_x() + tile_cells - 1) / tile_cells; }
  VTIM_HOSTDEV int32_t tiles_y() const { return (cells_y() + tile_cells - 1) / tile_cells; }
  VTIM_HOSTDEV double tile_size() const { return tile_cells * spacing; }
  VTIM_HOSTDEV double width() const { return cells_x() * spacing; }
  VTIM_HOSTDEV double height() const { return cells_y() * spacing; }

  // True when the local point lies in the nodes' rectangle (edges included).
  VTIM_HOSTDEV bool ContainsLocal(double lx, double ly) const {
    return lx >= 0 && ly >= 0 && lx <= width() && ly <= height();
  }
  // True when the local point lies in the served extent (the nodes' rectangle and
  // the edge margin, edges included). A margin is widened by 1e-9 spacings, so that
  // a point on the raster's own edge, given in world coordinates, is not refused for
  // the rounding of origin - margin (a few 1e-10 m at UTM magnitudes).
  VTIM_HOSTDEV bool ContainsServed(double lx, double ly) const {
    const double m = edge_margin > 0 ? edge_margin + 1e-9 * spacing : 0;
    return lx >= -m && ly >= -m && lx <= width() + m && ly <= height() + m;
  }
  // The served extent in world coordinates, m.
  VTIM_HOSTDEV double served_min_x() const { return origin_x - edge_margin; }
  VTIM_HOSTDEV double served_min_y() const { return origin_y - edge_margin; }
  VTIM_HOSTDEV double served_max_x() const { return origin_x + width() + edge_margin; }
  VTIM_HOSTDEV double served_max_y() const { return origin_y + height() + edge_margin; }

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
