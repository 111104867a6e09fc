#include "control.h"

#include <algorithm>
#include <cmath>

namespace vtim::drive {

SpeedController::SpeedController(const VehicleSpec& spec, SpeedControllerOptions options)
    : spec_(spec), options_(options), radius_(options.rolling_radius * spec.tire.Radius()) {
  int driven = 0;
  for (const WheelSpec& w : spec.wheels) driven += w.driven;
  // A driven wheel moves its share of the vehicle: the inertia its torque sees is its
  // own plus (m / driven wheels) r^2. The gain gives that inertia the loop's bandwidth.
  const double inertia = spec.wheel_inertia + spec.mass / std::max(driven, 1) * radius_ * radius_;
  gain_ = inertia * options.bandwidth;
}

void SpeedController::Speed(const VehicleDynamics& vehicle, double target_speed, double dt,
                            std::vector<DriveCommand>* out) {
  out->assign(spec_.wheels.size(), DriveCommand());
  const double yaw_rate = vehicle.angular_velocity_body().z;
  const double rear_x = spec_.RearAxleX();
  // The target's rate: the loop lags a ramp by rate / bandwidth, fed forward.
  const double rate = std::clamp((target_speed - last_target_) / dt, -spec_.max_acceleration, spec_.max_acceleration);
  last_target_ = target_speed;
  if (target_speed == 0) {
    // Holding: every wheel braked toward no spin.
    for (DriveCommand& d : *out) d = DriveCommand{0, options_.brake_gain_ratio * gain_, 0, spec_.torque_limit};
    integral_ = 0;
    return;
  }
  const double lead = rate / options_.bandwidth;
  // The rear axle's centre moves forward as the CG does (yaw moves it sideways only).
  const double speed = vehicle.ForwardSpeed();
  bool saturated = true;
  for (size_t i = 0; i < spec_.wheels.size(); ++i) {
    const WheelSpec& w = spec_.wheels[i];
    if (!w.driven) continue;
    const double steer = vehicle.wheel(i).steer;
    // The wheel centre's speed along its heading when the rear axle's centre moves at
    // the target speed and the chassis turns at its present yaw rate.
    const double along = (target_speed + lead + integral_ - yaw_rate * w.position.y) * std::cos(steer) +
                         yaw_rate * (w.position.x - rear_x) * std::sin(steer);
    DriveCommand& d = (*out)[i];
    d.gain = gain_;
    d.target_spin = along / radius_;
    d.limit = spec_.torque_limit;
    // Saturated when the unsaturated torque (at the present spin) exceeds the limit.
    if (std::fabs(gain_ * (d.target_spin - vehicle.wheel(i).spin)) < spec_.torque_limit) saturated = false;
  }
  const double error = target_speed - speed;
  const double bound = std::fabs(target_speed) + 2.0;
  if (!saturated || error * integral_ < 0) {
    integral_ = std::clamp(integral_ + options_.integral_ratio * options_.bandwidth * error * dt, -bound, bound);
  }
}

void SpeedController::Torque(double torque, std::vector<DriveCommand>* out) const {
  out->assign(spec_.wheels.size(), DriveCommand());
  for (size_t i = 0; i < spec_.wheels.size(); ++i) {
    if (!spec_.wheels[i].driven) continue;
    (*out)[i] = DriveCommand{std::clamp(torque, -spec_.torque_limit, spec_.torque_limit), 0, 0, spec_.torque_limit};
  }
}

}  // namespace vtim::drive
