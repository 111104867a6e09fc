#include "crg_resample.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <sstream>

#include "progress.h"

namespace vtim::tools {
namespace {

constexpr double kInside = 1e-9;        // tolerance of the cell parameters t, s in [0, 1]
constexpr double kMaxNodes = 4e8;       // as for vtim-import xyz
constexpr double kWholeSpacings = 1e-9; // a box side within this many spacings of a whole number is whole
constexpr double kMaxHeight = 1e5;      // m, as for vtim-import dem: beyond +-100 km is not a road

double Cross(double ax, double ay, double bx, double by) { return ax * by - ay * bx; }

// Solves a + t e + s f + t s g = p for the bilinear cell with corners a (t = s = 0),
// b = a + e (t = 1), d = a + f (s = 1) and c = a + e + f + g; false when p is
// outside the cell. t runs along u, s along v.
bool InvertBilinear(const double a[2], const double b[2], const double c[2], const double d[2], double px,
                    double py, double* t, double* s) {
  const double ex = b[0] - a[0], ey = b[1] - a[1], fx = d[0] - a[0], fy = d[1] - a[1];
  const double gx = a[0] - b[0] + c[0] - d[0], gy = a[1] - b[1] + c[1] - d[1];
  const double hx = px - a[0], hy = py - a[1];
  const double a2 = Cross(fx, fy, gx, gy), a1 = Cross(fx, fy, ex, ey) - Cross(hx, hy, gx, gy);
  const double a0 = -Cross(hx, hy, ex, ey);
  double roots[2];
  int n = 0;
  if (std::fabs(a2) <= 1e-12 * std::fabs(a1)) {
    if (a1 == 0) return false;  // a degenerate cell
    roots[n++] = -a0 / a1;
  } else {
    double disc = a1 * a1 - 4 * a2 * a0;
    if (disc < 0) {
      if (disc < -1e-12 * a1 * a1) return false;
      disc = 0;
    }
    const double q = -0.5 * (a1 + std::copysign(std::sqrt(disc), a1));  // the stable form
    roots[n++] = q / a2;
    if (q != 0) roots[n++] = a0 / q;
  }
  for (int k = 0; k < n; ++k) {
    const double sk = roots[k];
    if (!(sk >= -kInside && sk <= 1 + kInside)) continue;
    const double wx = ex + sk * gx, wy = ey + sk * gy, w2 = wx * wx + wy * wy;
    if (w2 == 0) continue;
    const double tk = ((hx - sk * fx) * wx + (hy - sk * fy) * wy) / w2;
    if (!(tk >= -kInside && tk <= 1 + kInside)) continue;
    *t = std::clamp(tk, 0.0, 1.0);
    *s = std::clamp(sk, 0.0, 1.0);
    return true;
  }
  return false;
}

// For every node, the index of the nearest node with seed[k] set (exact Euclidean
// distance on the grid: Felzenszwalb and Huttenlocher's lower envelope of
// parabolas, one pass down the columns and one along the rows).
// REQUIRES: at least one seed.
std::vector<size_t> NearestSeeds(int nx, int ny, const std::vector<uint8_t>& seed) {
  constexpr double kInf = std::numeric_limits<double>::infinity();
  std::vector<int32_t> col_seed(seed.size(), -1);  // row of the nearest seed in the node's column
  for (int i = 0; i < nx; ++i) {
    int32_t last = -1;
    for (int j = 0; j < ny; ++j) {
      if (seed[size_t(j) * nx + i]) last = j;
      col_seed[size_t(j) * nx + i] = last;
    }
    last = -1;
    for (int j = ny - 1; j >= 0; --j) {
      const size_t k = size_t(j) * nx + i;
      if (seed[k]) last = j;
      if (last >= 0 && (col_seed[k] < 0 || last - j < j - col_seed[k])) col_seed[k] = last;
    }
  }
  std::vector<size_t> nearest(seed.size());
  std::vector<double> f(static_cast<size_t>(nx)), z(static_cast<size_t>(nx) + 1);
  std::vector<int> v(static_cast<size_t>(nx));
  for (int j = 0; j < ny; ++j) {
    for (int i = 0; i < nx; ++i) {
      const int32_t sj = col_seed[size_t(j) * nx + i];
      f[size_t(i)] = sj < 0 ? kInf : double(j - sj) * double(j - sj);
    }
    int k = -1;
    for (int q = 0; q < nx; ++q) {
      if (f[size_t(q)] == kInf) continue;
      double s = -kInf;
      while (k >= 0) {
        const int p = v[size_t(k)];
        s = ((f[size_t(q)] + double(q) * q) - (f[size_t(p)] + double(p) * p)) / (2.0 * (q - p));
        if (s > z[size_t(k)]) break;
        --k;
      }
      ++k;
      v[size_t(k)] = q;
      z[size_t(k)] = k == 0 ? -kInf : s;
      z[size_t(k) + 1] = kInf;
    }
    for (int i = 0, e = 0; i < nx; ++i) {
      while (z[size_t(e) + 1] < i) ++e;
      const int si = v[size_t(e)];
      nearest[size_t(j) * nx + i] = size_t(col_seed[size_t(j) * nx + si]) * nx + si;
    }
  }
  return nearest;
}

}  // namespace

StatusOr<TerrainRasters> RastersFromCrg(const CrgRoad& road, const CrgReferenceLine& line,
                                        const CrgGridOptions& options, TerrainInfo* info, std::string* report) {
  const int rows = road.rows, nv = int(road.v.size());
  double spacing = options.spacing;
  if (spacing == 0) {
    spacing = road.v[1] - road.v[0];
    for (int c = 2; c < nv; ++c) spacing = std::min(spacing, road.v[c] - road.v[c - 1]);
  }
  if (!(std::isfinite(spacing) && spacing > 0)) return Status::InvalidArgument("--spacing must be > 0 m");
  if (!(std::isfinite(options.margin) && options.margin >= 0)) return Status::InvalidArgument("--margin must be >= 0 m");
  // The road's grid nodes in the world: positions and heights.
  std::vector<double> nx_world(size_t(rows) * nv), ny_world(nx_world.size()), h(nx_world.size());
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300, h_sum = 0;
  for (int r = 0; r < rows; ++r) {
    for (int c = 0; c < nv; ++c) {
      const size_t k = size_t(r) * nv + c;
      nx_world[k] = line.NodeX(size_t(r), road.v[c]);
      ny_world[k] = line.NodeY(size_t(r), road.v[c]);
      h[k] = CrgNodeHeight(road, line, r, c);
      if (!std::isfinite(nx_world[k]) || !std::isfinite(ny_world[k]) || !(std::fabs(h[k]) <= kMaxHeight)) {
        std::ostringstream m;
        m.precision(10);
        m << road.path << ": cross section " << r << ", long section " << c << ": the road lies at (" << nx_world[k]
          << ", " << ny_world[k] << ", " << h[k] << ") m, not finite or beyond +-100 km in height "
          << "(its height, slope, banking or reference line)";
        return Status::InvalidArgument(m.str());
      }
      x0 = std::min(x0, nx_world[k]);
      x1 = std::max(x1, nx_world[k]);
      y0 = std::min(y0, ny_world[k]);
      y1 = std::max(y1, ny_world[k]);
      h_sum += h[k];
    }
  }
  const int margin_cells = int(std::ceil(options.margin / spacing - kWholeSpacings));
  // At least one cell each way: a road narrower than one spacing in x or y (a
  // spacing far larger than the road, found by the fuzzer: long sections 1e117 m
  // apart) still makes a grid of 2 x 2 nodes or more.
  const double cells_x = std::max(1.0, std::ceil((x1 - x0) / spacing - kWholeSpacings) + 2.0 * margin_cells);
  const double cells_y = std::max(1.0, std::ceil((y1 - y0) / spacing - kWholeSpacings) + 2.0 * margin_cells);
  if ((cells_x + 1) * (cells_y + 1) > kMaxNodes) {
    return Status::InvalidArgument(road.path + ": the road's box at " + std::to_string(spacing) + " m would have " +
                                   std::to_string((cells_x + 1) * (cells_y + 1)) +
                                   " nodes, more than 4e8; give a larger --spacing");
  }
  TerrainGrid& g = info->grid;
  g.spacing = spacing;
  g.origin_x = x0 - margin_cells * spacing;
  g.origin_y = y0 - margin_cells * spacing;
  g.nodes_x = int32_t(cells_x) + 1;
  g.nodes_y = int32_t(cells_y) + 1;
  g.z_reference = std::round(h_sum / double(h.size()));
  // Between the nodes, as OpenCRG evaluates a road: bilinearly, so that a step stays a
  // ramp across one cell (a bicubic grid overshoots it by 7 % of its height).
  g.interpolation = BaseInterpolation::kBilinear;
  const int gx = g.nodes_x, gy = g.nodes_y;
  std::vector<double> height(size_t(gx) * gy, 0.0);
  std::vector<uint8_t> on_road(height.size(), 0);
  Progress progress("resampling " + std::to_string(rows - 1) + " cross sections", size_t(rows - 1));
  for (int r = 0; r + 1 < rows; ++r) {
    for (int c = 0; c + 1 < nv; ++c) {
      const size_t ka = size_t(r) * nv + c, kb = ka + nv, kc = kb + 1, kd = ka + 1;
      const double a[2] = {nx_world[ka], ny_world[ka]}, b[2] = {nx_world[kb], ny_world[kb]};
      const double cc[2] = {nx_world[kc], ny_world[kc]}, d[2] = {nx_world[kd], ny_world[kd]};
      const double lo_x = std::min({a[0], b[0], cc[0], d[0]}), hi_x = std::max({a[0], b[0], cc[0], d[0]});
      const double lo_y = std::min({a[1], b[1], cc[1], d[1]}), hi_y = std::max({a[1], b[1], cc[1], d[1]});
      const int i0 = std::max(0, int(std::ceil((lo_x - g.origin_x) / spacing - kInside)));
      const int i1 = std::min(gx - 1, int(std::floor((hi_x - g.origin_x) / spacing + kInside)));
      const int j0 = std::max(0, int(std::ceil((lo_y - g.origin_y) / spacing - kInside)));
      const int j1 = std::min(gy - 1, int(std::floor((hi_y - g.origin_y) / spacing + kInside)));
      for (int j = j0; j <= j1; ++j) {
        for (int i = i0; i <= i1; ++i) {
          const size_t n = size_t(j) * gx + i;
          double t = 0, s = 0;
          if (on_road[n] ||
              !InvertBilinear(a, b, cc, d, g.origin_x + i * spacing, g.origin_y + j * spacing, &t, &s)) {
            continue;
          }
          height[n] = (1 - t) * (1 - s) * h[ka] + t * (1 - s) * h[kb] + t * s * h[kc] + (1 - t) * s * h[kd];
          on_road[n] = 1;
        }
      }
    }
    progress.Update(size_t(r + 1));
  }
  progress.Finish();
  size_t road_nodes = 0;
  for (uint8_t o : on_road) road_nodes += o;
  if (road_nodes == 0) {
    return Status::InvalidArgument(road.path + ": the road covers no grid node at " + std::to_string(spacing) +
                                   " m; give a smaller --spacing");
  }
  double farthest = 0;
  if (road_nodes < height.size()) {
    const std::vector<size_t> nearest = NearestSeeds(gx, gy, on_road);
    for (size_t n = 0; n < height.size(); ++n) {
      if (on_road[n]) continue;
      const size_t m = nearest[n];
      height[n] = height[m];
      const double di = double(int64_t(n % gx) - int64_t(m % gx)), dj = double(int64_t(n / gx) - int64_t(m / gx));
      farthest = std::max(farthest, std::hypot(di, dj) * spacing);
    }
  }
  TerrainRasters rasters;
  rasters.Resize(gx, gy);
  for (size_t n = 0; n < height.size(); ++n) rasters.height[n] = float(height[n] - g.z_reference);
  // The ground around the road is not measured: marked filled (Query's ground_filled).
  info->filled_nodes = int64_t(height.size() - road_nodes);
  if (road_nodes < height.size()) {
    rasters.filled.resize(height.size());
    for (size_t n = 0; n < height.size(); ++n) rasters.filled[n] = on_road[n] ? 0 : 1;
  }
  // The road itself, in the terrain's frame, for the tiles under it: a point over the
  // road is answered in the road's own (u, v) frame, as OpenCRG evaluates it.
  RoadGrid grid_road;
  grid_road.rows = rows;
  grid_road.cols = nv;
  for (int r = 0; r < rows; ++r) {
    grid_road.x.push_back(line.x[size_t(r)] - g.origin_x);
    grid_road.y.push_back(line.y[size_t(r)] - g.origin_y);
  }
  grid_road.v = road.v;
  grid_road.z.resize(h.size());
  for (size_t k = 0; k < h.size(); ++k) grid_road.z[k] = h[k] - g.z_reference;
  // A road its own frame cannot hold (beyond 1e7 m, or a reference line that turns
  // back) is served from the grid alone, as before schema version 8, and says so.
  const Status valid = ValidateRoadGrid(grid_road);
  if (valid.ok()) rasters.road_blocks = CutRoadBlocks(grid_road, g);
  size_t pieces = 0, words = 0;
  for (const TileRoadBlock& b : rasters.road_blocks) {
    RoadBlockHeader bh;
    std::memcpy(static_cast<void*>(&bh), b.block.data(), sizeof(bh));
    pieces += size_t(bh.piece_count);
    words += b.block.size();
  }
  const auto [lo, hi] = std::minmax_element(h.begin(), h.end());
  std::ostringstream m;
  m.precision(10);
  m << "road heights " << *lo << " to " << *hi << " m; " << road_nodes << " grid nodes on the road, "
    << height.size() - road_nodes << " around it set to the nearest road node's height (up to " << farthest
    << " m away)\n";
  m.precision(3);
  if (valid.ok()) {
    m << "the road's own grid for " << rasters.road_blocks.size() << " tiles (" << pieces << " pieces, "
      << double(words) * 4 / (1 << 20) << " MiB): points over the road are evaluated as OpenCRG does\n";
  } else {
    m << "WARNING: the road is not kept in its own frame (" << valid.message()
      << "): points over it are answered from the grid\n";
  }
  *report += m.str();
  return rasters;
}

}  // namespace vtim::tools
