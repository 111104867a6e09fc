// The database vtim-inspect's tests read: the demo terrain and a terrain from a real
// DEM (with its CRS), ruts made through the real engine (TerrainEngine.ApplyLoads, a
// snapshot between them, then a checkpoint), and what the engine reported for them.
// Built once per test suite in a temporary folder.
#pragma once

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#include "inspect_support.h"
#include "raw_soil.h"
#include "support/temp_dir.h"
#include "vtim/cache/engine.h"
#include "vtim/tile/terrain_info.h"

namespace vtim {

using testing::CommandResult;
using testing::Inspect;
using testing::NumbersAfter;
using testing::RawState;
using testing::ReadPng;
using testing::ReadRawState;
using testing::TempDir;

// Where the engine loaded the soil (world m; the demo's origin is 0, 0).
constexpr double kRut1X = 100.0, kRut1Y = 50.0;    // before the snapshot "first"
constexpr double kRut2X = 104.0, kRut2Y = 50.0;    // after it, then bulldozed east
constexpr double kGullyX = 60.0, kGullyY = 130.0;  // local m on the gully
constexpr double kPatch = 0.3;                     // m, side of the loaded square
constexpr double kPressure = 300e3;                // Pa

// A square of 6 x 6 loads of 5 cm at kPressure, centred at local (x, y), each moving
// bulldoze_x m sideways in its rut.
std::vector<SurfaceLoad> Patch(double x, double y, float bulldoze_x = 0);

// What the engine said about the steps of one terrain.
struct Applied {
  double compacted_volume = 0, energy = 0, bulldozed_volume = 0;
  void Add(const ApplyResult& r) {
    compacted_volume += r.totals.compacted_volume;
    energy += r.totals.vertical_energy + r.totals.horizontal_energy;
    bulldozed_volume += r.totals.bulldozed_volume;
  }
};

inline double Near(double v) { return std::max(1e-12, 2e-4 * std::fabs(v)); }  // float sums vs float64 sums

class InspectTest : public ::testing::Test {
 protected:
  // Builds the database once for the suite: the demo terrain and the gully, loaded.
  static void SetUpTestSuite();
  static void TearDownTestSuite() {
    delete dir_;
    delete gully_;
  }
  CommandResult Run(const std::string& args) { return Inspect(args, dir_->path().string()); }
  static std::string Out(const std::string& name) { return dir_->File(name); }

  static TempDir* dir_;
  static std::string db_;
  static TerrainInfo* gully_;
  static Applied first_, current_, gully_applied_;
};

}  // namespace vtim
