// TileSource: where the cache pages tiles from. The SQLite store implements it
// (db/), and so does an in-memory source for synthetic terrains (cache/), so that the
// cache builds and tests without SQLite. No SQL or file types appear here.
//
// Thread safety: implementations allow concurrent calls from any thread.
#pragma once

#include <cstdint>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/tile/nurbs_patch.h"
#include "vtim/tile/surface_tile.h"
#include "vtim/tile/terrain_info.h"

namespace vtim {

// An axis-aligned rectangle in a terrain's local coordinates, m.
struct LocalBox {
  double min_x = 0, min_y = 0, max_x = 0, max_y = 0;
};

class TileSource {
 public:
  virtual ~TileSource() = default;

  // Every terrain of the source, ordered by id.
  virtual Status ListTerrains(std::vector<TerrainInfo>* out) = 0;

  // The surface tile at `key`. NotFound when the source has no such tile; Corruption
  // (naming terrain and tile) when it fails its checks.
  virtual Status ReadSurfaceTile(const TileKey& key, SurfaceTile* out) = 0;

  // The detail patches of `terrain` whose rectangle overlaps `box`, ordered by id.
  virtual Status FindPatches(uint32_t terrain, const LocalBox& box, std::vector<NurbsPatch>* out) = 0;
};

}  // namespace vtim
