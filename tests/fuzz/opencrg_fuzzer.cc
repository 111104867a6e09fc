// OpenCRG road files of `vtim-import crg` (docs/TOOLS.md, "crg"), text (LRFI, LDFI) and
// binary (KRBI, KDBI): ParseCrg must refuse the bytes or give a road that keeps the
// promises of opencrg.h, with and without the carriage-return repair; a road it gives
// goes on through the reference line, the report and (where the grid is small) the
// resampling onto the terrain's grid, whose heights must be finite, and the road's own
// blocks for the tiles under it, which must pass their checks.
#include <algorithm>
#include <cmath>

#include "crg_reference_line.h"
#include "crg_resample.h"
#include "fuzz_support.h"
#include "opencrg.h"

namespace {

using namespace vtim;

constexpr double kMaxFuzzNodes = 2e5;  // resampled only below this many grid nodes

void CheckRoad(const tools::CrgRoad& road) {
  const size_t nv = road.v.size(), rows = size_t(road.rows);
  if (road.rows < 2 || nv < 2 || road.z.size() != rows * nv) fuzz::Fail("ParseCrg: a road of the wrong shape");
  if (!(std::isfinite(road.u_increment) && road.u_increment > 0)) fuzz::Fail("ParseCrg: u_increment not > 0");
  for (size_t c = 1; c < nv; ++c) {
    if (!(road.v[c] > road.v[c - 1])) fuzz::Fail("ParseCrg: v not strictly increasing");
  }
  for (double z : road.z) {
    if (!std::isfinite(z)) fuzz::Fail("ParseCrg: a height that is not finite after the NaN fill");
  }
  for (const std::vector<double>* ch : {&road.phi, &road.slope, &road.banking, &road.x, &road.y}) {
    if (!ch->empty() && ch->size() != rows) fuzz::Fail("ParseCrg: a channel without one value per cross section");
  }
}

void Resample(const tools::CrgRoad& road, const tools::CrgReferenceLine& line) {
  double spacing = road.v[1] - road.v[0];
  for (size_t c = 2; c < road.v.size(); ++c) spacing = std::min(spacing, road.v[c] - road.v[c - 1]);
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  bool finite = true;
  for (size_t r = 0; r < size_t(road.rows); ++r) {
    for (double v : road.v) {
      const double x = line.NodeX(r, v), y = line.NodeY(r, v);
      finite = finite && std::isfinite(x) && std::isfinite(y);
      x0 = std::min(x0, x);
      x1 = std::max(x1, x);
      y0 = std::min(y0, y);
      y1 = std::max(y1, y);
    }
  }
  const double margin = tools::CrgGridOptions().margin;
  const double nodes = ((x1 - x0 + 2 * margin) / spacing + 3) * ((y1 - y0 + 2 * margin) / spacing + 3);
  if (finite && !(nodes <= kMaxFuzzNodes)) return;  // a large grid is not a bug
  TerrainInfo info;
  std::string report;
  StatusOr<TerrainRasters> r = tools::RastersFromCrg(road, line, tools::CrgGridOptions(), &info, &report);
  if (!r.ok()) {
    fuzz::ExpectRefusal(r.status(), {Status::Code::kInvalidArgument}, "RastersFromCrg");
    return;
  }
  const TerrainGrid& g = info.grid;
  if (g.nodes_x < 2 || g.nodes_y < 2 || r->height.size() != size_t(g.nodes_x) * size_t(g.nodes_y)) {
    fuzz::Fail("RastersFromCrg: rasters that do not match the grid");
  }
  if (!(std::isfinite(g.origin_x) && std::isfinite(g.origin_y) && std::isfinite(g.z_reference))) {
    fuzz::Fail("RastersFromCrg: a grid origin or z_reference that is not finite");
  }
  for (float h : r->height) {
    if (!std::isfinite(h)) fuzz::Fail("RastersFromCrg: a height that is not finite");
  }
  // The road's own grid for the tiles under it: blocks a kernel may read.
  for (const TileRoadBlock& b : r->road_blocks) {
    if (b.tx < 0 || b.ty < 0 || b.tx >= g.tiles_x() || b.ty >= g.tiles_y()) fuzz::Fail("a road block off the grid");
    if (!ValidateRoadBlock(b.block).ok()) fuzz::Fail("RastersFromCrg: a road block that fails its checks");
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string file(fuzz::Bytes(data, size));
  for (bool repair : {false, true}) {
    tools::CrgReadOptions options;
    options.restore_carriage_returns = repair;
    StatusOr<tools::CrgRoad> road = tools::ParseCrg("fuzz.crg", file, options);
    if (!road.ok()) {
      fuzz::ExpectRefusal(road.status(), {Status::Code::kInvalidArgument, Status::Code::kUnimplemented}, "ParseCrg");
      continue;
    }
    CheckRoad(*road);
    const tools::CrgReferenceLine line = tools::BuildReferenceLine(*road);
    if (line.x.size() != size_t(road->rows)) fuzz::Fail("BuildReferenceLine: not one point per cross section");
    (void)tools::DescribeCrgRoad(*road);
    (void)tools::DescribeReferenceLine(*road, line);
    Resample(*road, line);
  }
  return 0;
}
