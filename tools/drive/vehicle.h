// A vehicle for vtim-drive: a rigid chassis (the sprung mass) on one spring-damper
// suspension per wheel, each wheel a point mass moving along the chassis's z axis
// with its own spin, and the tire the server simulates (a preset of docs/API.md with
// overrides). The presets `car`, `truck` and `8x8` and a JSON file (LoadVehicleFile)
// make one; docs/TOOLS.md lists the JSON fields.
// Thread safety: plain data and pure functions.
#pragma once

#include <string>
#include <vector>

#include "geometry.h"
#include "vtim/base/status.h"

namespace vtim::drive {

// The tire sent to the server in OpenSession: a server preset, and its fields where
// not 0 (the server's rule, docs/API.md "TireSpec and presets").
struct TireChoice {
  std::string preset = "passenger-car";   // "paper" (36 x 12 in) or "passenger-car"
  double radius = 0;                      // m, undeformed; 0: the preset's
  double width = 0;                       // m; 0: the preset's
  int rings = 0;                          // across the width; 0: the preset's
  int elements = 0;                       // around each ring; 0: the preset's
  double radial_stiffness = 0;            // N/m per element; 0: the preset's
  double interradial_stiffness = 0;       // N/m; 0: the preset's
  double radial_damping = 0;              // N s/m per element; 0: the preset's
  double tread_tangential_stiffness = 0;  // N/m per element; 0: no tread masses
  double tread_lateral_stiffness = 0;     // N/m per element

  // The undeformed radius, m: `radius`, else the preset's (0.4572 or 0.316).
  double Radius() const;
  // The same tire on a rings x elements grid, its per-element stiffnesses and damping
  // scaled by the ratio of element counts so that its load-deflection curve stays (a
  // flat-ground load is rings x elements x the per-element force, docs/MODEL.md).
  TireChoice WithGrid(int new_rings, int new_elements) const;
  Status Validate() const;
};

struct WheelSpec {
  std::string name;  // e.g. "front left"; sent as WheelSpec.name
  // The wheel centre at zero suspension travel, body frame, m, from the sprung mass's
  // centre of gravity (x forward, y left, z up: z is negative, below the CG).
  Vec3 position;
  bool steered = false;  // turned by the steering (Ackermann about the unsteered axles)
  bool driven = true;    // receives drive torque
};

struct VehicleSpec {
  std::string name = "vehicle";
  double mass = 1500;                 // kg, the whole vehicle (chassis and wheels)
  Vec3 inertia{500, 2200, 2500};      // kg m^2, the sprung mass about its CG: roll, pitch, yaw axes
  std::vector<WheelSpec> wheels;      // 1 to 64 (the server's limit); at least 3 not on one line
  TireChoice tire;                    // every wheel's tire
  double wheel_mass = 40;             // kg, unsprung mass per wheel (part of `mass`)
  double wheel_inertia = 1.2;         // kg m^2, spin inertia per wheel with its share of the driveline
  double suspension_stiffness = 30e3; // N/m per wheel, about the static position
  double suspension_damping = 3e3;    // N s/m per wheel
  double suspension_travel = 0.10;    // m, each way from the static position to the bump stop
  double bump_stiffness = 300e3;      // N/m, added beyond the travel
  double torque_limit = 600;          // N m per driven wheel, drive and brake
  double max_steer_deg = 35;          // deg, the largest bicycle-model steering angle
  double steer_rate_deg_s = 60;       // deg/s, the steering's largest rate
  double max_acceleration = 2.0;      // m/s^2, the speed profile's ramp and braking (--speed)

  double sprung_mass() const { return mass - wheel_mass * double(wheels.size()); }
  // The mean x (body frame) of the unsteered wheels: the pure-pursuit reference point.
  double RearAxleX() const;
  // The mean x of the steered wheels minus RearAxleX(): the bicycle model's wheelbase.
  double Wheelbase() const;
  // The smallest turning radius of the rear axle's centre, m: wheelbase / tan(max steer).
  double MinTurningRadius() const;
  // Names the first field out of its range.
  Status Validate() const;
};

// The presets: a passenger car (1.5 t, 4 wheels, all driven, front steering), a light
// truck (6 t, 6 wheels on three axles, all driven, front steering) and an 8x8 like the
// paper's Stryker (17 t, 8 wheels of the paper's 36 x 12 in tire, front two axles
// steering). Each constant's source or assumption is in vehicle.cc.
VehicleSpec CarPreset();
VehicleSpec TruckPreset();
VehicleSpec EightByEightPreset();

// "car", "truck", "8x8", or a JSON file (docs/TOOLS.md, "Vehicle files"). An error
// names the file and the field.
StatusOr<VehicleSpec> LoadVehicle(const std::string& name_or_file);

// The suspension forces at the static position (N per wheel, pushing the chassis up)
// that carry the sprung weight with no net moment about its CG: the least-squares
// (equal-spring) split of sum F = m_s g, sum F x = 0, sum F y = 0.
// REQUIRES: spec.Validate().ok().
std::vector<double> StaticSuspensionForces(const VehicleSpec& spec);

}  // namespace vtim::drive
