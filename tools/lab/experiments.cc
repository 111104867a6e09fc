#include "experiments.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <sstream>

#include "vtim/mechanics/compaction.h"
#include "vtim/mechanics/soil_step.h"

namespace vtim::lab {

SoilParameters PaperClay() {
  SoilParameters p = DefaultSoilParameters(Uscs::kCL);
  p.vcc_stress = 20.356 * 6894.757;  // 140.35 kPa
  // The fresh soil at 1250 kg/m^3 is loose: on its virgin curve from 10 kPa up.
  p.compression_index = 200;
  p.vcc_density = kPaperInitialDensity + p.compression_index * std::log10(p.vcc_stress / 10e3);
  p.recompression_index = 20;
  p.compression_time = 3.0;
  return p;
}

StrykerResult RunStrykerPasses(const StrykerOptions& o) {
  const SoilConstants s = MakeSoilConstants(o.soil);
  SoilNode node = RestingNode(float(kPaperInitialDensity));
  StrykerResult r;
  r.energy_per_load.assign(o.axles.size(), 0.0);
  const double travel = o.lead + o.axles.back() + o.trail;
  const int steps = int(std::ceil(travel / o.speed / o.dt));
  double displacement = 0;
  for (int i = 0; i <= steps; ++i) {
    const double t = i * o.dt;
    const double front = -o.lead + o.speed * t;  // position of the first axle relative to the element
    double sigma = 0, strongest = -1;
    size_t by = 0;
    for (size_t a = 0; a < o.axles.size(); ++a) {
      const double x = front - o.axles[a];
      const double part = FrohlichStress(3.0f, float(o.WheelLoad(a)), float(x * x), float(o.depth));  // Boussinesq
      sigma += part;
      if (part > strongest) {
        strongest = part;
        by = a;
      }
    }
    const NodeStep step = UpdateSoilNode(s, float(o.thickness), float(o.area), float(sigma), float(o.dt), &node);
    displacement += step.compression;
    r.energy_per_load[by] += step.energy;
    r.peak_power = std::max(r.peak_power, double(node.power));
    r.history.push_back({t, sigma, node.density, displacement, node.energy, node.power});
  }
  r.displacement = displacement;
  r.energy = node.energy;
  return r;
}

std::string StrykerAssumptions(const StrykerOptions& o) {
  std::ostringstream m;
  m << "# Table 1 rebuilt: one soil element under the wheels of one side of a Stryker.\n"
    << "# Assumptions (the paper does not publish its load history):\n"
    << "#   " << o.vehicle_mass << " kg on 8 wheels, " << 100 * o.front_share << " % on the front two axles (wheel loads "
    << o.WheelLoad(0) << " and " << o.WheelLoad(3) << " N); axles at";
  for (double a : o.axles) m << " " << a;
  m << " m; element " << o.depth << " m deep, " << o.thickness << " m high, " << o.area << " m^2;\n"
    << "#   stress at the element from each wheel by Boussinesq (Eq. 3, v = 3) as the vehicle passes;\n"
    << "#   CL soil: rho0 = " << kPaperInitialDensity << " kg/m^3, sigma_k = " << o.soil.vcc_stress
    << " Pa, rho_k = " << o.soil.vcc_density << ", C = " << o.soil.compression_index
    << " kg/m^3/decade, recompression " << o.soil.recompression_index << ", R_c = " << o.soil.rebound_constant
    << " kg/m^3, tau_c = " << o.soil.compression_time << " s, tau_r = " << o.soil.rebound_time << " s;\n"
    << "#   dt = " << o.dt << " s.\n";
  return m.str();
}

PushDownResult RunWheelPushDown(const PushDownOptions& o) {
  SoilParameters soil = o.soil;
  soil.concentration_mode = ConcentrationMode::kFixed;
  soil.concentration_factor = 3.0;
  std::array<SoilConstants, kUscsCount> constants{};
  for (auto& c : constants) c = MakeSoilConstants(soil);

  PushDownResult r;
  r.spacing = o.grid;
  r.nx = r.ny = 2 * int(std::lround(o.half_extent / o.grid)) + 1;
  r.origin = -(r.nx / 2) * o.grid;
  const size_t columns = size_t(r.nx) * size_t(r.ny);
  std::vector<float> thickness(size_t(o.layers), float(o.layer));
  std::vector<SoilNode> nodes(columns * size_t(o.layers), RestingNode(float(kPaperInitialDensity)));
  std::vector<SoilColumn> cols(columns);
  std::vector<uint8_t> classes(columns, uint8_t(Uscs::kCL));
  SoilRegionView region{r.nx, r.ny, o.layers, float(o.grid), float(r.origin), float(r.origin), thickness.data(),
                        nodes.data(), cols.data(), classes.data(), constants.data()};

  // The tire's radial elements that can touch: a band of +-half the contact length
  // at the final push, across the whole width.
  const double reach = std::sqrt(2 * o.radius * o.displacement) * 1.3;
  const int along = int(std::ceil(reach / o.element)), across = int(std::floor(0.5 * o.width / o.element));
  struct Element { double x, y, drop; };  // drop: height of the element's end above the lowest point
  std::vector<Element> elements;
  for (int a = -along; a <= along; ++a) {
    const double theta = std::asin(std::clamp(a * o.element / o.radius, -1.0, 1.0));
    for (int b = -across; b <= across; ++b) {
      elements.push_back({o.radius * std::sin(theta), b * o.element, o.radius * (1 - std::cos(theta))});
    }
  }
  const auto surface = [&](double x, double y) {  // deformed height of the flat terrain at (x, y)
    const long i = std::lround((x - r.origin) / o.grid), j = std::lround((y - r.origin) / o.grid);
    if (i < 0 || j < 0 || i >= r.nx || j >= r.ny) return 0.0;
    return double(HeightChange(region, size_t(j) * size_t(r.nx) + size_t(i)));
  };

  SoilStepOptions step_options;
  step_options.threads = o.threads;
  step_options.keep_stress = true;
  SoilStepScratch scratch;
  std::vector<LoadResponse> per_load;
  StepTotals totals;
  const int sub_steps = std::max(1, int(std::lround(o.hold / o.dt)));
  const float preconsolidation = std::pow(10.0f, Log10Preconsolidation(constants[0], float(kPaperInitialDensity)));
  std::vector<SurfaceLoad> last_loads;
  for (int n = 0; n < o.steps; ++n) {
    const double push = (n + 1) * o.displacement / o.steps;  // the lowest tire point, below the undisturbed surface
    PushDownStep out;
    double half_length = 0, half_width = 0;
    for (int k = 0; k < sub_steps; ++k) {
      std::vector<SurfaceLoad> loads;
      double force = 0;
      half_length = half_width = 0;
      for (const Element& e : elements) {
        // Penetration of the element's end below the deformed surface; for a radial
        // element at angle theta, F = k (R - l) with l the distance to the contact
        // point, whose vertical part is k times the vertical penetration.
        const double tip = -push + e.drop;
        const double penetration = surface(e.x, e.y) - tip;
        if (penetration <= 0) continue;
        SurfaceLoad L;
        L.x = float(e.x);
        L.y = float(e.y);
        L.fz = float(o.stiffness_per_area * o.element * o.element * penetration);
        L.area = float(o.element * o.element);
        loads.push_back(L);
        force += L.fz;
        half_length = std::max(half_length, std::fabs(e.x) + 0.5 * o.element);
        half_width = std::max(half_width, std::fabs(e.y) + 0.5 * o.element);
      }
      out.tire_force = std::max(out.tire_force, force);
      StepSoilRegion(region, loads, float(o.dt), step_options, &scratch, &per_load, &totals);
      last_loads = loads;
      out.max_stress = std::max(out.max_stress, double(totals.max_stress));
    }
    for (const SoilNode& node : nodes) out.max_energy = std::max(out.max_energy, double(node.energy));
    for (size_t c = 0; c < columns; ++c) out.max_deformation = std::max(out.max_deformation, -double(HeightChange(region, c)));
    r.contact_half_length = half_length;
    r.contact_half_width = half_width;
    r.steps.push_back(out);
  }
  for (const SurfaceLoad& L : last_loads) {
    if (L.fz / L.area > preconsolidation) r.direct_area += L.area;
  }
  r.deformation.resize(columns);
  r.energy.assign(columns, 0.0f);
  for (size_t c = 0; c < columns; ++c) {
    r.deformation[c] = -HeightChange(region, c);
    for (int k = 0; k < o.layers; ++k) r.energy[c] += nodes[c * size_t(o.layers) + size_t(k)].energy;
    if (r.deformation[c] > 1e-5f) r.rut_area += o.grid * o.grid;
  }
  return r;
}

std::string PushDownAssumptions(const PushDownOptions& o) {
  std::ostringstream m;
  m << "# Table 2 rebuilt: a wheel pushed down onto the terrain in " << o.steps << " steps.\n"
    << "# Assumptions (the paper does not publish its history):\n"
    << "#   tire " << 2 * o.radius << " m x " << o.width << " m (36 in x 12 in) as radial springs only (Eq. 2 with\n"
    << "#   q = c = 0), k = " << o.stiffness_per_area * o.element * o.element << " N/m per element, elements every "
    << o.element << " m;\n"
    << "#   the wheel centre goes down " << o.displacement / o.steps << " m per step to " << o.displacement
    << " m below the surface; each push held " << o.hold << " s in soil steps of " << o.dt << " s;\n"
    << "#   element forces from the penetration of each element's end below the deformed surface, applied\n"
    << "#   as normal loads (Eq. 5, v = 3 fixed); soil columns every " << o.grid << " m, " << o.layers
    << " layers of " << o.layer << " m;\n"
    << "#   CL soil, rho0 = " << kPaperInitialDensity << " kg/m^3, sigma_k = " << o.soil.vcc_stress
    << " Pa, tau_c = " << o.soil.compression_time << " s.\n";
  return m.str();
}

}  // namespace vtim::lab
