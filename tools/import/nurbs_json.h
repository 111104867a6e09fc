// The NURBS detail-patch file (JSON; docs/STORE.md "NURBS patch files"): parsing and
// validation. Errors name the file and the line (syntax) or the patch and field.
#pragma once

#include <string>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/tile/nurbs_patch.h"
#include "vtim/tile/terrain_grid.h"

namespace vtim::tools {

// Reads the patches of `path`, converting world coordinates (or local, when the
// file says "frame": "local") to the terrain's local frame. Every patch must
// overlap the terrain.
StatusOr<std::vector<NurbsPatch>> ReadNurbsFile(const std::string& path, const TerrainGrid& grid);
// The same from the file's text; `path` only names the file in errors.
StatusOr<std::vector<NurbsPatch>> ParseNurbsJson(const std::string& path, const std::string& text,
                                                 const TerrainGrid& grid);

}  // namespace vtim::tools
