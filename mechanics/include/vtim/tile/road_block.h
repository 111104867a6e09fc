// RoadBlock: the part of an OpenCRG road that one surface tile needs, so that a point
// over the road is evaluated in the road's own (u, v) frame, as OpenCRG evaluates it
// (mechanics/road.h), and not on the terrain's axis-aligned grid.
//
// A road is its reference line P_r (r = 0 .. road_rows - 1, one point per cross
// section, u_increment apart) and its grid of node heights z(r, c) at the long
// sections v_c (c = 0 .. cols - 1, increasing, v to the left of the line). A tile's
// block holds one piece per run of cross sections whose cells reach into the tile:
// the piece's cells, one more cross section before and two after (where the road has
// them: OpenCRG's search for a point's cell reads the reference line there), and the
// long sections its cells span. A road that passes a tile twice (a hairpin) gives it
// two pieces; pieces are ordered by their first cross section, and the first that
// holds a point answers it (the earlier cross section wins where a road folds).
//
// One flat buffer of 4-byte words, so that one copy moves it to the device:
//
//   words 0..7      RoadBlockHeader (32 bytes)
//   then            RoadPieceHeader[piece_count] (48 bytes each)
//   then per piece  at its data_offset (words from the block's start):
//                   x[rows], y[rows]  the reference line, m, local coordinates less
//                                     (x_min, y_min) of the piece (float keeps sub-mm
//                                     at a road's own scale)
//                   v[cols]           the long sections, m
//                   z[rows * cols]    node heights, m relative to the terrain's
//                                     z_reference, index row * cols + col
//
// The stored form wraps the words in the tile block header of tile_codec.h
// (docs/STORE.md, "Road blocks"). Plain data and functions; not synchronised.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "vtim/base/hostdev.h"
#include "vtim/base/status.h"
#include "vtim/tile/terrain_grid.h"

namespace vtim {

constexpr uint32_t kRoadBlockWordsMagic = 0x44525456u;  // "VTRD" in file byte order
constexpr int32_t kMaxRoadPieceCells = 256;  // cross-section cells per piece: bounds a point's search

struct RoadBlockHeader {
  uint32_t magic = kRoadBlockWordsMagic;  // offset 0
  int32_t piece_count = 0;                // offset 4
  int32_t words = 0;                      // offset 8: the whole block, this header included
  int32_t reserved[5] = {};               // offset 12..31: zero
};
static_assert(sizeof(RoadBlockHeader) == 32, "RoadBlockHeader is 32 bytes");

struct RoadPieceHeader {
  int32_t data_offset = 0;  // offset 0: first word of the piece's data
  int32_t first_row = 0;    // offset 4: the road's index of the piece's first cross section
  int32_t rows = 0;         // offset 8: its cross sections, >= 2
  int32_t road_rows = 0;    // offset 12: the road's cross sections (is the last one the road's end?)
  int32_t first_col = 0;    // offset 16: the road's index of its first long section
  int32_t cols = 0;         // offset 20: its long sections, >= 2
  float x_min = 0;          // offset 24: the box of the piece's cells, local m; x, y are
  float y_min = 0;          // offset 28:   stored relative to (x_min, y_min)
  float x_max = 0;          // offset 32
  float y_max = 0;          // offset 36
  int32_t reserved[2] = {}; // offset 40..47: zero
};
static_assert(sizeof(RoadPieceHeader) == 48, "RoadPieceHeader is 48 bytes");

VTIM_HOSTDEV VTIM_INLINE int32_t RoadPieceWords(int32_t rows, int32_t cols) { return 2 * rows + cols + rows * cols; }

// A whole road, as an importer builds it: everything in the terrain's local frame.
struct RoadGrid {
  int32_t rows = 0, cols = 0;
  std::vector<double> x, y;  // [rows] reference line, local m
  std::vector<double> v;     // [cols] long sections, increasing, m
  std::vector<double> z;     // [rows * cols] node heights relative to z_reference, m
};

// One tile's block.
struct TileRoadBlock {
  int32_t tx = 0, ty = 0;
  std::vector<float> block;
};

// The blocks of every tile of `grid` that a cell of `road` reaches into (within 1e-3
// spacings, its box), ordered by ty, then tx: per tile the pieces of the rows of such
// cells. REQUIRES: ValidateRoadGrid(road).ok().
std::vector<TileRoadBlock> CutRoadBlocks(const RoadGrid& road, const TerrainGrid& grid);

// Shapes; values within 1e7 m (local frame); increasing v; a reference line that
// never turns back (each chord P_r-1 P_r+1 at less than a right angle to its segments).
Status ValidateRoadGrid(const RoadGrid& road);

// Every offset and count inside the block, finite values, increasing v: what a
// kernel may rely on before it reads the block. Corruption names what failed.
Status ValidateRoadBlock(const std::vector<float>& block);

}  // namespace vtim
