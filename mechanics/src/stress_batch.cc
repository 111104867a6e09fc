#include "vtim/mechanics/stress_batch.h"

#include <cmath>
#include <cstring>
#include <vector>

#include "vtim/mechanics/subsoil_stress.h"

namespace vtim {
namespace {

// The far field's loops are written with fmaf (one rounding, the same value on every
// instruction set: the baseline clone calls the C library's fmaf, which rounds once
// too), so their clones are the instruction sets that have it: AVX-512 and AVX2 with
// FMA (x86-64-v4 and v3).
#define VTIM_FMA_CLONES __attribute__((target_clones("arch=x86-64-v4", "arch=x86-64-v3", "default")))

// ln 2 in two parts: kLn2Hi has few enough bits that e * kLn2Hi is exact for |e| < 256.
constexpr float kLn2Hi = 0.693145751953125f;
constexpr float kLn2Lo = 1.4286068202862268e-6f;  // ln 2 - kLn2Hi
constexpr float kLog2e = 1.44269504088896341f;
constexpr float kRoundShift = 12582912.0f;  // 1.5 * 2^23: x + it - it rounds x to an integer

inline float FloatOf(int32_t bits) {
  float f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}
inline int32_t BitsOf(float f) {
  int32_t b;
  std::memcpy(&b, &f, sizeof b);
  return b;
}

// log(t) for a positive normal t: t = m 2^e with m in [sqrt(1/2), sqrt(2)), and
// log m = log(1 + x), x = m - 1 (exact, Sterbenz), as x - x^2 / 2 + x^3 P(x), P of
// degree 7 fitted to log(1 + x) on that interval (weighted least squares at 4,000
// Chebyshev points, relative to log(1 + x)), by fmaf. Over t in (2^-20, 2] it is
// within 8.1e-8 of log t relative (the C library's logf: 7.8e-8), where the series
// of atanh((m - 1) / (m + 1)) that it replaces gave 2.2e-7, and it has no division
// (a vector division costs some ten cycles; the pair loop had three).
inline float LogSeries(float t) {
  const int32_t bits = BitsOf(t);
  int32_t e = ((bits >> 23) & 0xff) - 127;
  float m = FloatOf((bits & 0x007fffff) | 0x3f800000);  // [1, 2)
  const bool high = m > 1.41421356f;
  m = high ? 0.5f * m : m;
  e = high ? e + 1 : e;
  const float x = m - 1.0f, x2 = x * x;
  float p = -0.0736286789f;
  p = fmaf(p, x, 0.126203269f);
  p = fmaf(p, x, -0.13202104f);
  p = fmaf(p, x, 0.142271146f);
  p = fmaf(p, x, -0.166213706f);
  p = fmaf(p, x, 0.19999826f);
  p = fmaf(p, x, -0.250008523f);
  p = fmaf(p, x, 0.333333552f);
  const float series = fmaf(x2, fmaf(x, p, -0.5f), x);
  const float fe = float(e);
  return fmaf(fe, kLn2Hi, fmaf(fe, kLn2Lo, series));
}

// exp(y) for y in [-87, 0]: y = k ln 2 + r, |r| <= ln 2 / 2, e^r by its Taylor series
// to r^7 (truncation below 6e-9 relative), times 2^k, by fmaf: within 7.9e-8 of
// e^y relative over [-87, 0] (1.0e-7 before, in separate products and sums).
inline float ExpSeries(float y) {
  y = y < -87.0f ? -87.0f : y;
  const float k = fmaf(y, kLog2e, kRoundShift) - kRoundShift;
  const float r = fmaf(-k, kLn2Lo, fmaf(-k, kLn2Hi, y));
  float p = 1.0f / 5040.0f;
  p = fmaf(p, r, 1.0f / 720.0f);
  p = fmaf(p, r, 1.0f / 120.0f);
  p = fmaf(p, r, 1.0f / 24.0f);
  p = fmaf(p, r, 1.0f / 6.0f);
  p = fmaf(p, r, 0.5f);
  p = fmaf(p, r, 1.0f);
  p = fmaf(p, r, 1.0f);
  return p * FloatOf((int32_t(k) + 127) << 23);
}

// What a pair's far field needs of its node, computed once a node, not once a pair.
struct FarFieldTerms {
  float z2, half_v, factor, a, a1, tangential, inv_z;  // z^2, v / 2, v, (v + 2) / 2, a + 1, v (v - 2), 1 / z
};
inline FarFieldTerms NodeTerms(float z, float v) {
  FarFieldTerms t;
  t.z2 = z * z;
  t.half_v = 0.5f * v;
  t.factor = v;
  t.a = 0.5f * v + 1.0f;
  t.a1 = t.a + 1.0f;
  t.tangential = v * (v - 2.0f);
  t.inv_z = 1.0f / z;
  return t;
}

// One pair's far field: LoadStress's point load with its square correction (Eqs. 5 and
// 12), the series for the C library's logf and expf, and the node's terms computed
// once (FarFieldTerms) instead of once a pair, so that a pair spends one division.
inline float FarFieldPair(float dx, float dy, float fz, float fx, float fy, float area, float z2, float half_v,
                          float v, float a, float a1, float tangential, float inv_z) {
  const float inv_2pi = 1.0f / (2.0f * kPi);
  const float d2 = fmaf(dx, dx, dy * dy);
  const float inv_R2 = 1.0f / (d2 + z2);
  const float p = ExpSeries(half_v * LogSeries(z2 * inv_R2)) * inv_R2 * inv_2pi;
  // LoadStress's square correction.
  const float k = a * area * inv_R2 * (1.0f / 6.0f);
  const float c = k * fmaf(a1 * d2, inv_R2, -1.0f);
  const float normal = v * p * fz * (1.0f + c);
  return fmaf(tangential * p * (fmaf(fx, dx, fy * dy) * inv_z), (1.0f + c) - k, normal);
}

// The far field of every cluster at one node; the vectorised loop of SumLoadStresses.
VTIM_FMA_CLONES void FarField(
    size_t n, const float* __restrict x, const float* __restrict y, const float* __restrict fz,
    const float* __restrict fx, const float* __restrict fy, const float* __restrict area, const FarFieldTerms t,
    float cx, float cy, float* __restrict part) {
  for (size_t u = 0; u < n; ++u) {
    part[u] = FarFieldPair(cx - x[u], cy - y[u], fz[u], fx[u], fy[u], area[u], t.z2, t.half_v, t.factor, t.a, t.a1,
                           t.tangential, t.inv_z);
  }
}

// The node terms of a patch, structure of arrays (PatchLoadStresses' scratch).
struct NodeTermArrays {
  const float* z2;
  const float* half_v;
  const float* v;
  const float* a;
  const float* a1;
  const float* tangential;
  const float* inv_z;
};

// One cluster's far field at every node of a patch (FarFieldPair, the nodes in the
// lanes); with `sigma`, each node's sum takes it in the same loop (the cluster has
// no near pair and no node of the paper's form: nothing replaces a part first).
template <bool kAdd>
__attribute__((always_inline)) inline void FarFieldAtNodesBody(size_t nodes, float x, float y, float fz, float fx,
                                                               float fy, float area, const float* __restrict cx,
                                                               const float* __restrict cy, const NodeTermArrays& t,
                                                               float* __restrict part, float* __restrict sigma) {
  const float* __restrict z2 = t.z2;
  const float* __restrict half_v = t.half_v;
  const float* __restrict v = t.v;
  const float* __restrict a = t.a;
  const float* __restrict a1 = t.a1;
  const float* __restrict tangential = t.tangential;
  const float* __restrict inv_z = t.inv_z;
  for (size_t m = 0; m < nodes; ++m) {
    const float s = FarFieldPair(cx[m] - x, cy[m] - y, fz, fx, fy, area, z2[m], half_v[m], v[m], a[m], a1[m],
                                 tangential[m], inv_z[m]);
    part[m] = s;
    if constexpr (kAdd) sigma[m] += s;
  }
}

VTIM_FMA_CLONES void FarFieldAtNodes(
    size_t nodes, float x, float y, float fz, float fx, float fy, float area, const float* __restrict cx,
    const float* __restrict cy, const NodeTermArrays t, float* __restrict part) {
  FarFieldAtNodesBody<false>(nodes, x, y, fz, fx, fy, area, cx, cy, t, part, nullptr);
}

VTIM_FMA_CLONES void FarFieldAtNodesAdded(
    size_t nodes, float x, float y, float fz, float fx, float fy, float area, const float* __restrict cx,
    const float* __restrict cy, const NodeTermArrays t, float* __restrict part, float* __restrict sigma) {
  FarFieldAtNodesBody<true>(nodes, x, y, fz, fx, fy, area, cx, cy, t, part, sigma);
}

__attribute__((target_clones("avx512f", "avx2", "default"))) void AddRow(size_t nodes, const float* __restrict row,
                                                                         float* __restrict sigma) {
  for (size_t m = 0; m < nodes; ++m) sigma[m] += row[m];
}

// sum[m] += row[m]+ in double, one row. The positive part is chosen in float and then
// widened: written as double(row > 0 ? row : 0), the widening sat in a branch (it may
// trap, so GCC would not run it on both sides) and the loop stayed scalar, a branch
// per pair. The same values.
__attribute__((target_clones("avx512f", "avx2", "default"))) void AddPositiveRow(size_t nodes,
                                                                                 const float* __restrict row,
                                                                                 double* __restrict sum) {
  for (size_t m = 0; m < nodes; ++m) {
    const float positive = row[m] > 0.0f ? row[m] : 0.0f;
    sum[m] += double(positive);
  }
}

}  // namespace

void PatchLoadStresses(const StressBatch& b, const SurfaceLoad* loads, size_t nodes, const float* cx,
                       const float* cy, const float* z, const float* v, float* part, float* sigma,
                       const float* vt) {
  bool other_vt = false;  // a node with the paper's Cerruti form
  for (size_t m = 0; vt && m < nodes; ++m) other_vt = other_vt || vt[m] != v[m];
  // The nodes' terms, one array each (kept per thread: a step allocates nothing here).
  thread_local std::vector<float> terms;
  terms.resize(7 * nodes);
  float* const t0 = terms.data();
  const NodeTermArrays t{t0, t0 + nodes, t0 + 2 * nodes, t0 + 3 * nodes, t0 + 4 * nodes, t0 + 5 * nodes,
                         t0 + 6 * nodes};
  float min_z2 = INFINITY;
  for (size_t m = 0; m < nodes; ++m) {
    sigma[m] = 0;
    min_z2 = z[m] * z[m] < min_z2 ? z[m] * z[m] : min_z2;
    const FarFieldTerms n = NodeTerms(z[m], v[m]);
    t0[m] = n.z2;
    t0[nodes + m] = n.half_v;
    t0[2 * nodes + m] = n.factor;
    t0[3 * nodes + m] = n.a;
    t0[4 * nodes + m] = n.a1;
    t0[5 * nodes + m] = n.tangential;
    t0[6 * nodes + m] = n.inv_z;
  }
  for (size_t u = 0; u < b.size(); ++u) {
    float* row = part + u * nodes;
    // Near pairs (a node within twice the cluster's side) are LoadStress itself.
    const bool near = min_z2 < b.near2[u];
    if (!other_vt && !near) {
      // Nothing replaces a far pair: the sums take the row as it is made.
      FarFieldAtNodesAdded(nodes, b.x[u], b.y[u], b.fz[u], b.fx[u], b.fy[u], b.area[u], cx, cy, t, row, sigma);
      continue;
    }
    FarFieldAtNodes(nodes, b.x[u], b.y[u], b.fz[u], b.fx[u], b.fy[u], b.area[u], cx, cy, t, row);
    if (other_vt) {
      for (size_t m = 0; m < nodes; ++m) {
        if (vt[m] != v[m]) row[m] = LoadStress(loads[b.used[u]], v[m], vt[m], cx[m] - b.x[u], cy[m] - b.y[u], z[m]);
      }
    }
    if (near) {
      for (size_t m = 0; m < nodes; ++m) {
        const float dx = cx[m] - b.x[u], dy = cy[m] - b.y[u];
        if (dx * dx + dy * dy + z[m] * z[m] < b.near2[u]) {
          row[m] = LoadStress(loads[b.used[u]], v[m], vt ? vt[m] : v[m], dx, dy, z[m]);
        }
      }
    }
    AddRow(nodes, row, sigma);
  }
}

__attribute__((target_clones("avx512f", "avx2", "default"))) void SharePatchEnergy(
    size_t clusters, size_t nodes, const float* __restrict part, const float* __restrict energy,
    const int32_t* __restrict used, double* __restrict sum, double* __restrict acc, double* __restrict to) {
  for (size_t m = 0; m < nodes; ++m) sum[m] = 0;
  // Each node's positive parts in the clusters' order, a row of nodes at a time.
  for (size_t u = 0; u < clusters; ++u) AddPositiveRow(nodes, part + u * nodes, sum);
  // Node by node (in order), every cluster's share at once: each cluster's total
  // takes its shares in the nodes' order.
  for (size_t u = 0; u < clusters; ++u) acc[u] = to[used[u]];
  for (size_t m = 0; m < nodes; ++m) {
    if (!(energy[m] > 0 && sum[m] > 0)) continue;
    const double e = double(energy[m]), s = sum[m];
    for (size_t u = 0; u < clusters; ++u) {
      const float p = part[u * nodes + m];
      acc[u] += e * double(p > 0.0f ? p : 0.0f) / s;
    }
  }
  for (size_t u = 0; u < clusters; ++u) to[used[u]] = acc[u];
}

void StressBatch::Assign(const SurfaceLoad* loads, const int32_t* index, size_t n) {
  for (std::vector<float>* a : {&x, &y, &fz, &fx, &fy, &near2, &area}) a->resize(n);
  used.assign(index, index + n);
  max_near2 = 0;
  for (size_t u = 0; u < n; ++u) {
    const SurfaceLoad& L = loads[index[u]];
    x[u] = L.x;
    y[u] = L.y;
    fz[u] = L.fz;
    fx[u] = L.fx;
    fy[u] = L.fy;
    area[u] = L.area;
    const float side = sqrtf(L.area);
    near2[u] = 4.0f * side * side;  // as LoadStress's test
    max_near2 = near2[u] > max_near2 ? near2[u] : max_near2;
  }
}

float SumLoadStresses(const StressBatch& b, const SurfaceLoad* loads, float v, float cx, float cy, float z,
                      float* part, float vt) {
  const size_t n = b.size();
  if (vt == 0.0f) vt = v;
  if (vt != v) {  // the paper's Cerruti form: LoadStress itself
    float sigma = 0;
    for (size_t u = 0; u < n; ++u) {
      part[u] = LoadStress(loads[b.used[u]], v, vt, cx - b.x[u], cy - b.y[u], z);
      sigma += part[u];
    }
    return sigma;
  }
  FarField(n, b.x.data(), b.y.data(), b.fz.data(), b.fx.data(), b.fy.data(), b.area.data(), NodeTerms(z, v), cx, cy,
           part);
  // A node deeper than twice every cluster's side has no near pair (the usual case:
  // a cluster is used only where its cell is a fraction of its distance).
  if (z * z < b.max_near2) {
    for (size_t u = 0; u < n; ++u) {
      const float dx = cx - b.x[u], dy = cy - b.y[u];
      if (dx * dx + dy * dy + z * z < b.near2[u]) part[u] = LoadStress(loads[b.used[u]], v, dx, dy, z);
    }
  }
  float sigma = 0;
  for (size_t u = 0; u < n; ++u) sigma += part[u];
  return sigma;
}

}  // namespace vtim
