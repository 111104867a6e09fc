// VehicleDynamics: the client's half of the vehicle. A rigid chassis (6 DOF, the
// sprung mass) carries one spring-damper suspension per wheel along its own z axis;
// each wheel is a point mass on that axis (its travel is a DOF) with a spin DOF about
// its axle and a steering angle about the chassis z axis. The server owns the tire and
// the soil: for the wheel poses of Pose() it returns each spindle's force and moment
// (world frame), which Advance() applies with the drive torques for one step.
//
// Integration: semi-implicit (symplectic) Euler with the server's forces of the
// poses at the start of the step; a wheel's guide force uses the chassis's
// acceleration of the previous step (its error is of order wheel mass / chassis mass
// in the transverse directions only). The drive controller's proportional term is
// implicit in the spin update (DriveCommand), so stiff speed gains stay stable in the
// air as on the ground.
// Thread safety: none; one simulation loop owns it.
#pragma once

#include <vector>

#include "geometry.h"
#include "vehicle.h"

namespace vtim::drive {

// The server's output for one wheel (WheelOutput fx..mz), world frame.
struct SpindleLoad {
  Vec3 force;   // N, on the wheel
  Vec3 moment;  // N m, about the wheel centre
};

// What a wheel's drive does in one step: torque = clamp(torque + gain *
// (target_spin - spin at the end of the step), +-limit), about the axle (+: forward).
struct DriveCommand {
  double torque = 0;       // N m, the explicit part
  double gain = 0;         // N m s/rad, the implicit proportional gain (0: pure torque)
  double target_spin = 0;  // rad/s
  double limit = 0;        // N m
};

// One wheel as the API's WheelState wants it, and its axle.
struct WheelPose {
  Vec3 center;            // world m
  Quat orientation;       // wheel -> world: chassis, steering, spin angle
  Vec3 velocity;          // m/s of the centre
  Vec3 angular_velocity;  // rad/s, world frame
  Vec3 axle;              // unit, world, the wheel's y (left)
};

struct WheelDof {
  double travel = 0;       // m, compression from the static position (+: wheel up toward the chassis)
  double travel_rate = 0;  // m/s
  double spin = 0;         // rad/s about the axle (+: rolling forward)
  double angle = 0;        // rad, the spin angle
  double steer = 0;        // rad about the chassis z (+: left)
  double steer_rate = 0;   // rad/s
  double torque = 0;       // N m, the drive torque of the last step
  Vec3 guide_acceleration; // m/s^2, world: the chassis point's acceleration of the last step
};

class VehicleDynamics {
 public:
  explicit VehicleDynamics(const VehicleSpec& spec);

  // The xy of each wheel centre for a level chassis at (x, y) with `heading` (rad from
  // east, counter-clockwise): where to ask for the ground before the first Place().
  std::vector<Vec3> LevelWheelCentres(double x, double y, double heading) const;
  // Puts the chassis at rest over (x, y): pitch and roll from a plane fitted to the
  // ground heights under the wheel centres (world z, m, one per wheel), and the height
  // at which the lowest-clearance wheel just touches that plane (no tire deflection
  // yet: the vehicle settles onto the soil from there). Suspensions at the static
  // position. Tilting moves the wheel centres' xy: ask for the ground under Pose(i)
  // and Place again until it no longer moves (run.cc does it twice more).
  void Place(double x, double y, double heading, const std::vector<double>& ground);

  // Steers with the bicycle-model angle `angle` (rad, +: left), each steered wheel at
  // its Ackermann angle about the unsteered axles' line; rates over dt.
  void SetSteering(double angle, double dt);

  WheelPose Pose(size_t wheel) const;
  // One step of dt s under the server's loads of the current poses and the drives.
  // REQUIRES: loads.size() == drives.size() == the number of wheels.
  void Advance(const std::vector<SpindleLoad>& loads, const std::vector<DriveCommand>& drives, double dt);

  const VehicleSpec& spec() const { return spec_; }
  size_t wheel_count() const { return wheels_.size(); }
  const WheelDof& wheel(size_t i) const { return wheels_[i]; }
  Vec3 position() const { return position_; }       // CG, world m
  Quat orientation() const { return orientation_; } // body -> world
  Vec3 velocity() const { return velocity_; }       // CG, world m/s
  Vec3 angular_velocity_body() const { return omega_body_; }  // rad/s
  Vec3 BodyAxis(Vec3 body) const { return Rotate(orientation_, body); }
  // The CG's velocity along the chassis x axis, m/s (negative in reverse).
  double ForwardSpeed() const { return Dot(velocity_, BodyAxis({1, 0, 0})); }
  double Heading() const;  // rad from east, of the chassis x axis's horizontal part
  double steering() const { return steering_; }  // the bicycle-model angle, rad

 private:
  Vec3 Offset(size_t wheel) const;  // wheel centre minus CG, world
  Quat Steered(size_t wheel) const; // chassis orientation turned by the wheel's steering

  VehicleSpec spec_;
  std::vector<double> preload_;     // N, StaticSuspensionForces
  double rear_x_ = 0;               // RearAxleX
  double wheelbase_ = 0;
  Vec3 position_, velocity_, omega_body_;
  Quat orientation_;
  double steering_ = 0;
  std::vector<WheelDof> wheels_;
};

}  // namespace vtim::drive
