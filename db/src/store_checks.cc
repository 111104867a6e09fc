#include "store_checks.h"

#include <cmath>
#include <sstream>
#include <string>

namespace vtim {

Status CheckNewTerrain(const TerrainInfo& info) {
  const TerrainGrid& g = info.grid;
  if (info.name.empty() || info.name.size() > 128) {
    return Status::InvalidArgument("terrain name must have 1 to 128 characters");
  }
  if (!(std::isfinite(g.spacing) && g.spacing > 0)) return Status::InvalidArgument("spacing must be > 0 m");
  if (g.nodes_x < 2 || g.nodes_y < 2) return Status::InvalidArgument("a terrain needs at least 2 x 2 nodes");
  if (g.tile_cells < 4 || g.tile_cells > 1024) return Status::InvalidArgument("tile_cells must be in [4, 1024]");
  if (!(std::isfinite(g.origin_x) && std::isfinite(g.origin_y) && std::isfinite(g.z_reference))) {
    return Status::InvalidArgument("origin and z_reference must be finite");
  }
  if (!(g.edge_margin >= 0 && g.edge_margin <= 0.5 * g.spacing)) {
    return Status::InvalidArgument("edge_margin must be in [0, spacing / 2]");
  }
  if (info.filled_nodes < 0 || info.filled_nodes > int64_t(g.nodes_x) * g.nodes_y) {
    return Status::InvalidArgument("filled_nodes must be in [0, nodes]");
  }
  return Status::Ok();
}

Status CheckSoilGrid(double spacing, const std::vector<double>& layers) {
  if (!(std::isfinite(spacing) && spacing > 0 && spacing <= 1.0)) {
    return Status::InvalidArgument("soil grid spacing must be in (0, 1] m");
  }
  if (layers.empty() || layers.size() > 255) return Status::InvalidArgument("the profile needs 1 to 255 layers");
  double depth = 0;
  for (size_t i = 0; i < layers.size(); ++i) {
    if (!(std::isfinite(layers[i]) && layers[i] > 0)) {
      return Status::InvalidArgument("layer " + std::to_string(i) + " thickness must be > 0 m");
    }
    depth += layers[i];
  }
  if (depth < kMinSoilDepth - 1e-9) {
    std::ostringstream m;
    m << "the layers reach " << depth << " m; the profile must reach at least " << kMinSoilDepth << " m";
    return Status::InvalidArgument(m.str());
  }
  return Status::Ok();
}

}  // namespace vtim
