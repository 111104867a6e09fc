// The presets, their checks and the static suspension forces. The presets' numbers
// are plausible assumptions for each class of vehicle, not measured vehicles; each
// line says where it comes from.
#include "vehicle.h"

#include <cmath>

namespace vtim::drive {
namespace {

// The server's presets (docs/API.md, "TireSpec and presets").
struct PresetTire {
  const char* name;
  double radius;  // m
  int rings, elements;
  double radial_stiffness, interradial_stiffness, radial_damping;  // N/m, N/m, N s/m per element
};
constexpr PresetTire kPresetTires[] = {
    {"paper", 0.4572, 60, 180, 400.0, 100.0, 2.0},
    {"passenger-car", 0.316, 20, 120, 1103.76, 275.94, 1.0},
};

const PresetTire* FindPreset(const std::string& name) {
  for (const PresetTire& p : kPresetTires) {
    if (name == p.name || (name.empty() && std::string(p.name) == "paper")) return &p;
  }
  return nullptr;
}

// Wheels in left-right pairs at the given axle x positions, `track` apart.
void AddAxles(VehicleSpec* v, std::initializer_list<double> axle_x, double track, double z, int steered_axles) {
  int axle = 0;
  for (double x : axle_x) {
    for (int side = 0; side < 2; ++side) {
      WheelSpec w;
      w.name = "axle " + std::to_string(axle + 1) + (side == 0 ? " left" : " right");
      w.position = {x, side == 0 ? 0.5 * track : -0.5 * track, z};
      w.steered = axle < steered_axles;
      w.driven = true;
      v->wheels.push_back(w);
    }
    ++axle;
  }
}

}  // namespace

double TireChoice::Radius() const {
  if (radius > 0) return radius;
  const PresetTire* p = FindPreset(preset);
  return p ? p->radius : 0;
}

TireChoice TireChoice::WithGrid(int new_rings, int new_elements) const {
  TireChoice t = *this;
  const PresetTire* p = FindPreset(preset);
  if (!p || new_rings <= 0 || new_elements <= 0) return t;
  const double old_count = double(rings > 0 ? rings : p->rings) * double(elements > 0 ? elements : p->elements);
  const double ratio = old_count / (double(new_rings) * double(new_elements));
  t.rings = new_rings;
  t.elements = new_elements;
  t.radial_stiffness = ratio * (radial_stiffness > 0 ? radial_stiffness : p->radial_stiffness);
  t.interradial_stiffness = ratio * (interradial_stiffness > 0 ? interradial_stiffness : p->interradial_stiffness);
  t.radial_damping = ratio * (radial_damping > 0 ? radial_damping : p->radial_damping);
  t.tread_tangential_stiffness *= ratio;
  t.tread_lateral_stiffness *= ratio;
  return t;
}

Status TireChoice::Validate() const {
  if (!FindPreset(preset)) return Status::InvalidArgument("tire.preset '" + preset + "' is not \"paper\" or \"passenger-car\"");
  for (auto [v, name] : {std::pair{radius, "radius"}, {width, "width"}, {radial_stiffness, "radial_stiffness"},
                         {interradial_stiffness, "interradial_stiffness"}, {radial_damping, "radial_damping"},
                         {tread_tangential_stiffness, "tread_tangential_stiffness"},
                         {tread_lateral_stiffness, "tread_lateral_stiffness"}}) {
    if (!(std::isfinite(v) && v >= 0)) return Status::InvalidArgument(std::string("tire.") + name + " must be >= 0 (0: the preset's)");
  }
  if (rings < 0 || elements < 0) return Status::InvalidArgument("tire.rings and tire.elements must be >= 0 (0: the preset's)");
  const double r = Radius();
  if (!(r > 0.05 && r <= 3.0)) return Status::InvalidArgument("tire.radius must be in (0.05, 3] m");
  return Status::Ok();
}

double VehicleSpec::RearAxleX() const {
  double sum = 0;
  int n = 0;
  for (const WheelSpec& w : wheels) {
    if (!w.steered) {
      sum += w.position.x;
      ++n;
    }
  }
  return n > 0 ? sum / n : 0;
}

double VehicleSpec::Wheelbase() const {
  double sum = 0;
  int n = 0;
  for (const WheelSpec& w : wheels) {
    if (w.steered) {
      sum += w.position.x;
      ++n;
    }
  }
  return n > 0 ? sum / n - RearAxleX() : 0;
}

double VehicleSpec::MinTurningRadius() const { return Wheelbase() / std::tan(max_steer_deg * kPi / 180.0); }

Status VehicleSpec::Validate() const {
  auto in = [](double v, double lo, double hi) { return std::isfinite(v) && v > lo && v <= hi; };
  if (!in(mass, 0, 2e5)) return Status::InvalidArgument("mass must be in (0, 200000] kg");
  if (!in(inertia.x, 0, 1e8) || !in(inertia.y, 0, 1e8) || !in(inertia.z, 0, 1e8)) {
    return Status::InvalidArgument("inertia: each of roll, pitch, yaw must be in (0, 1e8] kg m^2");
  }
  if (wheels.size() < 3 || wheels.size() > 64) return Status::InvalidArgument("wheels: 3 to 64 wheels (the server's limit is 64)");
  int steered = 0, driven = 0;
  for (size_t i = 0; i < wheels.size(); ++i) {
    const Vec3 p = wheels[i].position;
    if (!(std::isfinite(p.x) && std::isfinite(p.y) && std::isfinite(p.z)) || std::fabs(p.x) > 50 ||
        std::fabs(p.y) > 50 || std::fabs(p.z) > 50) {
      return Status::InvalidArgument("wheels[" + std::to_string(i) + "].position must be finite, within 50 m of the CG");
    }
    steered += wheels[i].steered;
    driven += wheels[i].driven;
  }
  if (steered == 0 || steered == int(wheels.size())) {
    return Status::InvalidArgument("wheels: at least one steered and one unsteered wheel (pure pursuit steers about the unsteered axles)");
  }
  if (driven == 0) return Status::InvalidArgument("wheels: at least one driven wheel");
  if (!(Wheelbase() > 0.1)) return Status::InvalidArgument("wheels: the steered wheels must lie at least 0.1 m ahead of the unsteered ones");
  if (!in(wheel_mass, 0, 1e4)) return Status::InvalidArgument("wheel_mass must be in (0, 10000] kg");
  if (!(sprung_mass() > 0)) return Status::InvalidArgument("wheel_mass: the wheels weigh as much as the vehicle (mass)");
  if (!in(wheel_inertia, 0, 1e4)) return Status::InvalidArgument("wheel_inertia must be in (0, 10000] kg m^2");
  if (!in(suspension_stiffness, 0, 1e8)) return Status::InvalidArgument("suspension.stiffness must be in (0, 1e8] N/m");
  if (!(std::isfinite(suspension_damping) && suspension_damping >= 0 && suspension_damping <= 1e7)) {
    return Status::InvalidArgument("suspension.damping must be in [0, 1e7] N s/m");
  }
  if (!in(suspension_travel, 0, 2)) return Status::InvalidArgument("suspension.travel must be in (0, 2] m");
  if (!(std::isfinite(bump_stiffness) && bump_stiffness >= 0 && bump_stiffness <= 1e9)) {
    return Status::InvalidArgument("suspension.bump_stiffness must be in [0, 1e9] N/m");
  }
  if (!in(torque_limit, 0, 1e6)) return Status::InvalidArgument("torque_limit must be in (0, 1e6] N m");
  if (!in(max_steer_deg, 0, 60)) return Status::InvalidArgument("steering.max_angle_deg must be in (0, 60] deg");
  if (!in(steer_rate_deg_s, 0, 1000)) return Status::InvalidArgument("steering.rate_deg_s must be in (0, 1000] deg/s");
  if (!in(max_acceleration, 0, 20)) return Status::InvalidArgument("max_acceleration must be in (0, 20] m/s^2");
  Status t = tire.Validate();
  if (!t.ok()) return t;
  // The sprung weight must rest on the wheels: the CG inside their support.
  const std::vector<double> f = StaticSuspensionForces(*this);
  if (f.empty()) return Status::InvalidArgument("wheels: the wheels lie on one line; they cannot carry the chassis");
  for (size_t i = 0; i < f.size(); ++i) {
    if (!(f[i] > 0)) {
      return Status::InvalidArgument("wheels[" + std::to_string(i) +
                                     "]: carries no weight at rest; the CG (the origin) must lie inside the wheels");
    }
  }
  return Status::Ok();
}

std::vector<double> StaticSuspensionForces(const VehicleSpec& spec) {
  // F = A^T (A A^T)^-1 b with A's rows (1, x_i, y_i) and b = (m_s g, 0, 0).
  double s[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
  for (const WheelSpec& w : spec.wheels) {
    const double a[3] = {1, w.position.x, w.position.y};
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) s[r][c] += a[r] * a[c];
    }
  }
  const double det = s[0][0] * (s[1][1] * s[2][2] - s[1][2] * s[2][1]) - s[0][1] * (s[1][0] * s[2][2] - s[1][2] * s[2][0]) +
                     s[0][2] * (s[1][0] * s[2][1] - s[1][1] * s[2][0]);
  if (!(std::fabs(det) > 1e-9)) return {};
  // The first column of the inverse (b has only its first entry).
  const double weight = spec.sprung_mass() * kGravity;
  const double l0 = (s[1][1] * s[2][2] - s[1][2] * s[2][1]) / det * weight;
  const double l1 = -(s[1][0] * s[2][2] - s[1][2] * s[2][0]) / det * weight;
  const double l2 = (s[1][0] * s[2][1] - s[1][1] * s[2][0]) / det * weight;
  std::vector<double> f;
  for (const WheelSpec& w : spec.wheels) f.push_back(l0 + l1 * w.position.x + l2 * w.position.y);
  return f;
}

