// Soil maps as polygons (docs/TOOLS.md, "soil-map"): every polygon of a
// vector file GDAL/OGR reads (GeoJSON, Shapefile, GeoPackage, ...) carries a USCS
// class and a Rating Cone Index, and sets them on the terrain's cells whose centre
// lies inside it.
//
// Rules. A cell belongs to a polygon when its centre is inside the outer ring and
// outside every hole; a centre exactly on a boundary counts by the half-open rule
// (inside on an edge the polygon lies east or north of, outside on one it lies west
// or south of). Features are applied in file order, so where polygons overlap the
// later feature wins. Cells no polygon covers keep their class and RCI. Only the
// file's first layer is read.
//
// Coordinates. When the layer and the terrain both have a CRS and they differ, the
// polygons are reprojected to the terrain's CRS (OGRCoordinateTransformation, x
// east and y north). A layer without a CRS is taken to be in the terrain's frame. A
// layer with a CRS on a LOCAL terrain is refused: the terrain's frame has no place
// on the Earth to project to (SoilMapOptions::layer_crs says what to do instead).
//
// Plain functions; not synchronised.
#pragma once

#include <string>

#include "vtim/base/status.h"
#include "vtim/tile/terrain_info.h"
#include "vtim/tile/terrain_rasters.h"

namespace vtim::tools {

struct SoilMapOptions {
  std::string uscs_field = "uscs";  // attribute with the USCS symbol ("CL") or code (1..16)
  std::string rci_field = "rci";    // attribute with the RCI, a number in [0, 1000]
  // The layer's CRS: "" for the one the file declares; "EPSG:<code>" to override it
  // (a GeoJSON without a "crs" member is WGS 84 by definition); "terrain" when the
  // coordinates are already in the terrain's frame (no reprojection at all).
  std::string layer_crs;
};

// Reads `path`, checks every feature (errors name the file, the feature's index in
// the layer, 0-based, and the field), then sets the cells in `rasters` and adds a
// report line with the cells set per class. REQUIRES: rasters hold info's grid.
Status ApplySoilMap(const std::string& path, const TerrainInfo& info, const SoilMapOptions& options,
                    TerrainRasters* rasters, std::string* report);

}  // namespace vtim::tools
