#include "vtim/mechanics/soil_parameters.h"

#include <cmath>

namespace vtim {
namespace {

constexpr double kDeg = 3.14159265358979323846 / 180.0;

// One row of the default table; docs/MODEL.md ("Soil parameter defaults") gives the
// source or the assumption behind each column.
struct Row {
  Uscs code;
  double rho_min, rho_max, rho_k, c_index, cohesion_kpa, phi_deg, k_shear;
};

constexpr Row kRows[] = {
    // code       rho_min rho_max rho_k  C     c[kPa] phi[deg] K[m]
    {Uscs::kGW, 1700, 2150, 1850, 100, 0.0, 38, 0.010},
    {Uscs::kGP, 1600, 2050, 1750, 110, 0.0, 36, 0.010},
    {Uscs::kGM, 1650, 2150, 1800, 130, 1.0, 34, 0.012},
    {Uscs::kGC, 1650, 2100, 1780, 150, 3.0, 31, 0.012},
    {Uscs::kSW, 1550, 2050, 1700, 140, 0.5, 33, 0.015},
    {Uscs::kSP, 1450, 1900, 1580, 150, 0.3, 31, 0.015},
    {Uscs::kSM, 1450, 2000, 1600, 180, 1.7, 29, 0.020},
    {Uscs::kSC, 1450, 1950, 1580, 200, 4.0, 26, 0.015},
    {Uscs::kML, 1250, 1800, 1420, 250, 3.0, 28, 0.020},
    {Uscs::kCL, 1250, 1850, 1400, 300, 8.0, 22, 0.010},
    {Uscs::kOL, 1000, 1500, 1150, 330, 5.0, 20, 0.020},
    {Uscs::kMH, 1000, 1500, 1150, 320, 6.0, 20, 0.015},
    {Uscs::kCH, 1050, 1650, 1250, 350, 15.0, 15, 0.008},
    {Uscs::kOH, 900, 1450, 1050, 380, 8.0, 15, 0.020},
    {Uscs::kPT, 300, 900, 450, 300, 5.0, 25, 0.040},
};

}  // namespace

SoilParameters DefaultSoilParameters(Uscs code) {
  SoilParameters p;  // the field defaults: a generic silty sand (kNone, kCustom)
  for (const Row& r : kRows) {
    if (r.code != code) continue;
    p.min_dry_density = r.rho_min;
    p.max_dry_density = r.rho_max;
    p.vcc_density = r.rho_k;
    p.compression_index = r.c_index;
    p.recompression_index = 0.1 * r.c_index;
    p.cohesion = r.cohesion_kpa * 1e3;
    p.friction_angle = r.phi_deg * kDeg;
    p.shear_modulus = r.k_shear;
    p.bulldozing_modulus = r.k_shear;
    p.unit_weight = 9.81 * r.rho_k * 1.1;  // moist unit weight: dry density and about 10 % water
    if (code == Uscs::kCL) p.vcc_stress = 140.35e3;  // the seed paper's sigma_k (20.356 psi)
  }
  return p;
}

Status SoilParameters::Validate() const {
  auto positive = [](double v) { return std::isfinite(v) && v > 0; };
  auto nonneg = [](double v) { return std::isfinite(v) && v >= 0; };
  if (!positive(min_dry_density)) return Status::InvalidArgument("min_dry_density must be > 0 kg/m^3");
  if (!(std::isfinite(max_dry_density) && max_dry_density > min_dry_density)) {
    return Status::InvalidArgument("max_dry_density must exceed min_dry_density");
  }
  if (!positive(vcc_density)) return Status::InvalidArgument("vcc_density must be > 0 kg/m^3");
  if (!positive(vcc_stress)) return Status::InvalidArgument("vcc_stress must be > 0 Pa");
  if (!positive(compression_index)) return Status::InvalidArgument("compression_index must be > 0");
  if (!std::isfinite(saturation_slope)) return Status::InvalidArgument("saturation_slope must be finite");
  if (!(reference_saturation >= 0 && reference_saturation <= 1)) {
    return Status::InvalidArgument("reference_saturation must be in [0, 1]");
  }
  if (!(saturation >= 0 && saturation <= 1)) return Status::InvalidArgument("saturation must be in [0, 1]");
  if (!(nonneg(recompression_index) && recompression_index < compression_index)) {
    return Status::InvalidArgument("recompression_index must be in [0, compression_index)");
  }
  if (!nonneg(rebound_constant)) return Status::InvalidArgument("rebound_constant must be >= 0 kg/m^3");
  if (!positive(compression_time)) return Status::InvalidArgument("compression_time must be > 0 s");
  if (!positive(rebound_time)) return Status::InvalidArgument("rebound_time must be > 0 s");
  if (concentration_mode != ConcentrationMode::kFixed && concentration_mode != ConcentrationMode::kFromDensity) {
    return Status::InvalidArgument("concentration_mode must be 0 (fixed) or 1 (from density)");
  }
  if (cerruti_form != CerrutiForm::kMomentEquilibrium && cerruti_form != CerrutiForm::kPaper) {
    return Status::InvalidArgument("cerruti_form must be 0 (moment equilibrium) or 1 (the paper's v = 3 form)");
  }
  if (!(concentration_factor >= 3 && concentration_factor <= 10)) {
    return Status::InvalidArgument("concentration_factor must be in [3, 10] (3: Boussinesq)");
  }
  if (!nonneg(cohesion)) return Status::InvalidArgument("cohesion must be >= 0 Pa");
  if (!(friction_angle >= 0 && friction_angle < 1.5707963)) {
    return Status::InvalidArgument("friction_angle must be in [0, pi/2) rad");
  }
  if (!positive(shear_modulus)) return Status::InvalidArgument("shear_modulus must be > 0 m");
  if (!positive(bulldozing_modulus)) return Status::InvalidArgument("bulldozing_modulus must be > 0 m");
  if (!positive(unit_weight)) return Status::InvalidArgument("unit_weight must be > 0 N/m^3");
  return Status::Ok();
}

}  // namespace vtim
