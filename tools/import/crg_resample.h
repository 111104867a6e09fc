// An OpenCRG road on a terrain's regular grid: the road surface z(u, v)
// (crg_reference_line.h) sampled at every grid node it covers, and the ground
// around it (docs/TOOLS.md, "crg").
//
// The grid: nodes `spacing` apart, from the road's bounding box minus the margin
// (rounded up to whole spacings) to the box plus the margin. Node (0, 0) is the box's
// south-west corner less the margin, so a straight road along x from a whole-metre
// start has its grid nodes on the terrain's nodes. Nodes outside the road take the
// height of the nearest node on the road (exact Euclidean distance over the grid;
// OpenCRG's "keep the edge value" beyond the road's borders). Where the road folds
// over itself (a curve tighter than its half-width), the earlier cross section wins.
//
// Plain functions; not synchronised.
#pragma once

#include <string>

#include "crg_reference_line.h"
#include "opencrg.h"
#include "vtim/tile/terrain_info.h"
#include "vtim/tile/terrain_rasters.h"

namespace vtim::tools {

struct CrgGridOptions {
  // Node spacing of the terrain, m. 0: the smallest spacing of the road's long
  // sections (its v increment). Smaller costs memory as 1/spacing^2.
  double spacing = 0;
  // Ground around the road's bounding box, m, rounded up to whole spacings. The
  // ground is level with the nearest road edge.
  double margin = 1.0;
};

// Fills info->grid (origin, spacing, nodes, z_reference: the mean road height,
// rounded to whole metres; bilinear interpolation, as OpenCRG's) and returns the heights (RCI and USCS zero). Adds report
// lines: nodes on the road, nodes filled around it and the farthest fill distance.
// The nodes around the road are marked filled (rasters.filled, info->filled_nodes).
// rasters.road_blocks: the road in its own frame for the tiles under it (a report
// line says so); none, with a warning, for a road its frame cannot hold (coordinates
// beyond 1e7 m, a reference line that turns back: ValidateRoadGrid).
StatusOr<TerrainRasters> RastersFromCrg(const CrgRoad& road, const CrgReferenceLine& line,
                                        const CrgGridOptions& options, TerrainInfo* info, std::string* report);

}  // namespace vtim::tools
