// The tree code's clusters built in place (BuildClusterHierarchy into a hierarchy
// that held other loads) are, to the bit, those of the plain definition: every level
// a scan over every load, its cells numbered in order of first member, each
// cluster's sums over its loads in index order; each level then stably ordered by
// its parents' positions.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <map>
#include <random>
#include <utility>
#include <vector>

#include "vtim/mechanics/soil_step.h"

namespace vtim {
namespace {

// The definition, written plainly: std::map for the cells, a stable sort for the order.
ClusterHierarchy Reference(const std::vector<SurfaceLoad>& loads, float ratio) {
  ClusterHierarchy h;
  std::vector<std::vector<int32_t>> cluster_of;  // [level][load]
  h.levels.push_back(LoadLevel{0, loads, {}});
  cluster_of.emplace_back();
  for (uint32_t i = 0; i < loads.size(); ++i) cluster_of[0].push_back(int32_t(i));
  if (ratio > 0) {
    for (uint32_t i = 0; i < loads.size(); ++i) h.levels[0].members.push_back({i});
    float side = 0;
    for (const SurfaceLoad& L : loads) side = std::max(side, std::sqrt(L.area));
    h.levels[0].cell = side;
    for (int l = 1; l < 8 && h.levels.back().loads.size() > 1; ++l) {
      LoadLevel next;
      next.cell = side * float(1 << l);
      std::map<std::pair<long, long>, int32_t> cell;
      std::vector<int32_t> of(loads.size());
      std::vector<std::vector<double>> sums;
      for (uint32_t i = 0; i < loads.size(); ++i) {
        const SurfaceLoad& L = loads[i];
        const std::pair<long, long> key{long(std::floor(L.x / next.cell)), long(std::floor(L.y / next.cell))};
        auto [it, added] = cell.emplace(key, int32_t(sums.size()));
        if (added) {
          sums.emplace_back(8, 0.0);
          next.members.emplace_back();
        }
        std::vector<double>& s = sums[size_t(it->second)];
        s[0] += L.fz, s[1] += L.fx, s[2] += L.fy, s[3] += L.area;
        s[4] += double(L.fz) * L.x, s[5] += double(L.fz) * L.y, s[6] += L.x, s[7] += L.y;
        next.members[size_t(it->second)].push_back(i);
        of[i] = it->second;
      }
      for (size_t c = 0; c < sums.size(); ++c) {
        const std::vector<double>& s = sums[c];
        const double n = double(next.members[c].size());
        SurfaceLoad L;
        L.x = float(s[0] > 0 ? s[4] / s[0] : s[6] / n);
        L.y = float(s[0] > 0 ? s[5] / s[0] : s[7] / n);
        L.fz = float(s[0]), L.fx = float(s[1]), L.fy = float(s[2]);
        L.area = float(std::min(s[3], double(next.cell) * next.cell));
        next.loads.push_back(L);
      }
      h.levels.push_back(std::move(next));
      cluster_of.push_back(std::move(of));
    }
  }
  const size_t top = h.levels.size() - 1;
  // parent[l][j]: level l's cluster j's cluster above, from its first load.
  std::vector<std::vector<int32_t>> parent(h.levels.size());
  for (size_t l = 0; l < top; ++l) {
    for (const std::vector<uint32_t>& m : h.levels[l].members) parent[l].push_back(cluster_of[l + 1][m[0]]);
  }
  std::vector<int32_t> position_up;  // the level above's new position of each old index
  for (size_t l = top + 1; l-- > 0;) {
    LoadLevel& lv = h.levels[l];
    std::vector<int32_t> order(lv.loads.size());
    for (size_t j = 0; j < order.size(); ++j) order[j] = int32_t(j);
    if (l < top) {
      std::stable_sort(order.begin(), order.end(), [&](int32_t a, int32_t b) {
        return position_up[size_t(parent[l][size_t(a)])] < position_up[size_t(parent[l][size_t(b)])];
      });
      LoadLevel sorted{lv.cell, {}, {}};
      std::vector<int32_t> sorted_parent;
      for (int32_t j : order) {
        sorted.loads.push_back(lv.loads[size_t(j)]);
        if (!lv.members.empty()) sorted.members.push_back(lv.members[size_t(j)]);
        sorted_parent.push_back(position_up[size_t(parent[l][size_t(j)])]);
      }
      lv = sorted;
      parent[l] = sorted_parent;
    }
    position_up.assign(order.size(), 0);
    for (size_t k = 0; k < order.size(); ++k) position_up[size_t(order[k])] = int32_t(k);
  }
  for (size_t l = 0; l < h.levels.size(); ++l) {
    const LoadLevel& lv = h.levels[l];
    h.level_offset.push_back(int32_t(h.loads.size()));
    for (size_t j = 0; j < lv.loads.size(); ++j) {
      h.loads.push_back(lv.loads[j]);
      ClusterCell c;
      c.level = int32_t(l);
      if (l == 0) {
        c.x0 = c.x1 = lv.loads[j].x;
        c.y0 = c.y1 = lv.loads[j].y;
      } else {
        const SurfaceLoad& m = loads[lv.members[j][0]];
        c.x0 = std::floor(m.x / lv.cell) * lv.cell;
        c.y0 = std::floor(m.y / lv.cell) * lv.cell;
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
      const int32_t self = h.level_offset[l] + int32_t(j), up = h.level_offset[l + 1] + parent[l][j];
      h.cells[size_t(self)].parent = up;
      if (h.child_count[size_t(up)]++ == 0) h.child_first[size_t(up)] = self;
    }
  }
  h.top_first = h.level_offset[top];
  h.top_count = int32_t(h.levels[top].loads.size());
  return h;
}

bool SameBits(const SurfaceLoad& a, const SurfaceLoad& b) { return std::memcmp(&a, &b, sizeof a) == 0; }

void ExpectSame(const ClusterHierarchy& want, const ClusterHierarchy& got, const char* what) {
  SCOPED_TRACE(what);
  ASSERT_EQ(want.levels.size(), got.levels.size());
  for (size_t l = 0; l < want.levels.size(); ++l) {
    ASSERT_EQ(want.levels[l].cell, got.levels[l].cell) << "level " << l;
    ASSERT_EQ(want.levels[l].loads.size(), got.levels[l].loads.size()) << "level " << l;
    ASSERT_EQ(want.levels[l].members, got.levels[l].members) << "level " << l;
  }
  ASSERT_EQ(want.level_offset, got.level_offset);
  ASSERT_EQ(want.loads.size(), got.loads.size());
  for (size_t i = 0; i < want.loads.size(); ++i) {
    ASSERT_TRUE(SameBits(want.loads[i], got.loads[i])) << "cluster " << i;
    const ClusterCell &a = want.cells[i], &b = got.cells[i];
    ASSERT_TRUE(a.x0 == b.x0 && a.y0 == b.y0 && a.x1 == b.x1 && a.y1 == b.y1 && a.parent == b.parent &&
                a.level == b.level)
        << "cluster " << i;
  }
  ASSERT_EQ(want.child_first, got.child_first);
  ASSERT_EQ(want.child_count, got.child_count);
  ASSERT_EQ(want.top_first, got.top_first);
  ASSERT_EQ(want.top_count, got.top_count);
}

// Tire-like patches of square loads (the paper's element of about 9 mm) at random
// places, some without normal force (their clusters sit at the plain centroid).
std::vector<SurfaceLoad> Patches(int patches, uint32_t seed, float x0 = 1.0f, float y0 = 1.0f) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> place(0.0f, 2.0f), force(0.0f, 30.0f);
  std::vector<SurfaceLoad> loads;
  for (int p = 0; p < patches; ++p) {
    const float cx = x0 + place(rng), cy = y0 + place(rng), side = 0.009f;
    for (int j = 0; j < 20; ++j) {
      for (int i = 0; i < 30; ++i) {
        SurfaceLoad L;
        L.x = cx + float(i) * side + 0.1f * side * place(rng);
        L.y = cy + float(j) * side;
        L.area = side * side;
        L.fz = (i + j) % 7 == 0 ? 0.0f : force(rng);
        L.fx = 0.2f * L.fz;
        L.fy = -0.1f * L.fz;
        loads.push_back(L);
      }
    }
  }
  return loads;
}

TEST(ClusterHierarchy, BuiltInPlaceIsThePlainDefinitionToTheBit) {
  const std::vector<std::vector<SurfaceLoad>> cases = {Patches(4, 1), Patches(1, 2), Patches(8, 3), {}, Patches(4, 4)};
  for (const float ratio : {0.25f, 0.0f, 0.5f}) {
    ClusterHierarchy reused;  // holds the previous case's tree each time
    for (size_t k = 0; k < cases.size(); ++k) {
      const ClusterHierarchy want = Reference(cases[k], ratio);
      BuildClusterHierarchy(cases[k], ratio, &reused);
      ExpectSame(want, reused, ratio == 0 ? "in place, direct sum" : "in place");
      ExpectSame(want, BuildClusterHierarchy(cases[k], ratio), "by value");
    }
  }
}

// Coordinates within FLT_MIN of a cell below zero (x / cell subnormal, where halving
// the cell does not halve the quotient exactly) and negative ones: the same clusters.
TEST(ClusterHierarchy, TinyAndNegativeCoordinatesGiveThePlainDefinition) {
  std::vector<SurfaceLoad> loads = Patches(3, 5, -1.0f, -1.5f);
  for (float x : {-1e-44f, -1.4e-45f, -3e-39f, 1e-44f, -0.0f}) {
    SurfaceLoad L = loads[0];
    L.x = x;
    L.y = -x;
    L.area = 0.25f;  // cells of 1 m and up: x / cell underflows to -0 at some level
    loads.push_back(L);
  }
  ClusterHierarchy reused;
  BuildClusterHierarchy(Patches(2, 6), 0.25f, &reused);
  BuildClusterHierarchy(loads, 0.25f, &reused);
  ExpectSame(Reference(loads, 0.25f), reused, "tiny");
  // BuildLoadLevels: the same levels, in first-member order.
  const std::vector<LoadLevel> levels = BuildLoadLevels(loads);
  const ClusterHierarchy want = Reference(loads, 0.25f);
  ASSERT_EQ(levels.size(), want.levels.size());
  for (size_t l = 0; l < levels.size(); ++l) {
    std::vector<std::vector<uint32_t>> a = levels[l].members, b = want.levels[l].members;
    std::sort(a.begin(), a.end());
    std::sort(b.begin(), b.end());
    ASSERT_EQ(a, b) << "level " << l;
    for (size_t j = 1; j < levels[l].members.size(); ++j) ASSERT_LT(levels[l].members[j - 1][0], levels[l].members[j][0]);
  }
}

}  // namespace
}  // namespace vtim
