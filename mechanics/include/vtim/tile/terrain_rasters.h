// TerrainRasters: a whole terrain's base grid in memory, as an importer builds it
// before cutting it into tiles, and as it is put back together from tiles. Not
// synchronised.
#pragma once

#include <cstdint>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/tile/road_block.h"
#include "vtim/tile/surface_tile.h"
#include "vtim/tile/terrain_grid.h"

namespace vtim {

struct TerrainRasters {
  int32_t nodes_x = 0, nodes_y = 0;
  std::vector<float> height;  // nodes_x * nodes_y, m relative to z_reference, rows north
  std::vector<float> rci;     // (nodes_x - 1) * (nodes_y - 1), per cell
  std::vector<uint8_t> uscs;  // per cell, Uscs codes
  // Per node, 1 where the height was filled (a DEM's NODATA), not measured; empty
  // when every node was measured. Resize empties it.
  std::vector<uint8_t> filled;
  // The OpenCRG road's blocks of the tiles under it (road_block.h); empty for a terrain
  // without a road. Resize empties it.
  std::vector<TileRoadBlock> road_blocks;

  void Resize(int32_t nx, int32_t ny) {
    nodes_x = nx;
    nodes_y = ny;
    height.assign(size_t(nx) * ny, 0.0f);
    rci.assign(size_t(nx - 1) * (ny - 1), 0.0f);
    uscs.assign(size_t(nx - 1) * (ny - 1), 0);
    filled.clear();
    road_blocks.clear();
  }
  int32_t cells_x() const { return nodes_x - 1; }
  int32_t cells_y() const { return nodes_y - 1; }
  float& HeightAt(int i, int j) { return height[size_t(j) * nodes_x + i]; }
  float HeightAt(int i, int j) const { return height[size_t(j) * nodes_x + i]; }
};

// The tile (tx, ty) of `grid` cut from `rasters`, halo included (edge nodes repeated
// beyond the terrain; cells beyond it copy the nearest cell).
// REQUIRES: rasters match grid's nodes_x and nodes_y.
SurfaceTile CutSurfaceTile(const TerrainGrid& grid, const TerrainRasters& rasters, int32_t tx, int32_t ty);

// The filled-node mask of tile (tx, ty) (TileSource::ReadFilledNodes's layout); empty
// when no node of the tile was filled.
std::vector<uint8_t> CutFilledNodes(const TerrainGrid& grid, const TerrainRasters& rasters, int32_t tx, int32_t ty);

// Writes `tile` back into `rasters` (the inverse of CutSurfaceTile over the tile's
// own nodes and cells).
void PasteSurfaceTile(const TerrainGrid& grid, const SurfaceTile& tile, TerrainRasters* rasters);

}  // namespace vtim
