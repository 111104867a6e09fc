// TerrainInfo: what the store knows about one terrain besides its tiles. Plain data.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "vtim/tile/terrain_grid.h"

namespace vtim {

struct TerrainInfo {
  TerrainGrid grid;
  std::string name;
  std::string crs = "LOCAL";  // "EPSG:<code>", or "LOCAL" for a local metric frame
  std::string description;
  double min_height = 0;      // lowest and highest base-grid node, world z, m
  double max_height = 0;
  int64_t nurbs_patch_count = 0;
  // Base-grid nodes whose height the source did not measure (a DEM's NODATA pixels,
  // filled from their neighbours at import); TileSource::ReadFilledNodes says which.
  int64_t filled_nodes = 0;
  double soil_grid_spacing = 0.05;        // m, horizontal spacing of soil columns
  int32_t soil_columns_per_tile = 64;     // soil columns per soil-tile side
  std::vector<double> layer_thickness;    // m, top layer first
  double soil_depth() const {
    double d = 0;
    for (double t : layer_thickness) d += t;
    return d;
  }
};

}  // namespace vtim
