// Turning imported rasters into a terrain of the store, and changing the layers of a
// stored terrain. Each function that writes runs in one transaction: on failure the
// database is as it was before.
#pragma once

#include <string>

#include "raster.h"
#include "vtim/db/store.h"
#include "vtim/tile/terrain_rasters.h"

namespace vtim::tools {

// What an import does with NODATA pixels: fill them from their valid neighbours and
// mark them filled (the default), or refuse the raster.
enum class NodataPolicy { kFill, kRefuse };

// The base grid of a DEM: pixel centres become nodes and the served extent is the
// raster's own (edge_margin half a pixel: pixels are areas). NODATA nodes are filled
// from their valid neighbours (the count is added to *report) and marked in
// rasters.filled and info->filled_nodes; with kRefuse a raster with NODATA is
// InvalidArgument naming the file, the count and the first pixel. Sets info->grid
// (origin, spacing, nodes, z_reference, edge_margin) and info->crs unless the
// caller set a CRS.
StatusOr<TerrainRasters> RastersFromDem(const Raster& dem, TerrainInfo* info, std::string* report,
                                        NodataPolicy nodata = NodataPolicy::kFill);

// Creates the terrain and writes all its tiles, its filled-node masks, its road blocks
// and its height range.
Status WriteNewTerrain(Store* store, TerrainInfo* info, const TerrainRasters& rasters);

// Reads every surface tile of a stored terrain back into rasters.
Status LoadRasters(Store* store, const TerrainInfo& info, TerrainRasters* rasters);

// Rewrites every surface tile of a stored terrain from rasters, in one transaction.
Status RewriteTiles(Store* store, const TerrainInfo& info, const TerrainRasters& rasters);

// Samples the raster at every cell centre (nearest pixel). Cells outside the raster
// or on NODATA keep their value; the counts go to *report. Bad values name the pixel.
Status ApplyRciRaster(const TerrainInfo& info, const Raster& raster, TerrainRasters* rasters, std::string* report);
Status ApplyUscsRaster(const TerrainInfo& info, const Raster& raster, TerrainRasters* rasters, std::string* report);

}  // namespace vtim::tools
