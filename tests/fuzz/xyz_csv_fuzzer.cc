// Scattered-point files of `vtim-import xyz` (docs/TOOLS.md): ReadScatteredPoints must
// refuse the text with InvalidArgument or give finite points at distinct (x, y), and
// GridPoints must grid them or refuse. The spacing is chosen from the points' span so
// that the grid stays near 32 x 32 nodes: a user who asks for a billion nodes gets
// them, and that is not what this target looks for.
#include <algorithm>
#include <cmath>
#include <set>
#include <sstream>

#include "fuzz_support.h"
#include "raster.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace vtim;
  std::istringstream in{std::string(fuzz::Bytes(data, size))};
  StatusOr<tools::ScatteredPoints> points = tools::ReadScatteredPoints("fuzz.csv", in);
  if (!points.ok()) {
    fuzz::ExpectRefusal(points.status(), {Status::Code::kInvalidArgument}, "ReadScatteredPoints");
    return 0;
  }
  const tools::ScatteredPoints& p = *points;
  if (p.x.size() != p.y.size() || p.x.size() != p.z.size()) fuzz::Fail("ReadScatteredPoints: ragged x, y, z");
  std::set<std::pair<double, double>> seen;
  for (size_t i = 0; i < p.x.size(); ++i) {
    if (!std::isfinite(p.x[i]) || !std::isfinite(p.y[i]) || !std::isfinite(p.z[i])) {
      fuzz::Fail("ReadScatteredPoints: a point that is not finite");
    }
    if (!seen.emplace(p.x[i], p.y[i]).second) fuzz::Fail("ReadScatteredPoints: two points at one (x, y)");
  }
  if (p.x.empty()) return 0;
  const auto [x0, x1] = std::minmax_element(p.x.begin(), p.x.end());
  const auto [y0, y1] = std::minmax_element(p.y.begin(), p.y.end());
  const double span = std::max(*x1 - *x0, *y1 - *y0);
  const double spacing = span > 0 ? span / 31.5 : 1.0;
  StatusOr<tools::Raster> grid = tools::GridPoints("fuzz.csv", p, spacing);
  if (!grid.ok()) {
    fuzz::ExpectRefusal(grid.status(), {Status::Code::kInvalidArgument}, "GridPoints");
    return 0;
  }
  if (grid->width < 2 || grid->height < 2 || grid->width > 64 || grid->height > 64 ||
      grid->values.size() != size_t(grid->width) * size_t(grid->height)) {
    fuzz::Fail("GridPoints: a grid of " + std::to_string(grid->width) + " x " + std::to_string(grid->height) +
               " nodes from a spacing of span / 31.5");
  }
  return 0;
}
