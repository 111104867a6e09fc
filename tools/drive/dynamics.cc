#include "dynamics.h"

#include <algorithm>
#include <cmath>

namespace vtim::drive {

VehicleDynamics::VehicleDynamics(const VehicleSpec& spec)
    : spec_(spec), preload_(StaticSuspensionForces(spec)), rear_x_(spec.RearAxleX()),
      wheelbase_(spec.Wheelbase()), wheels_(spec.wheels.size()) {}

std::vector<Vec3> VehicleDynamics::LevelWheelCentres(double x, double y, double heading) const {
  const Quat q = AxisAngle({0, 0, 1}, heading);
  std::vector<Vec3> out;
  for (const WheelSpec& w : spec_.wheels) out.push_back(Vec3{x, y, 0} + Rotate(q, w.position));
  return out;
}

void VehicleDynamics::Place(double x, double y, double heading, const std::vector<double>& ground) {
  // Least-squares plane z = h0 + gx X + gy Y over the wheels, X forward and Y left.
  const size_t n = spec_.wheels.size();
  double sxx = 0, sxy = 0, syy = 0, sxz = 0, syz = 0, mx = 0, my = 0, mz = 0;
  for (size_t i = 0; i < n; ++i) {
    mx += spec_.wheels[i].position.x / double(n);
    my += spec_.wheels[i].position.y / double(n);
    mz += ground[i] / double(n);
  }
  for (size_t i = 0; i < n; ++i) {
    const double X = spec_.wheels[i].position.x - mx, Y = spec_.wheels[i].position.y - my, Z = ground[i] - mz;
    sxx += X * X;
    sxy += X * Y;
    syy += Y * Y;
    sxz += X * Z;
    syz += Y * Z;
  }
  const double det = sxx * syy - sxy * sxy;
  const double gx = det > 1e-12 ? (sxz * syy - syz * sxy) / det : 0;
  const double gy = det > 1e-12 ? (syz * sxx - sxz * sxy) / det : 0;
  // Ground rising ahead is nose up (negative pitch, ISO 8855); rising to the left is
  // left side up (positive roll).
  orientation_ = FromEuler(std::atan(gy), -std::atan(gx), heading);
  // On the plane, a wheel square to it just touches when its centre is R from the
  // plane, R / cos(slope) above the ground at the centre's xy.
  const double clearance = spec_.tire.Radius() * std::sqrt(1 + gx * gx + gy * gy);
  double z = -1e300;
  for (size_t i = 0; i < n; ++i) {
    z = std::max(z, ground[i] + clearance - Rotate(orientation_, spec_.wheels[i].position).z);
  }
  position_ = {x, y, z};
  velocity_ = {};
  omega_body_ = {};
  steering_ = 0;
  for (WheelDof& w : wheels_) w = WheelDof();
}

void VehicleDynamics::SetSteering(double angle, double dt) {
  steering_ = angle;
  const double curvature = std::tan(angle) / wheelbase_;  // of the rear axle's centre
  for (size_t i = 0; i < wheels_.size(); ++i) {
    if (!spec_.wheels[i].steered) continue;
    const Vec3 p = spec_.wheels[i].position;
    // The wheel's heading is perpendicular to the line to the turning centre, which
    // lies at (rear_x, 1 / curvature) in the body frame.
    const double steer = std::atan2(curvature * (p.x - rear_x_), 1.0 - curvature * p.y);
    wheels_[i].steer_rate = (steer - wheels_[i].steer) / dt;
    wheels_[i].steer = steer;
  }
}

Vec3 VehicleDynamics::Offset(size_t i) const {
  Vec3 local = spec_.wheels[i].position;
  local.z += wheels_[i].travel;
  return Rotate(orientation_, local);
}

Quat VehicleDynamics::Steered(size_t i) const { return orientation_ * AxisAngle({0, 0, 1}, wheels_[i].steer); }

double VehicleDynamics::Heading() const {
  const Vec3 x = BodyAxis({1, 0, 0});
  return std::atan2(x.y, x.x);
}

WheelPose VehicleDynamics::Pose(size_t i) const {
  const WheelDof& w = wheels_[i];
  const Vec3 rel = Offset(i);
  const Vec3 up = BodyAxis({0, 0, 1});
  const Vec3 omega = Rotate(orientation_, omega_body_);
  const Quat steered = Steered(i);
  WheelPose p;
  p.center = position_ + rel;
  p.orientation = Normalized(steered * AxisAngle({0, 1, 0}, w.angle));
  p.axle = Rotate(steered, {0, 1, 0});
  p.velocity = velocity_ + Cross(omega, rel) + w.travel_rate * up;
  p.angular_velocity = omega + w.steer_rate * up + w.spin * p.axle;
  return p;
}

void VehicleDynamics::Advance(const std::vector<SpindleLoad>& loads, const std::vector<DriveCommand>& drives, double dt) {
  const double m_s = spec_.sprung_mass(), m_w = spec_.wheel_mass;
  const Vec3 gravity{0, 0, -kGravity};
  const Vec3 up = BodyAxis({0, 0, 1});
  Vec3 force = m_s * gravity;
  Vec3 torque;  // about the CG, world
  std::vector<Vec3> rel(wheels_.size());
  for (size_t i = 0; i < wheels_.size(); ++i) {
    WheelDof& w = wheels_[i];
    rel[i] = Offset(i);
    const Vec3 axle = Rotate(Steered(i), {0, 1, 0});
    const Vec3 tire_force = loads[i].force, tire_moment = loads[i].moment;
    // The suspension: static force, spring and damper about the static position, and
    // the bump stop beyond the travel. It pushes the chassis up and the wheel down.
    double spring = preload_[i] + spec_.suspension_stiffness * w.travel + spec_.suspension_damping * w.travel_rate;
    const double over = std::fabs(w.travel) - spec_.suspension_travel;
    if (over > 0) spring += std::copysign(spec_.bump_stiffness * over, w.travel);
    // The wheel along the suspension axis, relative to the chassis point it slides on.
    const double travel_acc =
        (Dot(tire_force, up) - spring + m_w * Dot(gravity, up)) / m_w - Dot(w.guide_acceleration, up);
    // What the wheel passes to the chassis: the tire's force, its weight, less the force
    // that accelerates the wheel (along the axis this is exactly the suspension force).
    const Vec3 on_chassis = tire_force + m_w * gravity - m_w * (w.guide_acceleration + travel_acc * up);
    force += on_chassis;
    torque += Cross(rel[i], on_chassis);
    // The spin: drive torque and the tire's moment about the axle. The drive's
    // proportional term is implicit: spin' = (I spin / dt + T0 + K target + M) / (I / dt + K).
    const DriveCommand& d = drives[i];
    const double I = spec_.wheel_inertia, ground = Dot(tire_moment, axle);
    double spin = (I * w.spin / dt + d.torque + d.gain * d.target_spin + ground) / (I / dt + d.gain);
    double drive = d.torque + d.gain * (d.target_spin - spin);
    if (std::fabs(drive) > d.limit) {
      drive = std::copysign(d.limit, drive);
      spin = w.spin + dt * (drive + ground) / I;
    }
    w.torque = drive;
    w.spin = spin;
    w.angle = std::remainder(w.angle + spin * dt, 2 * kPi);
    // The chassis takes the tire's moment but its part about the axle, and the drive's
    // reaction (the motor and brake sit on the chassis).
    torque += tire_moment - Dot(tire_moment, axle) * axle - drive * axle;
    w.travel_rate += travel_acc * dt;
    w.travel += w.travel_rate * dt;
  }
  // The chassis: Newton in the world frame, Euler in the body frame.
  const Vec3 acc = (1.0 / m_s) * force;
  const Vec3 tb = RotateInverse(orientation_, torque);
  const Vec3 I = spec_.inertia, wb = omega_body_;
  const Vec3 Iw{I.x * wb.x, I.y * wb.y, I.z * wb.z};
  const Vec3 gyro = Cross(wb, Iw);
  const Vec3 alpha_body{(tb.x - gyro.x) / I.x, (tb.y - gyro.y) / I.y, (tb.z - gyro.z) / I.z};
  velocity_ += dt * acc;
  position_ += dt * velocity_;
  omega_body_ += dt * alpha_body;
  const double rate = Norm(omega_body_);
  if (rate > 0) orientation_ = Normalized(orientation_ * AxisAngle((1.0 / rate) * omega_body_, rate * dt));
  // Each wheel's guide point acceleration, for the next step.
  const Vec3 omega = Rotate(orientation_, omega_body_), alpha = Rotate(orientation_, alpha_body);
  for (size_t i = 0; i < wheels_.size(); ++i) {
    wheels_[i].guide_acceleration = acc + Cross(alpha, rel[i]) + Cross(omega, Cross(omega, rel[i]));
  }
}

}  // namespace vtim::drive
