// The layered soil state: a column is a stack of layers (the terrain's profile); each
// layer is one SoilNode. Plain fixed-size structs, host and device, that move to the
// GPU in one copy. Millions of nodes live on the device, so a node is 32 bytes and a
// column 16.
//
// Derived, not stored: a layer's present thickness H = H0 rho0 / rho (Eq. 8, mass
// conservation), the column's compaction sinkage sum(H0 - H), and the depth of a node
// (the thicknesses above it plus half its own).
#pragma once

#include <cmath>
#include <cstdint>

#include "vtim/base/hostdev.h"
#include "vtim/mechanics/soil_parameters.h"
#include "vtim/tile/soil_layout.h"

namespace vtim {

// The per-class constants in the form the per-node code uses (float, precomputed).
struct SoilConstants {
  float min_density, max_density;
  float vcc_offset;           // rho_k + S_T (S_I - S_k), kg/m^3 (Eq. 7)
  float log10_vcc_stress;     // log10(sigma_k / Pa)
  float compression_index;    // C, kg/m^3 per decade
  float recompression_index;  // kg/m^3 per decade
  float rebound_constant;     // R_c, kg/m^3
  float inv_compression_time, inv_rebound_time;  // 1/s
  int32_t concentration_mode; // ConcentrationMode
  float concentration_factor;
  int32_t cerruti_form;       // CerrutiForm
  float cohesion;             // Pa
  float tan_friction;         // tan(phi)
  float shear_modulus;        // K, m
  float bulldozing_modulus;   // k, m
  float unit_weight;          // N/m^3
  float n_phi;                // tan^2(45 deg + phi / 2), Eq. 15
};

SoilConstants MakeSoilConstants(const SoilParameters& p);

// The first state of a column at a place of this class and Rating Cone Index, the
// same in every layer (docs/MODEL.md, "Initial state"). Assumption: the cone
// resistance (RCI, psi) is about five times the soil's preconsolidation stress, and
// the soil lies on its virgin curve there: rho0 = VCC(sigma_p), within the bounds.
// RCI 0 (unknown) is taken as a loose soil, sigma_p = 20 kPa.
double InitialPreconsolidation(float rci);  // Pa
float InitialDensity(const SoilParameters& p, float rci);

// A node at rest at density rho0.
VTIM_HOSTDEV VTIM_INLINE SoilNode RestingNode(float rho0) {
  SoilNode n;
  n.density = n.initial_density = n.peak_density = n.phase_density = rho0;
  return n;
}

// Present thickness of a layer of initial thickness h0 (Eq. 8).
VTIM_HOSTDEV VTIM_INLINE float LayerThickness(const SoilNode& n, float h0) {
  return h0 * n.initial_density / n.density;
}

// Compaction sinkage of a column of `layers` nodes, sum over its layers of H0 - H
// (Eq. 8), m: top down, as both backends sum it.
VTIM_HOSTDEV VTIM_INLINE float ColumnSinkage(const SoilNode* column, const float* h0, int layers) {
  float s = 0;
  for (int k = 0; k < layers; ++k) s += h0[k] - LayerThickness(column[k], h0[k]);
  return s;
}

}  // namespace vtim
