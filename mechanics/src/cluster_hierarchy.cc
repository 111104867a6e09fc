// The tree code's clusters (BuildLoadLevels, BuildClusterHierarchy): the loads merged
// on nested grids, each level ordered by its parents, flattened for the walk.
//
// A step builds one per region, so the builder reuses the hierarchy's buffers (a loop
// of steps allocates nothing once the sizes settle) and finds each level's cells from
// the level below: the grids are nested (cell 2^l times the loads' side), so the loads
// of one cluster share the next level's cell, which is the cell of the cluster's first
// load. Only the clusters of the level below are hashed, not every load at every
// level. The clusters, their order and every sum are those of the scan over the loads
// (each cluster's sums still run over its loads in index order).
#include <algorithm>
#include <cfloat>
#include <cmath>
#include <cstdint>
#include <limits>
#include <utility>

#include "vtim/mechanics/soil_step.h"

namespace vtim {
namespace {

using CellKey = std::pair<long, long>;

// A cell no load lies in (its key would be floor(x / cell) of a position beyond any float).
const CellKey kNoCell{std::numeric_limits<long>::min(), std::numeric_limits<long>::min()};

size_t HashCell(const CellKey& k) {
  return size_t((uint64_t(k.first) * 0x9E3779B97F4A7C15ull) ^ uint64_t(k.second)) * 0xff51afd7ed558ccdull >> 7;
}

CellKey KeyOf(const SurfaceLoad& L, float cell) {
  return CellKey{long(std::floor(L.x / cell)), long(std::floor(L.y / cell))};
}

// Numbers the cells of `n` items (item k's cell key(k)) in order of first appearance
// into cluster[k]; returns how many there are. Open addressing in a table of at
// least twice n, kept in b.
template <typename Key>
uint32_t NumberCells(size_t n, Key key, ClusterBuildBuffers* b, int32_t* cluster) {
  size_t size = 2;
  while (size < 2 * n) size *= 2;
  b->cell_keys.assign(size, kNoCell);
  b->cell_cluster.resize(size);
  uint32_t count = 0;
  for (size_t k = 0; k < n; ++k) {
    const CellKey c = key(k);
    size_t at = HashCell(c) & (size - 1);
    while (b->cell_keys[at] != kNoCell && b->cell_keys[at] != c) at = (at + 1) & (size - 1);
    if (b->cell_keys[at] == kNoCell) {
      b->cell_keys[at] = c;
      b->cell_cluster[at] = count++;
    }
    cluster[k] = int32_t(b->cell_cluster[at]);
  }
  return count;
}

// The levels of BuildLoadLevels into *levels (reusing their room). b->parent[l][j]
// is cluster j of level l's cluster in level l + 1, in these (first-member) orders.
void BuildLevels(const std::vector<SurfaceLoad>& loads, int max_levels, std::vector<LoadLevel>* levels,
                 ClusterBuildBuffers* b) {
  const size_t N = loads.size();
  // The levels keep their room from step to step (only a shrinking count frees some).
  if (levels->empty()) levels->resize(1);
  LoadLevel& base = (*levels)[0];
  base.loads.assign(loads.begin(), loads.end());
  base.members.resize(N);
  for (uint32_t i = 0; i < N; ++i) {
    base.members[i].clear();
    base.members[i].push_back(i);
  }
  float side = 0;
  for (const SurfaceLoad& L : loads) side = std::max(side, std::sqrt(L.area));
  base.cell = side;
  // A cluster's loads share the next level's cell where x / cell rounds the same at
  // every level: always, but where a coordinate lies within FLT_MIN of a top cell
  // below zero (x / cell subnormal). Then every load's cell is found anew, as in the
  // plain scan.
  const double tiny = double(FLT_MIN) * double(side) * std::ldexp(1.0, max_levels);
  bool nested = true;
  for (const SurfaceLoad& L : loads) {
    nested = nested && !(L.x < 0.0f && double(L.x) > -tiny) && !(L.y < 0.0f && double(L.y) > -tiny);
  }
  b->cluster_of.resize(N);
  for (uint32_t i = 0; i < N; ++i) b->cluster_of[i] = int32_t(i);
  if (b->parent.size() < size_t(std::max(max_levels, 1))) b->parent.resize(size_t(std::max(max_levels, 1)));
  size_t count = 1;  // levels built
  for (int l = 1; l < max_levels && (*levels)[count - 1].loads.size() > 1; ++l) {
    const float cell = side * float(1 << l);
    if (levels->size() <= count) levels->resize(count + 1);
    const LoadLevel& below = (*levels)[count - 1];
    std::vector<int32_t>& parent = b->parent[count - 1];
    parent.resize(below.loads.size());
    uint32_t clusters;
    if (nested) {
      clusters = NumberCells(
          below.loads.size(), [&](size_t j) { return KeyOf(loads[below.members[j][0]], cell); }, b, parent.data());
      for (uint32_t i = 0; i < N; ++i) b->cluster_of[i] = parent[size_t(b->cluster_of[i])];
    } else {
      clusters = NumberCells(N, [&](size_t i) { return KeyOf(loads[i], cell); }, b, b->cluster_of.data());
      for (size_t j = 0; j < below.loads.size(); ++j) parent[j] = b->cluster_of[below.members[j][0]];
    }
    LoadLevel& next = (*levels)[count];
    next.cell = cell;
    next.members.resize(clusters);
    for (std::vector<uint32_t>& m : next.members) m.clear();
    // Each cluster's sums over its loads in index order, in double.
    struct Sum {
      double fz = 0, fx = 0, fy = 0, area = 0, wx = 0, wy = 0, x = 0, y = 0;
    };
    static_assert(sizeof(Sum) == 8 * sizeof(double));
    b->sums.assign(size_t(clusters) * 8, 0.0);
    Sum* sums = reinterpret_cast<Sum*>(b->sums.data());
    for (uint32_t i = 0; i < N; ++i) {
      const SurfaceLoad& L = loads[i];
      const uint32_t c = uint32_t(b->cluster_of[i]);
      Sum& s = sums[c];
      s.fz += L.fz;
      s.fx += L.fx;
      s.fy += L.fy;
      s.area += L.area;
      s.wx += double(L.fz) * L.x;
      s.wy += double(L.fz) * L.y;
      s.x += L.x;
      s.y += L.y;
      next.members[c].push_back(i);
    }
    next.loads.resize(clusters);
    for (size_t c = 0; c < clusters; ++c) {
      const Sum& s = sums[c];
      SurfaceLoad L;
      const double n = double(next.members[c].size());
      L.x = float(s.fz > 0 ? s.wx / s.fz : s.x / n);  // the force-weighted centroid
      L.y = float(s.fz > 0 ? s.wy / s.fz : s.y / n);
      L.fz = float(s.fz);
      L.fx = float(s.fx);
      L.fy = float(s.fy);
      L.area = float(std::min(s.area, double(next.cell) * next.cell));
      next.loads[c] = L;
    }
    ++count;
  }
  levels->resize(count);
}

}  // namespace

std::vector<LoadLevel> BuildLoadLevels(const std::vector<SurfaceLoad>& loads, int max_levels) {
  std::vector<LoadLevel> levels;
  ClusterBuildBuffers buffers;
  BuildLevels(loads, max_levels, &levels, &buffers);
  return levels;
}

ClusterHierarchy BuildClusterHierarchy(const std::vector<SurfaceLoad>& loads, float ratio) {
  ClusterHierarchy h;
  BuildClusterHierarchy(loads, ratio, &h);
  return h;
}

void BuildClusterHierarchy(const std::vector<SurfaceLoad>& loads, float ratio, ClusterHierarchy* out) {
  ClusterHierarchy& h = *out;
  ClusterBuildBuffers& b = h.buffers;
  if (ratio > 0) {
    BuildLevels(loads, 8, &h.levels, &b);
  } else {
    h.levels.resize(1);
    h.levels[0].cell = 0;
    h.levels[0].loads.assign(loads.begin(), loads.end());
    h.levels[0].members.clear();
  }
  const size_t top = h.levels.size() - 1;
  // Top down, each level in the order of its parents (stable: a counting sort by the
  // parents' new positions), so that siblings are one run; parent[l] is then
  // rewritten to the parents' new positions.
  for (size_t l = top + 1; l-- > 0;) {
    LoadLevel& lv = h.levels[l];
    const size_t n = lv.loads.size();
    std::vector<int32_t>& order = b.order;
    order.resize(n);
    if (l == top) {
      for (size_t j = 0; j < n; ++j) order[j] = int32_t(j);
    } else {
      const std::vector<int32_t>& parent = b.parent[l];
      const size_t parents = h.levels[l + 1].loads.size();
      b.start.assign(parents + 1, 0);
      for (size_t j = 0; j < n; ++j) ++b.start[size_t(b.new_position_up[size_t(parent[j])]) + 1];
      for (size_t p = 0; p < parents; ++p) b.start[p + 1] += b.start[p];
      for (size_t j = 0; j < n; ++j) order[size_t(b.start[size_t(b.new_position_up[size_t(parent[j])])]++)] = int32_t(j);
      b.sorted_loads.resize(n);
      b.sorted_parent.resize(n);
      if (b.sorted_members.size() < lv.members.size()) b.sorted_members.resize(lv.members.size());
      for (size_t k = 0; k < n; ++k) {
        const size_t j = size_t(order[k]);
        b.sorted_loads[k] = lv.loads[j];
        if (!lv.members.empty()) b.sorted_members[k].swap(lv.members[j]);
        b.sorted_parent[k] = b.new_position_up[size_t(parent[j])];
      }
      lv.loads.swap(b.sorted_loads);
      // The members' vectors change places (each keeps its room): the sorted ones
      // become the level's, the level's emptied ones the spares.
      for (size_t k = 0; k < lv.members.size(); ++k) lv.members[k].swap(b.sorted_members[k]);
      b.parent[l].swap(b.sorted_parent);
    }
    b.new_position_up.resize(n);
    for (size_t k = 0; k < n; ++k) b.new_position_up[size_t(order[k])] = int32_t(k);
  }
  h.level_offset.clear();
  h.loads.clear();
  h.cells.clear();
  for (size_t l = 0; l < h.levels.size(); ++l) {
    const LoadLevel& lv = h.levels[l];
    h.level_offset.push_back(int32_t(h.loads.size()));
    h.loads.insert(h.loads.end(), lv.loads.begin(), lv.loads.end());
    for (size_t j = 0; j < lv.loads.size(); ++j) {
      ClusterCell c;
      c.level = int32_t(l);
      if (l == 0) {
        c.x0 = c.x1 = lv.loads[j].x;
        c.y0 = c.y1 = lv.loads[j].y;
      } else {
        // The cell of the grid that holds the members (the first one's, as they share it).
        const SurfaceLoad& m = loads[lv.members[j][0]];
        const float ix = std::floor(m.x / lv.cell), iy = std::floor(m.y / lv.cell);
        c.x0 = ix * lv.cell;
        c.y0 = iy * lv.cell;
        c.x1 = c.x0 + lv.cell;
        c.y1 = c.y0 + lv.cell;
      }
      h.cells.push_back(c);
    }
  }
  h.child_first.assign(h.loads.size(), 0);
  h.child_count.assign(h.loads.size(), 0);
  for (size_t l = 0; l < top; ++l) {
    for (size_t j = 0; j < h.levels[l].loads.size(); ++j) {
      const int32_t self = h.level_offset[l] + int32_t(j), up = h.level_offset[l + 1] + b.parent[l][j];
      h.cells[size_t(self)].parent = up;
      if (h.child_count[size_t(up)]++ == 0) h.child_first[size_t(up)] = self;
    }
  }
  h.top_first = h.level_offset[top];
  h.top_count = int32_t(h.levels[top].loads.size());
}

}  // namespace vtim
