// Evaluation of rational B-spline (NURBS) height patches with first derivatives:
// the knot span by binary search, the basis functions by the Cox-de Boor recursion,
// their derivatives from the degree-(p-1) basis, and the quotient rule for the
// rational form. Fixed-size stack arrays (degree <= kMaxNurbsDegree); host and device.
#pragma once

#include "vtim/base/hostdev.h"
#include "vtim/mechanics/surface_sample.h"
#include "vtim/tile/nurbs_patch.h"

namespace vtim {

// The span s with knots[s] <= u < knots[s + 1], s in [degree, count - 1]; u at the
// domain's end belongs to the last span. REQUIRES: knots[degree] <= u <= knots[count].
VTIM_HOSTDEV VTIM_INLINE int FindKnotSpan(const float* knots, int degree, int count, float u) {
  int lo = degree, hi = count;
  while (hi - lo > 1) {
    const int mid = (lo + hi) / 2;
    if (u < knots[mid]) hi = mid; else lo = mid;
  }
  return lo;
}

// The degree+1 non-zero basis functions N[k] = N_{s-degree+k, degree}(u) and their
// derivatives dN[k] in span s.
VTIM_HOSTDEV VTIM_INLINE void BasisFunctions(const float* knots, int span, int degree, float u,
                                             float N[kMaxNurbsDegree + 1], float dN[kMaxNurbsDegree + 1]) {
  float lower[kMaxNurbsDegree + 1];  // the degree-1 basis, kept for the derivatives
  N[0] = 1.0f;
  lower[0] = 1.0f;
  for (int d = 1; d <= degree; ++d) {
    if (d == degree) {
      for (int k = 0; k < d; ++k) lower[k] = N[k];
    }
    float carried = 0.0f;
    for (int k = 0; k < d; ++k) {
      const int i = span - d + 1 + k;  // N[k] holds N_{i, d-1}
      const float width = knots[i + d] - knots[i];
      const float t = width > 0.0f ? N[k] / width : 0.0f;
      N[k] = carried + (knots[i + d] - u) * t;  // right part of N_{i-1, d}
      carried = (u - knots[i]) * t;             // left part of N_{i, d}
    }
    N[d] = carried;
  }
  if (degree == 0) {
    dN[0] = 0.0f;
    return;
  }
  for (int k = 0; k <= degree; ++k) {
    const int j = span - degree + k;  // dN[k] is d/du N_{j, degree}
    float v = 0.0f;
    if (k >= 1) {
      const float width = knots[j + degree] - knots[j];
      if (width > 0.0f) v += lower[k - 1] / width;
    }
    if (k < degree) {
      const float width = knots[j + degree + 1] - knots[j + 1];
      if (width > 0.0f) v -= lower[k] / width;
    }
    dN[k] = float(degree) * v;
  }
}

// The patch's height offset and slopes at local (x, y); zero outside its rectangle.
// `data` is the patch's flat float data (NurbsPatch::data).
VTIM_HOSTDEV VTIM_INLINE SurfaceSample EvaluateNurbsPatch(const NurbsPatchHeader& h, const float* data,
                                                          float x, float y) {
  SurfaceSample s;
  if (!(x >= h.x_min && x <= h.x_max && y >= h.y_min && y <= h.y_max)) return s;
  const float* ku = data;
  const float* kv = data + NurbsKnotsU(h);
  const float* cp = kv + NurbsKnotsV(h);
  const float u0 = ku[h.degree_u], u1 = ku[h.count_u];
  const float v0 = kv[h.degree_v], v1 = kv[h.count_v];
  const float dudx = (u1 - u0) / (h.x_max - h.x_min);
  const float dvdy = (v1 - v0) / (h.y_max - h.y_min);
  float u = u0 + (x - h.x_min) * dudx;
  float v = v0 + (y - h.y_min) * dvdy;
  u = u < u0 ? u0 : (u > u1 ? u1 : u);
  v = v < v0 ? v0 : (v > v1 ? v1 : v);
  const int su = FindKnotSpan(ku, h.degree_u, h.count_u, u);
  const int sv = FindKnotSpan(kv, h.degree_v, h.count_v, v);
  float Nu[kMaxNurbsDegree + 1], dNu[kMaxNurbsDegree + 1];
  float Nv[kMaxNurbsDegree + 1], dNv[kMaxNurbsDegree + 1];
  BasisFunctions(ku, su, h.degree_u, u, Nu, dNu);
  BasisFunctions(kv, sv, h.degree_v, v, Nv, dNv);
  // A = sum N N w z, W = sum N N w, and their u and v derivatives.
  float A = 0, Au = 0, Av = 0, W = 0, Wu = 0, Wv = 0;
  for (int b = 0; b <= h.degree_v; ++b) {
    const int j = sv - h.degree_v + b;
    float a = 0, au = 0, w = 0, wu = 0;
    for (int a_i = 0; a_i <= h.degree_u; ++a_i) {
      const int i = su - h.degree_u + a_i;
      const float z = cp[2 * (j * h.count_u + i)];
      const float wt = cp[2 * (j * h.count_u + i) + 1];
      a += Nu[a_i] * wt * z;
      au += dNu[a_i] * wt * z;
      w += Nu[a_i] * wt;
      wu += dNu[a_i] * wt;
    }
    A += Nv[b] * a;
    Au += Nv[b] * au;
    Av += dNv[b] * a;
    W += Nv[b] * w;
    Wu += Nv[b] * wu;
    Wv += dNv[b] * w;
  }
  if (!(W > 0.0f)) return s;
  const float inv = 1.0f / W;
  s.height = A * inv;
  s.dhdx = (Au - s.height * Wu) * inv * dudx;
  s.dhdy = (Av - s.height * Wv) * inv * dvdy;
  return s;
}

}  // namespace vtim
