// SurfaceTile: the undisturbed surface of one tile, as the cache and the mechanics
// use it: base heights with a halo, Rating Cone Index and USCS class per cell.
//
// Heights are samples at grid nodes. A tile of N cells stores the nodes from
// tx*N - kHaloLow to tx*N + N + kHaloHigh - 1 in each direction, (N + 3)^2 samples,
// so that every point of the tile can be interpolated bicubically from the tile alone
// (no neighbour lookups inside a kernel). Nodes beyond the terrain's edge repeat the
// edge node. RCI and USCS are per cell (the value at the cell centre). A tile under an
// OpenCRG road also carries the road's pieces over it (road_block.h).
//
// Row-major: index = row * stride + column, rows going north. The stored (encoded)
// form is in tile_codec.h; docs/STORE.md gives it byte by byte.
#pragma once

#include <cstdint>
#include <vector>

#include "vtim/tile/tile_key.h"

namespace vtim {

constexpr int kHaloLow = 1;   // halo nodes before the tile's first node
constexpr int kHaloHigh = 2;  // halo nodes after its last cell (the far node and one more)

VTIM_HOSTDEV VTIM_INLINE int HeightStride(int cells) { return cells + kHaloLow + kHaloHigh; }

struct SurfaceTile {
  TileKey key;
  int32_t cells = 0;              // N, cells per side
  std::vector<float> height;      // (N+3)^2, m relative to the terrain's z_reference
  std::vector<float> rci;         // N^2, Rating Cone Index (dimensionless, as surveyed)
  std::vector<uint8_t> uscs;      // N^2, vtim::Uscs codes
  // The OpenCRG road over the tile (road_block.h), which answers the points over it;
  // empty where no road is. Not part of the tile's payload: stored beside it.
  std::vector<float> road;

  void Resize(int32_t n) {
    cells = n;
    height.assign(size_t(HeightStride(n)) * HeightStride(n), 0.0f);
    rci.assign(size_t(n) * n, 0.0f);
    uscs.assign(size_t(n) * n, 0);
  }
  // Node (i, j) relative to the tile's first node; i, j in [-1, N + 1].
  float& HeightAt(int i, int j) { return height[size_t(j + kHaloLow) * HeightStride(cells) + (i + kHaloLow)]; }
  float HeightAt(int i, int j) const { return height[size_t(j + kHaloLow) * HeightStride(cells) + (i + kHaloLow)]; }
};

}  // namespace vtim
