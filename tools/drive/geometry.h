// Vectors and unit quaternions for the chassis: double precision, value types, no
// allocation. Frames follow the API (docs/API.md): world x east, y north, z up; the
// body frame of the chassis and the wheel frame have x forward, y left, z up
// (ISO 8855). A quaternion maps its frame's vectors into the world frame.
// Thread safety: plain values and pure functions.
#pragma once

#include <cmath>

namespace vtim::drive {

struct Vec3 {
  double x = 0, y = 0, z = 0;
};

inline Vec3 operator+(Vec3 a, Vec3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline Vec3 operator-(Vec3 a, Vec3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline Vec3 operator-(Vec3 a) { return {-a.x, -a.y, -a.z}; }
inline Vec3 operator*(double s, Vec3 a) { return {s * a.x, s * a.y, s * a.z}; }
inline Vec3& operator+=(Vec3& a, Vec3 b) { return a = a + b; }
inline double Dot(Vec3 a, Vec3 b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3 Cross(Vec3 a, Vec3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
inline double Norm(Vec3 a) { return std::sqrt(Dot(a, a)); }

struct Quat {
  double w = 1, x = 0, y = 0, z = 0;
};

inline Quat operator*(Quat a, Quat b) {
  return {a.w * b.w - a.x * b.x - a.y * b.y - a.z * b.z, a.w * b.x + a.x * b.w + a.y * b.z - a.z * b.y,
          a.w * b.y - a.x * b.z + a.y * b.w + a.z * b.x, a.w * b.z + a.x * b.y - a.y * b.x + a.z * b.w};
}

inline Quat Normalized(Quat q) {
  const double n = std::sqrt(q.w * q.w + q.x * q.x + q.y * q.y + q.z * q.z);
  return {q.w / n, q.x / n, q.y / n, q.z / n};
}

// The rotation by `angle` (rad, right-handed) about the unit vector `axis`.
inline Quat AxisAngle(Vec3 axis, double angle) {
  const double s = std::sin(0.5 * angle);
  return {std::cos(0.5 * angle), s * axis.x, s * axis.y, s * axis.z};
}

// q v q*: v from q's frame into the world frame.
inline Vec3 Rotate(Quat q, Vec3 v) {
  const Vec3 u{q.x, q.y, q.z};
  const Vec3 t = 2.0 * Cross(u, v);
  return v + q.w * t + Cross(u, t);
}

// q* v q: a world vector into q's frame.
inline Vec3 RotateInverse(Quat q, Vec3 v) { return Rotate(Quat{q.w, -q.x, -q.y, -q.z}, v); }

// Z-Y-X (yaw, pitch, roll) angles, rad: yaw about world z from east, then pitch about
// the new y (positive: nose down), then roll about the body x (positive: right side down).
inline Quat FromEuler(double roll, double pitch, double yaw) {
  return AxisAngle({0, 0, 1}, yaw) * AxisAngle({0, 1, 0}, pitch) * AxisAngle({1, 0, 0}, roll);
}

inline Vec3 ToEuler(Quat q) {  // {roll, pitch, yaw}
  const double sp = std::fmax(-1.0, std::fmin(1.0, 2 * (q.w * q.y - q.z * q.x)));
  return {std::atan2(2 * (q.w * q.x + q.y * q.z), 1 - 2 * (q.x * q.x + q.y * q.y)), std::asin(sp),
          std::atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))};
}

constexpr double kPi = 3.14159265358979323846;
constexpr double kGravity = 9.80665;  // m/s^2, standard gravity

}  // namespace vtim::drive
