// Subsoil vertical stress from surface loads: Frohlich's concentrated normal load
// (Eq. 5, with the concentration factor of Eq. 4; v = 3 is Boussinesq, Eq. 3) and
// Cerruti's tangential load (Eq. 12 is the v = 3 form; by default the project
// generalises it to v with the prefactor v (v - 2) / (2 pi) that keeps moment
// equilibrium: the integral of sigma_z x over a plane at depth z equals H z for every
// v; SoilParameters::cerruti_form = kPaper keeps the paper's v = 3 form). Host and device.
//
// A load is the resultant of a contact patch of area A; near the patch (closer than
// twice its side) it is integrated as a uniformly loaded square (the normal part
// exactly in depth by rays, the tangential part by m x m point loads), so that no
// node sees a singular stress and a uniform pressure q over a wide area gives q at
// every depth.
#pragma once

#include <cmath>

#include "vtim/base/hostdev.h"
#include "vtim/mechanics/soil_state.h"

namespace vtim {

constexpr float kPi = 3.14159265358979f;
constexpr int kMaxNearFieldSplit = 8;

// Eq. 4: v = 6 + (6 - 4)(rho - rho_min) / (rho_min - rho_max), rho clamped to the
// bounds; or the class's fixed factor.
VTIM_HOSTDEV VTIM_INLINE float ConcentrationFactor(const SoilConstants& s, float rho) {
  if (s.concentration_mode == int32_t(ConcentrationMode::kFixed)) return s.concentration_factor;
  rho = fminf(fmaxf(rho, s.min_density), s.max_density);
  return 6.0f + 2.0f * (rho - s.min_density) / (s.min_density - s.max_density);
}

// The concentration factor of a node's tangential stress (Eq. 12): its own v in the
// project's form, 3 in the paper's (SoilParameters::cerruti_form).
VTIM_HOSTDEV VTIM_INLINE float TangentialConcentrationFactor(const SoilConstants& s, float v) {
  return s.cerruti_form == int32_t(CerrutiForm::kPaper) ? 3.0f : v;
}

// (z / R)^v / R^2 and its pieces for R^2 = r2 + z^2.
VTIM_HOSTDEV VTIM_INLINE float PowerRatio(float v, float r2, float z, float* inv_R2) {
  const float R2 = r2 + z * z;
  *inv_R2 = 1.0f / R2;
  // (z / R)^v = (z^2 / R^2)^(v / 2)
  return expf(0.5f * v * logf(z * z * *inv_R2));
}

// Eq. 5: sigma_z = v W z^v / (2 pi R^(v + 2)), Pa. W > 0 presses down. REQUIRES z > 0.
VTIM_HOSTDEV VTIM_INLINE float FrohlichStress(float v, float W, float r2, float z) {
  float inv_R2;
  const float p = PowerRatio(v, r2, z, &inv_R2);
  return v * W * (1.0f / (2.0f * kPi)) * p * inv_R2;
}

// Eq. 12 generalised: sigma_z = v (v - 2) H x z^(v - 1) / (2 pi R^(v + 2)), where x is
// the horizontal distance along the force (positive ahead of it). For v = 3 this is
// 3 H x z^2 / (2 pi R^5). Here hx, hy is the force and dx, dy the offset of the point.
VTIM_HOSTDEV VTIM_INLINE float CerrutiStress(float v, float hx, float hy, float dx, float dy, float z) {
  float inv_R2;
  const float p = PowerRatio(v, dx * dx + dy * dy, z, &inv_R2);
  // H x z^(v-1) / R^(v+2) = (H . d) (z/R)^v / (z R^2)
  return v * (v - 2.0f) * (1.0f / (2.0f * kPi)) * (hx * dx + hy * dy) * p * inv_R2 / z;
}

// The matching horizontal shear stress tau_zx = v (v - 2) H x^2 z^(v - 2) / (2 pi R^(v + 2))
// for a force along x; over a plane it integrates to H. For tests of the family.
VTIM_HOSTDEV VTIM_INLINE float CerrutiShearStress(float v, float h, float x, float y, float z) {
  float inv_R2;
  const float p = PowerRatio(v, x * x + y * y, z, &inv_R2);
  return v * (v - 2.0f) * (1.0f / (2.0f * kPi)) * h * x * x * p * inv_R2 / (z * z);
}

// One surface load, as the soil sees it.
struct SurfaceLoad {
  float x = 0, y = 0;          // local position of the contact point, m
  float fz = 0;                // normal force, N, > 0 presses down
  float fx = 0, fy = 0;        // tangential force the contact applies to the soil, N
  float area = 0;              // contact area, m^2 (> 0)
  float shear_x = 0, shear_y = 0;      // Janosi shear displacement j of the contact since it began, m
  float slip_x = 0, slip_y = 0;        // slip of the contact over the soil during this step, m
  float bulldoze_x = 0, bulldoze_y = 0;  // sideways motion of the contact in its rut this step, m
};

// Frohlich stress under a uniformly loaded square of side `side` and pressure q, at a
// point offset (dx, dy) from its centre, depth z. In polar coordinates about the
// point, the radial integral is closed-form: from t1 to t2 along a ray it is
// (z^2 / (t1^2 + z^2))^(v/2) - (z^2 / (t2^2 + z^2))^(v/2); the rays are summed over
// kNearFieldRays angles. Exact in depth (q at z -> 0 under the square), so it holds
// however shallow the node is.
constexpr int kNearFieldRays = 48;

// The rays' directions: cos and sin of th_k = (k + 1/2) 2 pi / kNearFieldRays, th_k
// rounded to float as (k + 0.5f) * (2 * kPi / kNearFieldRays) rounds, each value the
// float nearest the exact cosine or sine of it, and the reciprocals of those floats
// as 1.0f / x rounds. A table, so that host and device use the same directions and a
// ray spends no sine, cosine or division on them (the top layer's nodes each have
// about six near pairs of 48 rays; on the device they were most of its time).
#define VTIM_NEAR_FIELD_RAY_COS \
  0.997858942f, 0.980785251f, 0.94693011f, 0.896872759f, 0.831469595f, 0.751839757f, \
  0.659345806f, 0.555570185f, 0.442288667f, 0.321439475f, 0.195090234f, 0.065403074f, \
  -0.0654031634f, -0.195090324f, -0.321439564f, -0.442288637f, -0.555570364f, -0.659345925f, \
  -0.751839876f, -0.831469655f, -0.896872759f, -0.94693017f, -0.98078531f, -0.997858942f, \
  -0.997858882f, -0.980785251f, -0.94693011f, -0.896872699f, -0.831469536f, -0.751839757f, \
  -0.659345806f, -0.555570006f, -0.442288697f, -0.321439266f, -0.195090383f, -0.0654029846f, \
  0.0654034838f, 0.195090413f, 0.321439743f, 0.442288727f, 0.555570424f, 0.659345806f, \
  0.751839936f, 0.831469595f, 0.896872818f, 0.94693023f, 0.98078531f, 0.997858942f
#define VTIM_NEAR_FIELD_RAY_SIN \
  0.0654031336f, 0.195090324f, 0.321439445f, 0.442288727f, 0.555570245f, 0.659345865f, \
  0.751839817f, 0.831469655f, 0.896872759f, 0.94693011f, 0.98078531f, 0.997858942f, \
  0.997858942f, 0.980785251f, 0.94693011f, 0.896872759f, 0.831469536f, 0.751839697f, \
  0.659345746f, 0.555570185f, 0.442288637f, 0.321439445f, 0.195090309f, 0.0654031485f, \
  -0.0654033199f, -0.195090488f, -0.321439594f, -0.442288786f, -0.555570304f, -0.659345865f, \
  -0.751839817f, -0.831469774f, -0.896872759f, -0.94693017f, -0.980785251f, -0.997858942f, \
  -0.997858882f, -0.980785251f, -0.946930051f, -0.896872699f, -0.831469476f, -0.751839817f, \
  -0.659345686f, -0.555570304f, -0.442288548f, -0.321439117f, -0.195090234f, -0.0654028207f
#define VTIM_NEAR_FIELD_RAY_INV_COS \
  1.00214565f, 1.01959121f, 1.0560441f, 1.11498535f, 1.20268977f, 1.33007061f, \
  1.51665485f, 1.79995263f, 2.26096678f, 3.11100554f, 5.12583303f, 15.2898016f, \
  -15.2897806f, -5.12583065f, -3.11100483f, -2.26096702f, -1.79995203f, -1.51665461f, \
  -1.3300705f, -1.20268977f, -1.11498535f, -1.0560441f, -1.01959109f, -1.00214565f, \
  -1.00214577f, -1.01959121f, -1.0560441f, -1.11498547f, -1.20268989f, -1.33007061f, \
  -1.51665485f, -1.79995322f, -2.26096678f, -3.11100769f, -5.12582922f, -15.2898226f, \
  15.2897053f, 5.12582827f, 3.11100292f, 2.26096654f, 1.79995179f, 1.51665485f, \
  1.33007038f, 1.20268977f, 1.11498535f, 1.05604398f, 1.01959109f, 1.00214565f
#define VTIM_NEAR_FIELD_RAY_INV_SIN \
  15.2897873f, 5.12583065f, 3.11100578f, 2.26096654f, 1.79995239f, 1.51665473f, \
  1.3300705f, 1.20268977f, 1.11498535f, 1.0560441f, 1.01959109f, 1.00214565f, \
  1.00214565f, 1.01959121f, 1.0560441f, 1.11498535f, 1.20268989f, 1.33007073f, \
  1.51665497f, 1.79995263f, 2.26096702f, 3.11100578f, 5.12583113f, 15.2897835f, \
  -15.2897434f, -5.12582636f, -3.11100435f, -2.2609663f, -1.79995227f, -1.51665473f, \
  -1.3300705f, -1.20268953f, -1.11498535f, -1.0560441f, -1.01959121f, -1.00214565f, \
  -1.00214577f, -1.01959121f, -1.05604422f, -1.11498547f, -1.20269001f, -1.3300705f, \
  -1.51665509f, -1.79995227f, -2.26096749f, -3.11100912f, -5.12583303f, -15.2898607f
struct NearFieldRays {
  float cos[kNearFieldRays], sin[kNearFieldRays], inv_cos[kNearFieldRays], inv_sin[kNearFieldRays];
};
namespace detail {
#if defined(__CUDACC__)
static __constant__ NearFieldRays kDeviceRays = {{VTIM_NEAR_FIELD_RAY_COS}, {VTIM_NEAR_FIELD_RAY_SIN},
                                                 {VTIM_NEAR_FIELD_RAY_INV_COS}, {VTIM_NEAR_FIELD_RAY_INV_SIN}};
#endif
inline constexpr NearFieldRays kHostRays = {{VTIM_NEAR_FIELD_RAY_COS}, {VTIM_NEAR_FIELD_RAY_SIN},
                                            {VTIM_NEAR_FIELD_RAY_INV_COS}, {VTIM_NEAR_FIELD_RAY_INV_SIN}};
}  // namespace detail
#undef VTIM_NEAR_FIELD_RAY_COS
#undef VTIM_NEAR_FIELD_RAY_SIN
#undef VTIM_NEAR_FIELD_RAY_INV_COS
#undef VTIM_NEAR_FIELD_RAY_INV_SIN

VTIM_HOSTDEV VTIM_INLINE const NearFieldRays& NearFieldRayTable() {
#if defined(__CUDA_ARCH__)
  return detail::kDeviceRays;
#else
  return detail::kHostRays;
#endif
}

// Narrows [t1, t2] to where the ray coordinate t * dir lies in [lo, hi] (inv_dir =
// 1 / dir; no direction of the table is near zero).
VTIM_HOSTDEV VTIM_INLINE void ClipToSlab(float lo, float hi, float inv_dir, float* t1, float* t2) {
  const float u = lo * inv_dir, w = hi * inv_dir;
  *t1 = fmaxf(*t1, fminf(u, w));
  *t2 = fminf(*t2, fmaxf(u, w));
}
VTIM_HOSTDEV VTIM_INLINE float FrohlichSquareStress(float v, float q, float side, float dx, float dy, float z) {
  // The square in coordinates centred on the point.
  const float ax = -0.5f * side - dx, bx = 0.5f * side - dx, ay = -0.5f * side - dy, by = 0.5f * side - dy;
  const float z2 = z * z, half_v = 0.5f * v;
  float sum = 0;
  const NearFieldRays& rays = NearFieldRayTable();
  for (int k = 0; k < kNearFieldRays; ++k) {
    // Slab intersection of the ray t (cos, sin), t >= 0, with the square.
    float t1 = 0.0f, t2 = INFINITY;
    ClipToSlab(ax, bx, rays.inv_cos[k], &t1, &t2);
    ClipToSlab(ay, by, rays.inv_sin[k], &t1, &t2);
    if (t2 <= t1) continue;
    // From inside the square the ray starts at t1 = 0, where the term is exactly 1.
    const float from = t1 > 0.0f ? expf(half_v * logf(z2 / (t1 * t1 + z2))) : 1.0f;
    sum += from - expf(half_v * logf(z2 / (t2 * t2 + z2)));
  }
  return q * sum * (1.0f / kNearFieldRays);
}

// Vertical stress at a point (dx, dy) from the load (horizontal offset of the point
// from the load) at depth z with concentration factor v for the normal part and vt for
// the tangential part (TangentialConcentrationFactor): normal plus tangential part, the
// near field integrated over the contact square.
//
// Beyond twice the square's side the load is a point load corrected to the square's
// mean of the kernel, K + (A / 24) lap K (the horizontal Laplacian; the next term is of
// order (A / R^2)^2): the centre value alone made a grid of area loads dip by up to
// 5 % at depths of 1.2 to 1.8 sides, where neighbours switch to point loads.
//
// Whether a pair is near (the square) or far (the corrected point load) is
// NearFieldPair's answer, computed the same way everywhere (no fused products), so
// that a caller may tell beforehand which pairs LoadStress integrates.
VTIM_HOSTDEV VTIM_INLINE bool NearFieldPair(float area, float dx, float dy, float z) {
  const float side = sqrtf(area);
  const float d2 = AddRn(MulRn(dx, dx), MulRn(dy, dy));
  return !(AddRn(d2, MulRn(z, z)) >= MulRn(4.0f, MulRn(side, side)));
}

VTIM_HOSTDEV VTIM_INLINE float LoadStress(const SurfaceLoad& L, float v, float vt, float dx, float dy, float z) {
  const float side = sqrtf(L.area);
  const float d2 = dx * dx + dy * dy;
  if (!NearFieldPair(L.area, dx, dy, z)) {
    // Eqs. 5 and 12 share (z/R)^v / R^2: one logarithm and one exponential per pair.
    float inv_R2;
    const float p = PowerRatio(v, d2, z, &inv_R2) * inv_R2 * (1.0f / (2.0f * kPi));
    // The horizontal Laplacian of z^v R^-(v+2) is (4 a / R^2)((a + 1) r^2 / R^2 - 1) times
    // it, a = (v + 2) / 2; that of x z^(v-1) R^-(v+2) is (4 a / R^2)((a + 1) r^2 / R^2 - 2).
    // So the normal factor is 1 + c and the tangential one (same v) 1 + c - k.
    const float a = 0.5f * v + 1.0f, k = a * L.area * inv_R2 * (1.0f / 6.0f);
    const float c = k * ((a + 1.0f) * d2 * inv_R2 - 1.0f);
    const float normal = v * p * L.fz * (1.0f + c);
    if (L.fx == 0.0f && L.fy == 0.0f) return normal;
    const float moment = (L.fx * dx + L.fy * dy) / z;
    if (vt == v) return normal + v * (v - 2.0f) * p * moment * (1.0f + c - k);
    // The paper's form (vt = 3): its own power and correction.
    const float at = 0.5f * vt + 1.0f, kt = at * L.area * inv_R2 * (1.0f / 6.0f);
    const float pt = PowerRatio(vt, d2, z, &inv_R2) * inv_R2 * (1.0f / (2.0f * kPi));
    return normal + vt * (vt - 2.0f) * pt * moment * (1.0f + kt * ((at + 1.0f) * d2 * inv_R2 - 2.0f));
  }
  float sum = FrohlichSquareStress(v, L.fz / L.area, side, dx, dy, z);
  if (L.fx == 0.0f && L.fy == 0.0f) return sum;
  // The tangential part: m x m point loads over the square (its kernel has no
  // closed-form radial integral for general v).
  int m = int(ceilf(2.0f * side / z));
  m = m < 2 ? 2 : (m > kMaxNearFieldSplit ? kMaxNearFieldSplit : m);
  const float h = side / float(m), w = 1.0f / float(m * m);
  for (int b = 0; b < m; ++b) {
    const float sy = dy - (-0.5f * side + (b + 0.5f) * h);
    for (int a = 0; a < m; ++a) {
      const float sx = dx - (-0.5f * side + (a + 0.5f) * h);
      sum += CerrutiStress(vt, L.fx * w, L.fy * w, sx, sy, z);
    }
  }
  return sum;
}

// The project's form: the tangential part with the node's own v.
VTIM_HOSTDEV VTIM_INLINE float LoadStress(const SurfaceLoad& L, float v, float dx, float dy, float z) {
  return LoadStress(L, v, v, dx, dy, z);
}

}  // namespace vtim
