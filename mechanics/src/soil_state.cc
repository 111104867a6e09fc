#include "vtim/mechanics/soil_state.h"

#include <algorithm>
#include <cmath>

#include "vtim/mechanics/shear.h"

namespace vtim {

SoilConstants MakeSoilConstants(const SoilParameters& p) {
  SoilConstants s;
  s.min_density = float(p.min_dry_density);
  s.max_density = float(p.max_dry_density);
  s.vcc_offset = float(p.vcc_density + p.saturation_slope * (p.saturation - p.reference_saturation));
  s.log10_vcc_stress = float(std::log10(p.vcc_stress));
  s.compression_index = float(p.compression_index);
  s.recompression_index = float(p.recompression_index);
  s.rebound_constant = float(p.rebound_constant);
  s.inv_compression_time = float(1.0 / p.compression_time);
  s.inv_rebound_time = float(1.0 / p.rebound_time);
  s.concentration_mode = int32_t(p.concentration_mode);
  s.concentration_factor = float(p.concentration_factor);
  s.cerruti_form = int32_t(p.cerruti_form);
  s.cohesion = float(p.cohesion);
  s.tan_friction = float(std::tan(p.friction_angle));
  s.shear_modulus = float(p.shear_modulus);
  s.bulldozing_modulus = float(p.bulldozing_modulus);
  s.unit_weight = float(p.unit_weight);
  s.n_phi = PassiveCoefficient(float(p.friction_angle));
  return s;
}

float InitialDensity(const SoilParameters& p, float rci) {
  const double sigma_p = InitialPreconsolidation(rci);
  const double rho = p.vcc_density + p.saturation_slope * (p.saturation - p.reference_saturation) +
                     p.compression_index * std::log10(sigma_p / p.vcc_stress);
  return float(std::clamp(rho, p.min_dry_density, p.max_dry_density));
}

double InitialPreconsolidation(float rci) {
  constexpr double kPsi = 6894.757;
  constexpr double kConeToPreconsolidation = 5.0;  // cone resistance / preconsolidation stress
  constexpr double kUnknown = 20e3;                // Pa: a loose soil, where RCI is not known
  if (!(rci > 0)) return kUnknown;
  return std::clamp(double(rci) * kPsi / kConeToPreconsolidation, 5e3, 1e6);
}

}  // namespace vtim
