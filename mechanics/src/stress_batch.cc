#include "vtim/mechanics/stress_batch.h"

#include <cmath>
#include <cstring>

#include "vtim/mechanics/subsoil_stress.h"

namespace vtim {
namespace {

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
// log m = 2 atanh(s), s = (m - 1) / (m + 1), |s| <= 0.172, by its series to s^9
// (truncation below 1e-9 relative).
inline float LogSeries(float t) {
  const int32_t bits = BitsOf(t);
  int32_t e = ((bits >> 23) & 0xff) - 127;
  float m = FloatOf((bits & 0x007fffff) | 0x3f800000);  // [1, 2)
  const bool high = m > 1.41421356f;
  m = high ? 0.5f * m : m;
  e = high ? e + 1 : e;
  const float s = (m - 1.0f) / (m + 1.0f), s2 = s * s;
  const float series =
      s * (2.0f + s2 * (2.0f / 3.0f + s2 * (2.0f / 5.0f + s2 * (2.0f / 7.0f + s2 * (2.0f / 9.0f)))));
  const float fe = float(e);
  return fe * kLn2Hi + (series + fe * kLn2Lo);
}

// exp(y) for y in [-87, 0]: y = k ln 2 + r, |r| <= ln 2 / 2, e^r by its Taylor series
// to r^7 (truncation below 6e-9 relative), times 2^k.
inline float ExpSeries(float y) {
  y = y < -87.0f ? -87.0f : y;
  const float k = (y * kLog2e + kRoundShift) - kRoundShift;
  const float r = (y - k * kLn2Hi) - k * kLn2Lo;
  const float p =
      1.0f + r * (1.0f + r * (1.0f / 2.0f + r * (1.0f / 6.0f + r * (1.0f / 24.0f + r * (1.0f / 120.0f +
                                                                                       r * (1.0f / 720.0f + r * (1.0f / 5040.0f)))))));
  return p * FloatOf((int32_t(k) + 127) << 23);
}

// The far field of LoadStress (the same operations, the series for the C library's
// logf and expf) for every cluster; the vectorised loop.
__attribute__((target_clones("avx512f", "avx2", "default"))) void FarField(
    size_t n, const float* __restrict x, const float* __restrict y, const float* __restrict fz,
    const float* __restrict fx, const float* __restrict fy, const float* __restrict area, float v, float cx,
    float cy, float z, float* __restrict part) {
  const float z2 = z * z, half_v = 0.5f * v, v_minus_2 = v - 2.0f, inv_2pi = 1.0f / (2.0f * kPi);
  const float a = 0.5f * v + 1.0f;
  for (size_t u = 0; u < n; ++u) {
    const float dx = cx - x[u], dy = cy - y[u];
    const float d2 = dx * dx + dy * dy;
    const float inv_R2 = 1.0f / (d2 + z2);
    const float p = ExpSeries(half_v * LogSeries(z2 * inv_R2)) * inv_R2 * inv_2pi;
    // LoadStress's square correction, the same operations.
    const float k = a * area[u] * inv_R2 * (1.0f / 6.0f);
    const float c = k * ((a + 1.0f) * d2 * inv_R2 - 1.0f);
    const float normal = v * p * fz[u] * (1.0f + c);
    part[u] = normal + v * v_minus_2 * p * ((fx[u] * dx + fy[u] * dy) / z) * (1.0f + c - k);
  }
}

// One cluster's far field at every node of a patch (FarField's operations, one
// cluster, the nodes in the lanes); the nodes' sums take it in order.
__attribute__((target_clones("avx512f", "avx2", "default"))) void FarFieldAtNodes(
    size_t nodes, float x, float y, float fz, float fx, float fy, float area, const float* __restrict cx,
    const float* __restrict cy, const float* __restrict z, const float* __restrict v, float* __restrict part) {
  const float inv_2pi = 1.0f / (2.0f * kPi);
  for (size_t m = 0; m < nodes; ++m) {
    const float zm = z[m], vm = v[m];
    const float z2 = zm * zm, half_v = 0.5f * vm, v_minus_2 = vm - 2.0f;
    const float dx = cx[m] - x, dy = cy[m] - y;
    const float d2 = dx * dx + dy * dy;
    const float inv_R2 = 1.0f / (d2 + z2);
    const float p = ExpSeries(half_v * LogSeries(z2 * inv_R2)) * inv_R2 * inv_2pi;
    // LoadStress's square correction, the same operations.
    const float a = 0.5f * vm + 1.0f, k = a * area * inv_R2 * (1.0f / 6.0f);
    const float c = k * ((a + 1.0f) * d2 * inv_R2 - 1.0f);
    const float normal = vm * p * fz * (1.0f + c);
    part[m] = normal + vm * v_minus_2 * p * ((fx * dx + fy * dy) / zm) * (1.0f + c - k);
  }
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
  float min_z2 = INFINITY;
  for (size_t m = 0; m < nodes; ++m) {
    sigma[m] = 0;
    min_z2 = z[m] * z[m] < min_z2 ? z[m] * z[m] : min_z2;
  }
  for (size_t u = 0; u < b.size(); ++u) {
    float* row = part + u * nodes;
    FarFieldAtNodes(nodes, b.x[u], b.y[u], b.fz[u], b.fx[u], b.fy[u], b.area[u], cx, cy, z, v, row);
    if (other_vt) {
      for (size_t m = 0; m < nodes; ++m) {
        if (vt[m] != v[m]) row[m] = LoadStress(loads[b.used[u]], v[m], vt[m], cx[m] - b.x[u], cy[m] - b.y[u], z[m]);
      }
    }
    // Near pairs (a node within twice the cluster's side) are LoadStress itself.
    if (min_z2 < b.near2[u]) {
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
  FarField(n, b.x.data(), b.y.data(), b.fz.data(), b.fx.data(), b.fy.data(), b.area.data(), v, cx, cy, z, part);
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
