// What vtim-drive writes: the CSV log (one row per logged step), a progress line
// about once a second of wall time, and the summary at the end.
// CSV columns (SI units, angles in rad): t, x, y, z, roll, pitch, yaw, speed, then for
// each wheel k = 1..n, in the vehicle's order: wk_sinkage, wk_slip, wk_fx, wk_fy, wk_fz,
// wk_energy, wk_power (the server's WheelOutput), wk_x, wk_y, wk_z (the wheel centre),
// wk_travel, wk_omega, wk_torque, wk_slip_ratio, wk_contacts. docs/TOOLS.md says what
// each means.
// Thread safety: none.
#pragma once

#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <vector>

#include "geometry.h"
#include "vtim/base/status.h"

namespace vtim::drive {

// One wheel's values of one step.
struct WheelRow {
  double sinkage = 0, slip = 0;  // m, m/s (the server's slip_velocity)
  Vec3 force;                    // N, world
  double energy = 0, power = 0;  // J, W
  Vec3 center;                   // m, world
  double travel = 0, omega = 0, torque = 0, slip_ratio = 0;
  uint32_t contacts = 0;
};

struct StepRow {
  double t = 0;
  Vec3 position;    // CG, world m
  Vec3 euler;       // roll, pitch, yaw, rad
  double speed = 0; // m/s along the chassis x
  std::vector<WheelRow> wheels;
};

class CsvLog {
 public:
  // Opens `file` and writes the header for `wheels` wheels.
  static StatusOr<std::unique_ptr<CsvLog>> Open(const std::string& file, size_t wheels);
  ~CsvLog();
  void Write(const StepRow& row);
  uint64_t rows() const { return rows_; }
  // Flushes and closes; an IOError if anything failed to reach the file.
  Status Close();

 private:
  CsvLog(std::FILE* f, std::string file) : file_(f), name_(std::move(file)) {}
  std::FILE* file_;
  std::string name_;
  uint64_t rows_ = 0;
};

// The column names, in order, for `wheels` wheels.
std::vector<std::string> CsvColumns(size_t wheels);

// "1.23 kJ", "456 J", "7.89 MJ".
std::string Joules(double j);

}  // namespace vtim::drive
