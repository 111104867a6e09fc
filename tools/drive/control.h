// The driver's feet: the drive and brake torque of each wheel, either a commanded
// torque (--torque) or a speed controller (--speed).
//
// Speed control: each driven wheel is held at the spin its contact point needs for
// the target speed (an electronic differential: the chassis's yaw rate and the wheel's
// steering give each wheel its own speed), through a proportional gain that the
// dynamics apply implicitly, with the target's rate fed forward; an integral on the chassis's speed error adds the slip
// that traction on soft soil needs, so the vehicle, not the wheels, reaches the target.
// A target of exactly zero holds every wheel with a stiffer brake gain. Torques are
// limited to the vehicle's torque limit; the integral stops while the drives saturate.
// Thread safety: none; one simulation loop owns it.
#pragma once

#include <vector>

#include "dynamics.h"

namespace vtim::drive {

struct SpeedControllerOptions {
  double bandwidth = 5.0;         // rad/s, the speed loop's (1 / its time constant)
  double integral_ratio = 0.25;   // integral gain / bandwidth, 1/s per rad/s: slip compensation
  double brake_gain_ratio = 20;   // holding brake gain / drive gain (target speed 0)
  double rolling_radius = 0.97;   // rolling radius / undeformed tire radius for the wheel spin targets
};

class SpeedController {
 public:
  SpeedController(const VehicleSpec& spec, SpeedControllerOptions options = {});

  // The drives for a target speed (m/s along the chassis x at the rear axle; negative in
  // reverse) for this step. `out` gets one command per wheel.
  void Speed(const VehicleDynamics& vehicle, double target_speed, double dt, std::vector<DriveCommand>* out);
  // A constant torque (N m, +: forward) on each driven wheel, within the torque limit.
  void Torque(double torque, std::vector<DriveCommand>* out) const;

 private:
  VehicleSpec spec_;
  SpeedControllerOptions options_;
  double gain_ = 0;       // N m s/rad per wheel
  double integral_ = 0;   // m/s added to every wheel's target speed
  double last_target_ = 0;  // m/s, the last step's target
  double radius_ = 0;     // m, the rolling radius
};

}  // namespace vtim::drive
