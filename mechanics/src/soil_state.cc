#include "vtim/mechanics/soil_state.h"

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
  s.cohesion = float(p.cohesion);
  s.tan_friction = float(std::tan(p.friction_angle));
  s.shear_modulus = float(p.shear_modulus);
  s.bulldozing_modulus = float(p.bulldozing_modulus);
  s.unit_weight = float(p.unit_weight);
  s.n_phi = PassiveCoefficient(float(p.friction_angle));
  return s;
}

float InitialDensity(const SoilParameters& p, float rci) {
  constexpr double kHalfRci = 150.0;  // RCI at which the soil is half way between its bounds
  constexpr double kLooseFraction = 0.3;  // where an unknown RCI puts it
  const double f = rci > 0 ? double(rci) / (double(rci) + kHalfRci) : kLooseFraction;
  return float(p.min_dry_density + (p.max_dry_density - p.min_dry_density) * f);
}

}  // namespace vtim
