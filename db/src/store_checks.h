// What every store refuses before it writes anything: the same bounds, in the same
// words, whichever backend holds the terrain.
#pragma once

#include <vector>

#include "vtim/base/status.h"
#include "vtim/db/store.h"

namespace vtim {

// A terrain about to be created: its name, grid, edge margin and filled nodes.
Status CheckNewTerrain(const TerrainInfo& info);
// A soil grid: its column spacing and layers (their number, thickness and depth).
Status CheckSoilGrid(double spacing, const std::vector<double>& layers);

}  // namespace vtim