VehicleSpec CarPreset() {
  VehicleSpec v;
  v.name = "car";
  v.mass = 1500;              // a mid-size passenger car with driver
  v.inertia = {500, 2200, 2500};  // typical sedan values about its CG
  v.tire.preset = "passenger-car";  // 205/55 R16, about 4 kN at 2 cm
  // 2.7 m wheelbase, 60 % of the weight on the front axle (CG 1.08 m behind it),
  // 1.55 m track; the CG 0.55 m above the ground, the wheel centre at static load
  // about 0.296 m (R minus 2 cm of deflection), so 0.254 m below the CG.
  AddAxles(&v, {1.08, -1.62}, 1.55, -0.254, 1);
  v.wheel_mass = 40;           // wheel, tire, brake and half the suspension links
  v.wheel_inertia = 1.2;       // wheel and tire (about 0.9) with a share of the driveline
  v.suspension_stiffness = 30e3;  // about 1.5 Hz ride over a 335 kg corner
  v.suspension_damping = 3e3;     // about 0.45 of critical for that corner
  v.suspension_travel = 0.10;
  v.bump_stiffness = 300e3;
  v.torque_limit = 600;        // per wheel, all four driven: about 0.5 g of traction
  v.max_steer_deg = 35;
  v.steer_rate_deg_s = 60;
  v.max_acceleration = 2.0;
  return v;
}

