// The seed paper's two numerical experiments, rebuilt with stated assumptions (the
// paper does not publish its input histories). vtim-lab prints the assumptions and
// the tables; the tests check the paper's trends with the same code.
#pragma once

#include <string>
#include <vector>

#include "vtim/mechanics/soil_parameters.h"

namespace vtim::lab {

// The soil of both experiments: CL with the seed's sigma_k = 20.356 psi and initial
// density 0.04515911 lb/in^3 = 1250 kg/m^3. Assumptions: C = 200 kg/m^3 per decade,
// rho_k such that the fresh soil lies on its virgin curve from 10 kPa up (loose
// soil), and tau_c = 3 s (with it the peak power of Table 1 varies by a few percent
// across speeds, as in the paper).
SoilParameters PaperClay();
constexpr double kPaperInitialDensity = 1250.0;  // kg/m^3

// --- Table 1: one soil element under the wheels of a passing Stryker ----------------
struct StrykerOptions {
  double speed = 1.5;                                   // m/s
  double vehicle_mass = 16500.0;                        // kg (8 wheels)
  double front_share = 0.6;                             // of the weight on the two front axles
  std::vector<double> axles = {0.0, 1.22, 3.16, 4.38};  // m behind the first axle (one side)
  double WheelLoad(size_t axle) const {                 // N on one wheel of this axle
    const double w = vehicle_mass * 9.81 / 2.0;         // one side
    return (axle < 2 ? front_share : 1.0 - front_share) * w / 2.0;
  }
  double depth = 0.25;                                  // m, element below the surface
  double thickness = 0.0254;                            // m, element height H (1 in)
  double area = 0.0508 * 0.0508;                        // m^2, element cross-section (2 in square)
  double dt = 1e-3;                                     // s
  double lead = 1.5;                                    // m between the first axle and the element at t = 0
  double trail = 3.0;                                   // m the last axle travels past it
  SoilParameters soil = PaperClay();
};

struct StrykerSample {
  double t, sigma, density, displacement, energy, power;
};

struct StrykerResult {
  double displacement = 0;  // m, the element's final compression
  double energy = 0;        // J
  double peak_power = 0;    // W
  std::vector<double> energy_per_load;  // J, by the axle that loaded the element most at the time
  std::vector<StrykerSample> history;   // every step
};

StrykerResult RunStrykerPasses(const StrykerOptions& options);
std::string StrykerAssumptions(const StrykerOptions& options);

// --- Table 2: a wheel pushed down onto the terrain in steps ------------------------
struct PushDownOptions {
  double radius = 0.4572;         // m (36 in tire)
  double width = 0.3048;          // m (12 in)
  double element = 0.01016;       // m between tire elements around and across (0.4 in)
  // Radial stiffness per unit of tread area, N/m per m^2: an element of side a has
  // k = stiffness_per_area a^2 (k of Eq. 2; q = c = 0). 700 N/m for a 0.4 in element.
  double stiffness_per_area = 700.0 / (0.01016 * 0.01016);
  int steps = 6;                  // pushes 0..5
  double displacement = 0.0254;   // m, the wheel centre's final push below the surface (1 in)
  double hold = 0.5;              // s each push is held
  double dt = 0.05;               // s per soil step
  double grid = 0.01016;          // m between soil columns
  int layers = 24;                // of `layer` m each
  double layer = 0.0254;          // m (24 layers of 1 in: 0.61 m)
  double half_extent = 0.25;      // m, the soil region is +-half_extent around the wheel
  SoilParameters soil = PaperClay();  // with v = 3 fixed (the seed's Frohlich parameter)
  int threads = 0;
};

struct PushDownStep {
  double tire_force = 0;    // N, the largest total tire force during the push
  double max_stress = 0;    // Pa, the largest node stress during the push
  double max_energy = 0;    // J, the largest node energy after the push
  double max_deformation = 0;  // m, the deepest column after the push
};

struct PushDownResult {
  std::vector<PushDownStep> steps;
  int nx = 0, ny = 0;
  double spacing = 0, origin = 0;    // column (i, j) at (origin + i spacing, origin + j spacing), wheel at 0
  std::vector<float> deformation;    // m, per column, positive down
  std::vector<float> energy;         // J, per column
  double contact_half_length = 0;    // m, of the final contact patch along x
  double contact_half_width = 0;     // m, across (y)
  // Area where the final contact pressure exceeds the fresh soil's preconsolidation
  // stress (what applying the tire forces straight to each column would deform), and
  // the area that did deform (> 10 um), m^2.
  double direct_area = 0;
  double rut_area = 0;
};

PushDownResult RunWheelPushDown(const PushDownOptions& options);
std::string PushDownAssumptions(const PushDownOptions& options);

}  // namespace vtim::lab
