// Horizontal soil response: Janosi-Hanamoto shear (Eq. 13) and bulldozing by passive
// earth pressure (Eqs. 14-15). Host and device.
#pragma once

#include <cmath>

#include "vtim/base/hostdev.h"

namespace vtim {

// Eq. 13: tau = (c + sigma tan(phi)) (1 - e^(-j / K)), Pa; j >= 0 the shear
// displacement of the contact since it began, m.
VTIM_HOSTDEV VTIM_INLINE float JanosiShearStress(float cohesion, float tan_phi, float sigma, float j, float K) {
  const float tau_max = cohesion + fmaxf(sigma, 0.0f) * tan_phi;
  return tau_max * (1.0f - expf(-fabsf(j) / K));
}

// Eq. 15: N_phi = tan^2(45 deg + phi / 2).
VTIM_HOSTDEV VTIM_INLINE float PassiveCoefficient(float phi) {
  const float t = tanf(0.25f * 3.14159265358979f + 0.5f * phi);
  return t * t;
}

// Eq. 14 with the displacement factor: F = b (gamma Z^2 N_phi / 2 + 2 c Z sqrt(N_phi))
// (1 - e^(-j / k)), N, for a contact of width b (m) sunk Z (m) pushed sideways j (m).
VTIM_HOSTDEV VTIM_INLINE float BulldozingForce(float b, float Z, float unit_weight, float cohesion, float n_phi,
                                               float j, float k) {
  if (!(Z > 0.0f)) return 0.0f;
  const float at_failure = b * (0.5f * unit_weight * Z * Z * n_phi + 2.0f * cohesion * Z * sqrtf(n_phi));
  return at_failure * (1.0f - expf(-fabsf(j) / k));
}

// Surface width of the soil wedge a rut wall of depth Z pushes out: the failure
// plane leaves the rut bottom at 45 deg - phi / 2 to the horizontal (the paper's
// passive state), so it reaches the surface Z / tan(45 deg - phi / 2) away.
VTIM_HOSTDEV VTIM_INLINE float BermWidth(float Z, float phi) {
  return Z / tanf(0.25f * 3.14159265358979f - 0.5f * phi);
}

}  // namespace vtim
