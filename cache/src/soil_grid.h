// The soil grid of a terrain in whole columns: how many, and a coordinate as a
// column index. Shared by the soil tile cache and the step pipeline (internal).
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "vtim/tile/terrain_info.h"

namespace vtim {

// Soil columns across the terrain's extent.
inline int32_t SoilColumnsX(const TerrainInfo& t) { return int32_t(std::ceil(t.grid.width() / t.soil_grid_spacing)); }
inline int32_t SoilColumnsY(const TerrainInfo& t) { return int32_t(std::ceil(t.grid.height() / t.soil_grid_spacing)); }

// A floor or ceil of a coordinate as a column index in [0, hi]. A coordinate far off
// the terrain (1e104 m in a request's box) clamps before the conversion to int, which
// would be undefined beyond int's range.
inline int32_t ClampIndex(double index, int32_t hi) {
  if (!(index > 0)) return 0;  // NaN too
  if (index >= double(hi)) return hi;
  return int32_t(index);
}

// The layers' initial thickness, m.
inline std::vector<float> Thickness(const TerrainInfo& t) {
  return {t.layer_thickness.begin(), t.layer_thickness.end()};
}

}  // namespace vtim
