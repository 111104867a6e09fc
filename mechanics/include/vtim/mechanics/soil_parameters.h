// SoilParameters: the model's constants for one soil (one USCS class, or a custom
// set), SI units. Plain data, host and device; the defaults per class come from
// DefaultSoilParameters() and are documented, with their sources, in docs/MODEL.md.
// The store keeps one row per class and terrain (table soil_class) so that a site can
// be calibrated without rebuilding.
#pragma once

#include <string>

#include "vtim/base/status.h"
#include "vtim/tile/uscs.h"

namespace vtim {

enum class ConcentrationMode : int32_t {
  kFixed = 0,        // concentration_factor is used as given
  kFromDensity = 1,  // Eq. 4: 6 at min_dry_density down to 4 at max_dry_density
};

// The vertical stress of a tangential surface load (Eq. 12) for a concentration factor v.
enum class CerrutiForm : int32_t {
  // The project's generalisation: v (v - 2) H x z^(v-1) / (2 pi R^(v+2)). It keeps
  // moment equilibrium (the plane's integral of sigma_z x is H z) for every v; for v = 3
  // it is Eq. 12. For v of 4 to 6 it is 1.9 to 2.8 times the paper's one depth
  // ahead of a load (x = z), and its peak, nearer the load, 2.4 to 6.2 times the paper's.
  kMomentEquilibrium = 0,
  // Eq. 12 as the paper prints it, 3 H x z^2 / (2 pi R^5), whatever v (the normal part
  // still uses v). It carries the same moment, H z, spread wider.
  kPaper = 1,
};

struct SoilParameters {
  // Dry bulk density bounds, kg/m^3. Eq. 4 and the clamp of every density.
  double min_dry_density = 1200;
  double max_dry_density = 1800;
  // Virgin compression curve, Eq. 7: rho = rho_k + S_T (S_I - S_k) + C log10(sigma / sigma_k).
  double vcc_density = 1400;          // rho_k, kg/m^3, density on the VCC at vcc_stress
  double vcc_stress = 100e3;          // sigma_k, Pa
  double compression_index = 250;     // C, kg/m^3 per decade of stress
  double saturation_slope = 100;      // S_T, kg/m^3 per unit of saturation (0..1)
  double reference_saturation = 0.5;  // S_k, degree of saturation where rho_k was measured
  double saturation = 0.5;            // S_I, present degree of saturation
  // Below the preconsolidation stress: a line of slight slope through the peak.
  double recompression_index = 25;    // kg/m^3 per decade of stress
  double rebound_constant = 10;       // R_c, kg/m^3
  double compression_time = 1.0;      // tau_c, s
  double rebound_time = 0.2;          // tau_r, s
  ConcentrationMode concentration_mode = ConcentrationMode::kFromDensity;
  double concentration_factor = 5;    // v when concentration_mode is kFixed
  // The tangential load's stress (Eq. 12): the project's moment-keeping form for the
  // node's v (default), or the paper's v = 3 form. The store's soil_class.cerruti_form
  // (schema version 6). Costs nothing either way.
  CerrutiForm cerruti_form = CerrutiForm::kMomentEquilibrium;
  // Shear (Eq. 13) and bulldozing (Eq. 14).
  double cohesion = 1.0e3;            // c, Pa
  double friction_angle = 0.50;       // phi, rad
  double shear_modulus = 0.025;       // K, m (shear deformation modulus)
  double bulldozing_modulus = 0.025;  // k, m (bulldozing deformation modulus)
  double unit_weight = 15.0e3;        // gamma, N/m^3

  // Checks every field is finite and in its physical range; names the first that is not.
  Status Validate() const;
};

// The documented defaults for a class (kCustom and kNone give the sandy-loam-like
// generic set). Every class in Uscs has a row.
SoilParameters DefaultSoilParameters(Uscs code);

}  // namespace vtim
