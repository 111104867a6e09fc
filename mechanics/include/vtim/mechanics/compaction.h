// Visco-elasto-plastic compaction of one soil node (Eqs. 6-11 with the reading of
// docs/MODEL.md): the equilibrium density under the present stress (virgin
// compression curve with saturation shift above the preconsolidation stress, a
// recompression line of slight slope below it), first-order relaxation toward it
// integrated exactly over each step (so a constant load gives the same end state for
// any dt), the paper's rebound rule, and the energy of compression (Eqs. 9-10).
// Host and device; no allocation.
#pragma once

#include <cmath>

#include "vtim/base/hostdev.h"
#include "vtim/mechanics/soil_state.h"

namespace vtim {

// Eq. 7: rho = rho_k + S_T (S_I - S_k) + C log10(sigma / sigma_k). REQUIRES sigma > 0.
VTIM_HOSTDEV VTIM_INLINE float VirginDensity(const SoilConstants& s, float sigma) {
  return s.vcc_offset + s.compression_index * (log10f(sigma) - s.log10_vcc_stress);
}

// log10 of the preconsolidation stress of a node whose largest density was `peak`:
// the stress at which the virgin curve reaches that density.
VTIM_HOSTDEV VTIM_INLINE float Log10Preconsolidation(const SoilConstants& s, float peak) {
  return s.log10_vcc_stress + (peak - s.vcc_offset) / s.compression_index;
}

// The density the node tends to under `sigma`: on the virgin curve above the
// preconsolidation stress, on the recompression line through (sigma_p, peak) below
// it; -infinity without load.
VTIM_HOSTDEV VTIM_INLINE float EquilibriumDensity(const SoilConstants& s, float peak, float sigma) {
  if (!(sigma > 0.0f)) return -INFINITY;
  const float lsig = log10f(sigma), lsig_p = Log10Preconsolidation(s, peak);
  const float rho = lsig >= lsig_p ? VirginDensity(s, sigma) : peak - s.recompression_index * (lsig_p - lsig);
  return fminf(rho, s.max_density);
}

// What one step did to a node.
struct NodeStep {
  float compression = 0;  // m the layer got thinner (negative in rebound)
  float energy = 0;       // J added (Eq. 9; only in compression)
};

// a + b as the float sum and its rounding error (Knuth's TwoSum: additions only, so
// host and device agree whatever the compiler contracts).
VTIM_HOSTDEV VTIM_INLINE float TwoSum(float a, float b, float* error) {
  const float sum = a + b, bb = sum - a;
  *error = (a - (sum - bb)) + (b - bb);
  return sum;
}

// Advances one node by dt under vertical stress sigma (Pa; tension is clamped to 0).
// h0: the layer's initial thickness (m); area: the column's cross-section (m^2).
// The node's true density is density + density_residual: each step's change is added
// to the residual and the part float32 can hold at `density` moves into it, so a
// relaxation whose step is below half an ulp of the density (about 6e-5 kg/m^3) still
// reaches its equilibrium (it stalled 0.06 kg/m^3 short at tau_c / dt = 1000).
VTIM_HOSTDEV VTIM_INLINE NodeStep UpdateSoilNode(const SoilConstants& s, float h0, float area, float sigma, float dt,
                                                SoilNode* n) {
  sigma = fmaxf(sigma, 0.0f);
  const float rho = n->density, residual = n->density_residual;
  const float rho_eq = EquilibriumDensity(s, n->peak_density, sigma);
  // rho_eq - rho is exact where they are close (Sterbenz), so the comparison and the
  // gap below see the residual.
  const float gap = rho_eq - rho - residual;
  float change = 0;  // of the true density this step
  if (gap > 0.0f) {
    // Compression, Eq. 11 as relaxation: rho -> rho_eq + (rho - rho_eq) e^(-dt / tau_c).
    if (n->phase != kPhaseCompression) {
      n->phase = kPhaseCompression;
      n->phase_density = rho;
    }
    change = gap * -expm1f(-dt * s.inv_compression_time);
  } else {
    if (n->phase == kPhaseCompression) {
      // Compression ended: rebound by R_c, or by half the gain if it was under 2 R_c.
      const float gain = rho - n->phase_density;
      const float rebound = gain >= 2.0f * s.rebound_constant ? s.rebound_constant : 0.5f * gain;
      n->phase = kPhaseRebound;
      n->phase_density = rho - rebound;
    }
    if (n->phase == kPhaseRebound) {
      // Toward the target with the factor (1 - e^(-t / tau_r)), t from the end of
      // compression; no lower than the density the present stress holds.
      const float target = fmaxf(n->phase_density, rho_eq);
      change = (target - rho - residual) * -expm1f(-dt * s.inv_rebound_time);
    }
  }
  float next_residual;
  float next = TwoSum(rho, residual + change, &next_residual);
  if (next < s.min_density || next > s.max_density) {
    next = fminf(fmaxf(next, s.min_density), s.max_density);
    next_residual = 0.0f;
  }
  NodeStep out;
  // Eq. 8: thickness h0 rho0 / rho, so the layer thins by h0 rho0 (1/rho - 1/next),
  // computed from the change of the true density, (next - rho) + (residuals), which
  // no cancellation spoils.
  const float gained = (next - rho) + (next_residual - residual);
  out.compression = h0 * n->initial_density * gained / (rho * next);
  if (out.compression > 0.0f) out.energy = sigma * area * out.compression;  // Eq. 9
  n->density = next;
  n->density_residual = next_residual;
  n->peak_density = fmaxf(n->peak_density, next);
  n->energy += out.energy;
  n->power = dt > 0.0f ? out.energy / dt : 0.0f;  // Eq. 10
  return out;
}

}  // namespace vtim
