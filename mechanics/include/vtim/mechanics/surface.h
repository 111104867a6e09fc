// The undisturbed surface of one tile: bicubic (or bilinear) base heights, or an OpenCRG
// road's own evaluation where the road is (mechanics/road.h), plus the NURBS detail
// patches that overlap the tile. Host and device: the CPU query path calls this per
// point and the CUDA surface kernel per thread.
#pragma once

#include "vtim/base/hostdev.h"
#include "vtim/mechanics/bicubic.h"
#include "vtim/mechanics/nurbs.h"
#include "vtim/mechanics/road.h"
#include "vtim/tile/surface_tile.h"

namespace vtim {

// A tile as the evaluator sees it: pointers into the cache's memory, no ownership.
struct SurfaceTileView {
  HaloGridView base;       // base heights (m, relative to z_reference) with halo
  float origin_x = 0;      // local coordinates of the tile's node (0, 0), m
  float origin_y = 0;
  int patch_count = 0;     // detail patches overlapping the tile
  const NurbsPatchHeader* const* patch_headers = nullptr;  // [patch_count]
  const float* const* patch_data = nullptr;                // [patch_count]
  const float* road = nullptr;  // the tile's road block (road_block.h); null where no road is
};

// Undisturbed height (relative to z_reference) and slopes at local (x, y).
VTIM_HOSTDEV VTIM_INLINE SurfaceSample EvaluateUndisturbed(const SurfaceTileView& t, float x, float y) {
  SurfaceSample s;
  if (!EvaluateRoad(t.road, x, y, &s)) s = SampleBase(t.base, x - t.origin_x, y - t.origin_y);
  for (int p = 0; p < t.patch_count; ++p) s += EvaluateNurbsPatch(*t.patch_headers[p], t.patch_data[p], x, y);
  return s;
}

}  // namespace vtim
