#include "vtim/tile/road_block.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <map>

namespace vtim {
namespace {

constexpr int32_t kHeaderWords = int32_t(sizeof(RoadBlockHeader) / 4);
constexpr int32_t kPieceWords = int32_t(sizeof(RoadPieceHeader) / 4);
// Local coordinates, heights and v beyond this (m) are refused: they keep float32's
// precision nowhere near a road's.
constexpr double kMaxRoadCoordinate = 1e7;
// Runs of cells in a tile closer than this many cross sections are one piece.
constexpr int32_t kJoinGap = 2;

struct Box {
  double min_x = std::numeric_limits<double>::infinity(), min_y = min_x;
  double max_x = -std::numeric_limits<double>::infinity(), max_y = max_x;
  void Add(double x, double y) {
    min_x = std::min(min_x, x);
    min_y = std::min(min_y, y);
    max_x = std::max(max_x, x);
    max_y = std::max(max_y, y);
  }
  void Add(const Box& b) {
    Add(b.min_x, b.min_y);
    Add(b.max_x, b.max_y);
  }
  bool Overlaps(const Box& b) const {
    return !(max_x < b.min_x || b.max_x < min_x || max_y < b.min_y || b.max_y < min_y);
  }
};

// The cells of cross section r (between P_r and P_r+1) in OpenCRG's geometry: along
// the normal of the chord P_r-1 P_r+1 through P_r (and of P_r P_r+2 through P_r+1),
// scaled so that v stays the distance from the segment's line. Corner (r, v) is
// P_r + v * a, corner (r + 1, v) is P_r+1 + v * b.
struct Strip {
  double ax = 0, ay = 0, bx = 0, by = 0;
};

Strip StripOf(const RoadGrid& road, int32_t r) {
  const int32_t n = road.rows;
  const int32_t r0 = std::max(r - 1, 0), r3 = std::min(r + 2, n - 1);
  const double dx = road.x[size_t(r + 1)] - road.x[size_t(r)], dy = road.y[size_t(r + 1)] - road.y[size_t(r)];
  const double len = std::hypot(dx, dy);
  const double sx = -dy / len, sy = dx / len;  // the segment's left normal
  auto miter = [&](int32_t from, int32_t to, double* mx, double* my) {
    const double tx = road.x[size_t(to)] - road.x[size_t(from)], ty = road.y[size_t(to)] - road.y[size_t(from)];
    const double tl = std::hypot(tx, ty);
    const double nx = -ty / tl, ny = tx / tl;
    const double c = nx * sx + ny * sy;
    *mx = nx / c;
    *my = ny / c;
  };
  Strip s;
  miter(r0, r + 1, &s.ax, &s.ay);
  miter(r, r3, &s.bx, &s.by);
  return s;
}

// The box of cells [c0, c1] of cross section r (their corners: each edge is linear in v).
Box CellsBox(const RoadGrid& road, const Strip& s, int32_t r, int32_t c0, int32_t c1) {
  Box b;
  for (double v : {road.v[size_t(c0)], road.v[size_t(c1 + 1)]}) {
    b.Add(road.x[size_t(r)] + v * s.ax, road.y[size_t(r)] + v * s.ay);
    b.Add(road.x[size_t(r + 1)] + v * s.bx, road.y[size_t(r + 1)] + v * s.by);
  }
  return b;
}

bool Finite(float f) { return std::isfinite(f); }

}  // namespace

Status ValidateRoadGrid(const RoadGrid& road) {
  if (road.rows < 2 || road.cols < 2) return Status::InvalidArgument("a road needs 2 cross sections and 2 long sections");
  if (road.x.size() != size_t(road.rows) || road.y.size() != size_t(road.rows) || road.v.size() != size_t(road.cols) ||
      road.z.size() != size_t(road.rows) * size_t(road.cols)) {
    return Status::InvalidArgument("road arrays do not match its rows and columns");
  }
  for (int32_t r = 0; r < road.rows; ++r) {
    if (!std::isfinite(road.x[size_t(r)]) || !std::isfinite(road.y[size_t(r)])) {
      return Status::InvalidArgument("reference point " + std::to_string(r) + " is not finite");
    }
    if (r > 0 && road.x[size_t(r)] == road.x[size_t(r - 1)] && road.y[size_t(r)] == road.y[size_t(r - 1)]) {
      return Status::InvalidArgument("reference points " + std::to_string(r - 1) + " and " + std::to_string(r) +
                                     " coincide");
    }
  }
  // Where the line turns back (a chord of length 0, or one at a right angle or more to
  // its segment), OpenCRG's cell search has no normal to test against.
  for (int32_t r = 0; r + 1 < road.rows; ++r) {
    const int32_t a = std::max(r - 1, 0), b = std::min(r + 2, road.rows - 1);
    const double dx = road.x[size_t(r + 1)] - road.x[size_t(r)], dy = road.y[size_t(r + 1)] - road.y[size_t(r)];
    for (const auto& [from, to] : {std::pair{a, r + 1}, std::pair{r, b}}) {
      const double tx = road.x[size_t(to)] - road.x[size_t(from)], ty = road.y[size_t(to)] - road.y[size_t(from)];
      if (!(tx * dx + ty * dy > 0)) {
        return Status::InvalidArgument("the reference line turns back at cross section " + std::to_string(r + 1));
      }
    }
  }
  for (double w : road.x) {
    if (!(std::fabs(w) <= kMaxRoadCoordinate)) return Status::InvalidArgument("a reference point lies beyond 1e7 m");
  }
  for (double w : road.y) {
    if (!(std::fabs(w) <= kMaxRoadCoordinate)) return Status::InvalidArgument("a reference point lies beyond 1e7 m");
  }
  for (int32_t c = 0; c < road.cols; ++c) {
    if (!(std::fabs(road.v[size_t(c)]) <= kMaxRoadCoordinate)) {
      return Status::InvalidArgument("long section " + std::to_string(c) + " lies beyond 1e7 m");
    }
    if (!std::isfinite(road.v[size_t(c)]) || (c > 0 && !(road.v[size_t(c)] > road.v[size_t(c - 1)]))) {
      return Status::InvalidArgument("long section " + std::to_string(c) + ": v must be finite and increasing");
    }
  }
  for (double z : road.z) {
    if (!(std::fabs(z) <= kMaxRoadCoordinate)) return Status::InvalidArgument("a road height is not finite or beyond 1e7 m");
  }
  return Status::Ok();
}

namespace {

// The cells of one cross-section row that reach into a tile.
struct RowCells {
  int32_t r, c0, c1;
};

// The block of one tile from its rows, in order of r.
std::vector<float> AssembleBlock(const RoadGrid& road, const std::vector<Strip>& strips,
                                 const std::vector<RowCells>& rows, double eps) {
  // Runs of rows (gaps of up to kJoinGap joined), at most kMaxRoadPieceCells each.
  std::vector<RowCells> runs;  // r0 in r, r1 kept in the vector below
  std::vector<int32_t> run_end;
  for (const RowCells& row : rows) {
    if (!runs.empty() && row.r - run_end.back() <= kJoinGap + 1 && row.r - runs.back().r < kMaxRoadPieceCells) {
      run_end.back() = row.r;
      runs.back().c0 = std::min(runs.back().c0, row.c0);
      runs.back().c1 = std::max(runs.back().c1, row.c1);
    } else {
      runs.push_back(row);
      run_end.push_back(row.r);
    }
  }
  if (runs.empty()) return {};
  std::vector<RoadPieceHeader> headers(runs.size());
  int32_t words = kHeaderWords + kPieceWords * int32_t(runs.size());
  for (size_t k = 0; k < runs.size(); ++k) {
    const int32_t r0 = runs[k].r, r1 = run_end[k], c0 = runs[k].c0, c1 = runs[k].c1;
    RoadPieceHeader& h = headers[k];
    h.first_row = std::max(r0 - 1, 0);
    h.rows = std::min(r1 + 2, road.rows - 1) - h.first_row + 1;
    h.road_rows = road.rows;
    h.first_col = c0;
    h.cols = c1 + 2 - c0;
    Box b;
    for (int32_t r = r0; r <= r1; ++r) b.Add(CellsBox(road, strips[size_t(r)], r, c0, c1));
    h.x_min = float(b.min_x - eps);
    h.y_min = float(b.min_y - eps);
    h.x_max = float(b.max_x + eps);
    h.y_max = float(b.max_y + eps);
    h.data_offset = words;
    words += RoadPieceWords(h.rows, h.cols);
  }
  std::vector<float> block(size_t(words), 0.0f);
  RoadBlockHeader bh;
  bh.piece_count = int32_t(runs.size());
  bh.words = words;
  std::memcpy(block.data(), &bh, sizeof(bh));
  std::memcpy(block.data() + kHeaderWords, headers.data(), headers.size() * sizeof(RoadPieceHeader));
  for (const RoadPieceHeader& h : headers) {
    float* X = block.data() + h.data_offset;
    float* Y = X + h.rows;
    float* V = Y + h.rows;
    float* Z = V + h.cols;
    for (int32_t r = 0; r < h.rows; ++r) {
      const size_t g = size_t(h.first_row + r);
      X[r] = float(road.x[g] - double(h.x_min));
      Y[r] = float(road.y[g] - double(h.y_min));
      for (int32_t c = 0; c < h.cols; ++c) {
        Z[size_t(r) * size_t(h.cols) + size_t(c)] = float(road.z[g * size_t(road.cols) + size_t(h.first_col + c)]);
      }
    }
    for (int32_t c = 0; c < h.cols; ++c) V[c] = float(road.v[size_t(h.first_col + c)]);
  }
  return block;
}

}  // namespace

std::vector<TileRoadBlock> CutRoadBlocks(const RoadGrid& road, const TerrainGrid& grid) {
  const double size = grid.tile_size(), eps = 1e-3 * grid.spacing;
  const int32_t cells = road.rows - 1, tiles_x = grid.tiles_x(), tiles_y = grid.tiles_y();
  auto tile_index = [&](double local, int32_t tiles) {
    const double t = std::floor(local / size);
    return t > 0 ? int32_t(std::min(t, double(tiles - 1))) : 0;  // NaN too
  };
  std::vector<Strip> strips(static_cast<size_t>(cells));
  // Per tile (index ty * tiles_x + tx), the rows whose cells reach into it.
  std::map<int64_t, std::vector<RowCells>> tiles;
  for (int32_t r = 0; r < cells; ++r) {
    strips[size_t(r)] = StripOf(road, r);
    for (int32_t c = 0; c + 1 < road.cols; ++c) {
      const Box b = CellsBox(road, strips[size_t(r)], r, c, c);
      const int32_t tx0 = tile_index(b.min_x - eps, tiles_x), tx1 = tile_index(b.max_x + eps, tiles_x);
      const int32_t ty0 = tile_index(b.min_y - eps, tiles_y), ty1 = tile_index(b.max_y + eps, tiles_y);
      for (int32_t ty = ty0; ty <= ty1; ++ty) {
        for (int32_t tx = tx0; tx <= tx1; ++tx) {
          std::vector<RowCells>& rows = tiles[int64_t(ty) * tiles_x + tx];
          if (!rows.empty() && rows.back().r == r) {
            rows.back().c1 = c;
          } else {
            rows.push_back({r, c, c});
          }
        }
      }
    }
  }
  std::vector<TileRoadBlock> out;
  out.reserve(tiles.size());
  for (const auto& [index, rows] : tiles) {
    out.push_back({int32_t(index % tiles_x), int32_t(index / tiles_x), AssembleBlock(road, strips, rows, eps)});
  }
  return out;
}

Status ValidateRoadBlock(const std::vector<float>& block) {
  if (block.empty()) return Status::Ok();
  if (block.size() < size_t(kHeaderWords)) return Status::Corruption("road block shorter than its header");
  RoadBlockHeader h;
  std::memcpy(static_cast<void*>(&h), block.data(), sizeof(h));
  if (h.magic != kRoadBlockWordsMagic) return Status::Corruption("road block: bad magic number");
  if (h.words < 0 || size_t(h.words) != block.size()) {
    return Status::Corruption("road block of " + std::to_string(block.size()) + " words says " + std::to_string(h.words));
  }
  if (h.piece_count < 1 || int64_t(kHeaderWords) + int64_t(kPieceWords) * h.piece_count > h.words) {
    return Status::Corruption("road block: " + std::to_string(h.piece_count) + " pieces do not fit");
  }
  for (int32_t k = 0; k < h.piece_count; ++k) {
    RoadPieceHeader p;
    std::memcpy(static_cast<void*>(&p), block.data() + kHeaderWords + kPieceWords * k, sizeof(p));
    const std::string at = "road block piece " + std::to_string(k) + ": ";
    if (p.rows < 2 || p.cols < 2 || p.rows > (1 << 24) || p.cols > (1 << 16) || p.first_row < 0 ||
        p.first_col < 0 || int64_t(p.first_row) + p.rows > p.road_rows) {
      return Status::Corruption(at + "bad shape");
    }
    const int64_t end = int64_t(p.data_offset) + 2 * int64_t(p.rows) + p.cols + int64_t(p.rows) * p.cols;
    if (p.data_offset < kHeaderWords + kPieceWords * h.piece_count || end > h.words) {
      return Status::Corruption(at + "data outside the block");
    }
    if (!(Finite(p.x_min) && Finite(p.y_min) && Finite(p.x_max) && Finite(p.y_max) && p.x_min <= p.x_max &&
          p.y_min <= p.y_max)) {
      return Status::Corruption(at + "bad box");
    }
    const float* d = block.data() + p.data_offset;
    for (int64_t w = 0; w < end - p.data_offset; ++w) {
      if (!Finite(d[w])) return Status::Corruption(at + "a value is not finite");
    }
    const float* V = d + 2 * p.rows;
    for (int32_t c = 1; c < p.cols; ++c) {
      if (!(V[c] > V[c - 1])) return Status::Corruption(at + "v does not increase");
    }
  }
  return Status::Ok();
}

}  // namespace vtim
