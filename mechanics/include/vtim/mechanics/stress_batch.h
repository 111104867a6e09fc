// The soil step's innermost loop: the vertical stress of every cluster a patch sums
// at one node. The scalar loop called LoadStress per pair, with a logarithm and an
// exponential from the C library each; here the far-field pairs (Eqs. 5 and 12, all
// of them where the node lies deeper than twice every cluster's side) run as one
// loop the compiler vectorises: the logarithm and the exponential are polynomials
// (their series, to about 1e-7 relative), so a pair's stress is LoadStress's to
// float rounding. Near pairs are LoadStress itself. Host only.
//
// Thread safety: a StressBatch belongs to one thread (a patch of the step's loop).
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "vtim/mechanics/subsoil_stress.h"

namespace vtim {

struct StressBatch {
  // The clusters, structure of arrays: position (m), forces (N), and 4 side^2 (m^2),
  // LoadStress's near-field bound (side = sqrt(area)).
  std::vector<float> x, y, fz, fx, fy, near2, area;  // area: m^2, for the far field's square correction
  std::vector<int32_t> used;  // each one's index in the loads passed to Assign
  float max_near2 = 0;        // the largest near2

  // The clusters loads[used[0..n)], kept until the next Assign. Reuses its room.
  void Assign(const SurfaceLoad* loads, const int32_t* used, size_t n);
  size_t size() const { return used.size(); }
};

// part[u] = LoadStress(loads[b.used[u]], v, cx - x, cy - y, z) for every cluster of the
// batch (far pairs to float rounding); returns their sum, added in order. REQUIRES z > 0.
// vt: the tangential part's factor (TangentialConcentrationFactor); 0 means v.
float SumLoadStresses(const StressBatch& b, const SurfaceLoad* loads, float v, float cx, float cy, float z,
                      float* part, float vt = 0.0f);

// The same for a patch's nodes at once (the soil step's loop): for every node m of
// `nodes` (at cx[m], cy[m], depth z[m] > 0, factor v[m]) and every cluster u of the
// batch, part[u * nodes + m] is what SumLoadStresses writes to its part[u], and
// sigma[m] its return: each node's stresses added in the clusters' order, so the
// sums are SumLoadStresses' to the bit. The loop runs over the nodes, which the
// compiler vectorises without reordering any node's sum. REQUIRES: part holds
// b.size() * nodes floats.
// vt[m] (nullptr: v[m]) is node m's tangential factor; a node whose vt differs from
// its v (the paper's Cerruti form) takes LoadStress itself.
void PatchLoadStresses(const StressBatch& b, const SurfaceLoad* loads, size_t nodes, const float* cx,
                       const float* cy, const float* z, const float* v, float* part, float* sigma,
                       const float* vt = nullptr);

// Each node's energy (J, energy[m]; only where > 0) shared among the `clusters` that
// stress it by their positive part of its stress (part as PatchLoadStresses writes
// it): to[used[u]] += energy[m] part[u][m]+ / sum_u part[u][m]+, added for each
// cluster in the nodes' order; each node's sum (into sum[m]) in the clusters' order.
// REQUIRES: used[0..clusters) distinct; acc holds `clusters` doubles (scratch).
void SharePatchEnergy(size_t clusters, size_t nodes, const float* part, const float* energy, const int32_t* used,
                      double* sum, double* acc, double* to);

}  // namespace vtim