VehicleSpec TruckPreset() {
  VehicleSpec v;
  v.name = "truck";
  v.mass = 6000;                     // a light three-axle (6x6) truck, loaded
  v.inertia = {3500, 20000, 21000};  // box estimates for about 6.5 x 2.3 x 1.5 m
  // A light-truck tire, 255/85 R16 (R = 0.42 m, 0.255 m wide), on the passenger-car
  // grid; 1350 N/m per element gives about 10 kN at 3.5 cm on flat ground (docs/MODEL.md).
  v.tire.preset = "passenger-car";
  v.tire.radius = 0.42;
  v.tire.width = 0.255;
  v.tire.radial_stiffness = 1350;
  v.tire.interradial_stiffness = 337.5;
  // Front axle 2.3 m ahead of the CG, a tandem 1.0 and 2.3 m behind; 1.9 m track; the
  // CG 0.95 m above the ground, the wheel centre at about 0.385 m.
  AddAxles(&v, {2.3, -1.0, -2.3}, 1.9, -0.565, 1);
  v.wheel_mass = 110;
  v.wheel_inertia = 5.0;              // a 33 in tire and rim, about 60 kg at 0.3 m, with driveline
  v.suspension_stiffness = 80e3;      // about 1.5 Hz over a 890 kg corner
  v.suspension_damping = 8e3;         // about 0.47 of critical
  v.suspension_travel = 0.12;
  v.bump_stiffness = 800e3;
  v.torque_limit = 2500;
  v.max_steer_deg = 35;
  v.steer_rate_deg_s = 45;
  v.max_acceleration = 1.5;
  return v;
}

VehicleSpec EightByEightPreset() {
  VehicleSpec v;
  v.name = "8x8";
  v.mass = 17000;                     // the Stryker's combat weight is about 16.5 to 18 t
  v.inertia = {14000, 65000, 70000};  // box estimates for the hull, 6.95 x 2.72 x 2 m, 15 t sprung
  v.tire.preset = "paper";            // the paper's 36 x 12 in tire: about 20 kN at 5 cm
  // Four axles 1.25, 2.0 and 1.25 m apart (an assumption of the Stryker's layout), CG
  // midway; 2.2 m track; CG 1.2 m above the ground, wheel centre at about 0.407 m.
  AddAxles(&v, {2.25, 1.0, -1.0, -2.25}, 2.2, -0.793, 2);
  v.wheel_mass = 250;                 // wheel, tire, hub reduction and links
  v.wheel_inertia = 16;               // a 120 kg 36 in tire and rim at about 0.35 m, with driveline
  v.suspension_stiffness = 200e3;     // about 1.6 Hz over a 1875 kg corner
  v.suspension_damping = 20e3;        // about 0.5 of critical
  v.suspension_travel = 0.15;
  v.bump_stiffness = 2e6;
  v.torque_limit = 4000;              // 260 kW over 8 wheels: about 0.45 g of traction
  v.max_steer_deg = 30;
  v.steer_rate_deg_s = 30;
  v.max_acceleration = 1.0;
  return v;
}

}  // namespace vtim::drive
