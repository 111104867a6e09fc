// SurfaceSampler: the undisturbed surface of a terrain (bicubic base grid, or an OpenCRG
// road's own evaluation over the road, plus NURBS detail: the same host/device
// functions the engine evaluates) and its cells' RCI and USCS class, read tile by
// tile from a read-only Store and kept in a small cache. It also gives the density a
// soil column starts at where no load has been, as the engine would create it
// (docs/MODEL.md, "Initial state").
//
// Thread safety: none. REQUIRES: the Store outlives the sampler.
#pragma once

#include <map>
#include <vector>

#include "vtim/db/store.h"
#include "vtim/mechanics/surface.h"

namespace vtim::inspect {

class SurfaceSampler {
 public:
  SurfaceSampler(Store* store, const TerrainInfo& terrain) : store_(store), terrain_(terrain) {}

  // Undisturbed height, world z (m), at local (x, y), clamped into the extent.
  StatusOr<double> Undisturbed(double lx, double ly);
  // The density (kg/m^3) a new column at local (x, y) gets: from the class and RCI of
  // the cell under it, clamped into the extent, as TerrainEngine creates soil tiles.
  StatusOr<float> InitialDensity(double lx, double ly);

 private:
  struct Tile {
    SurfaceTile surface;
    std::vector<NurbsPatch> patches;
    std::vector<const NurbsPatchHeader*> headers;
    std::vector<const float*> data;
  };
  StatusOr<Tile*> TileAt(double lx, double ly);  // lx, ly clamped into the extent

  static constexpr size_t kMaxCachedTiles = 256;  // about 10 MB of 64-cell tiles
  Store* store_;
  TerrainInfo terrain_;
  std::map<std::pair<int32_t, int32_t>, Tile> tiles_;
  std::vector<SoilParameters> classes_;  // read on first use
};

}  // namespace vtim::inspect
