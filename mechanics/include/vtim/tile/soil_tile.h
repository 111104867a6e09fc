// SoilTile: the layered soil state of columns x columns soil columns, created on the
// first load at a place and kept in the store's soil_tile table (versioned). Its key uses
// soil-tile coordinates: tile (tx, ty) holds columns I in [tx C, (tx + 1) C) (C =
// columns), and column I, J has its centre at local ((I + 0.5) s, (J + 0.5) s) with s
// the terrain's soil grid spacing. Nodes are stored column by column, top layer first.
#pragma once

#include <cstdint>
#include <vector>

#include "vtim/tile/soil_layout.h"
#include "vtim/tile/tile_key.h"

namespace vtim {

struct SoilTile {
  TileKey key;
  int32_t columns = 0;               // C per side
  int32_t layers = 0;
  std::vector<uint8_t> soil_class;   // C^2, Uscs codes
  std::vector<SoilColumn> column;    // C^2
  std::vector<SoilNode> nodes;       // C^2 * layers

  void Resize(int32_t c, int32_t l) {
    columns = c;
    layers = l;
    soil_class.assign(size_t(c) * c, 0);
    column.assign(size_t(c) * c, SoilColumn());
    nodes.assign(size_t(c) * c * l, SoilNode());
  }
  size_t bytes() const { return soil_class.size() + column.size() * sizeof(SoilColumn) + nodes.size() * sizeof(SoilNode); }
};

}  // namespace vtim
