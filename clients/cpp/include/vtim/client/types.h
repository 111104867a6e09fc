// The values that go to and come from a vtim server, as plain structs (SI units,
// world frame: x east, y north, z up). They mirror proto/vtim/v1/terrain.proto field
// for field where they share a name, without its generated classes, so that a program
// built against libvtim_client needs neither protobuf's nor gRPC's headers.
// Value types: copy freely; not synchronised.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace vtim::client {

struct Extent {
  double min_x = 0, min_y = 0, max_x = 0, max_y = 0;  // world coordinates, m
};

struct TerrainInfo {
  std::string name;
  std::string crs;                 // "EPSG:<code>" or "LOCAL"
  std::string description;
  Extent extent;                   // m
  double base_spacing = 0;         // m between base-grid nodes
  uint32_t nodes_x = 0, nodes_y = 0;
  double min_height = 0, max_height = 0;  // m, lowest and highest base-grid node
  double soil_grid_spacing = 0;           // m between soil columns (0: no soil grid)
  std::vector<double> layer_thickness;    // m, top layer first
};

// Bits of Client::Query's `fields` (proto QueryField); 0 asks for every field.
enum QueryField : uint32_t {
  kQueryAll = 0,
  kQueryHeight = 1,
  kQueryUndisturbedHeight = 2,
  kQueryHeightChange = 4,
  kQueryNormal = 8,
  kQueryRci = 16,
  kQueryUscs = 32,
};

// One entry per point for every field asked for; the others are empty.
struct QueryResult {
  std::vector<double> height;              // m, deformed
  std::vector<double> undisturbed_height;  // m, base grid + NURBS detail
  std::vector<float> height_change;        // m, negative in a rut
  std::vector<float> normal_x, normal_y, normal_z;  // unit upward normal
  std::vector<float> rci;                  // Rating Cone Index
  std::vector<std::string> uscs;           // "CL", "SM", ... ("" unspecified)
};

struct Stats {
  std::string backend;          // "cpu" or "cuda"
  uint64_t steps = 0;           // soil steps applied since the server started
  uint32_t sessions = 0;        // open sessions
  uint64_t durable_step = 0;    // every step up to this one is in the database
  std::string write_error;      // why steps are refused now ("" while accepted)
};

// A tire: a preset, or every field. With a preset, non-zero fields override it.
struct TireSpec {
  std::string preset = "paper";          // "paper" (36 x 12 in), "passenger-car", or ""
  double radius = 0;                     // m
  double width = 0;                      // m
  uint32_t rings = 0;                    // elements across the width
  uint32_t elements = 0;                 // around each ring
  double radial_stiffness = 0;           // N/m per element
  double interradial_stiffness = 0;      // N/m
  double radial_damping = 0;             // N s/m
  double tread_tangential_stiffness = 0; // N/m per element (0: no tread masses)
  double tread_lateral_stiffness = 0;    // N/m per element
};

struct WheelSpec {
  std::string name;
  TireSpec tire;
};

struct SessionOptions {
  std::string name;                // the simulator's name, for logs and inspection
  std::string terrain;
  std::vector<WheelSpec> wheels;   // at most 64; none for a session that only applies loads
  double idle_timeout_s = 0;       // 0: the server's 30 s; at most 3600 s
};

// A wheel's state for one step.
struct WheelState {
  double x = 0, y = 0, z = 0;              // centre, m
  double qw = 1, qx = 0, qy = 0, qz = 0;   // wheel -> world; wheel x forward, y along the axle (left), z up
  double vx = 0, vy = 0, vz = 0;           // velocity of the centre, m/s
  double wx = 0, wy = 0, wz = 0;           // angular velocity, rad/s, world frame
};

struct WheelOutput {
  double fx = 0, fy = 0, fz = 0;   // spindle force on the wheel, world frame, N
  double mx = 0, my = 0, mz = 0;   // moment about the wheel centre, N m
  double sinkage = 0;              // m, deepest rut under the wheel's contacts
  double contact_area = 0;         // m^2
  double slip_velocity = 0;        // m/s, mean slip speed of the contacts
  double energy = 0;               // J spent on the soil this step
  double power = 0;                // W
  uint32_t contacts = 0;           // tire elements in contact
};

struct StepResult {
  uint64_t step = 0;               // the server's order of soil steps (1, 2, ...)
  uint64_t sequence = 0;           // the request's sequence, echoed
  std::vector<WheelOutput> wheels; // one per wheel, in the session's order
  double energy = 0;               // J, all wheels
  double power = 0;                // W
};

// A surface load (docs/MODEL.md gives each field's role).
struct SurfaceLoad {
  double x = 0, y = 0;             // m
  double fz = 0;                   // N, >= 0, pressing down
  double fx = 0, fy = 0;           // N, tangential force on the soil
  double area = 0;                 // m^2, (0, 1]
  double shear_x = 0, shear_y = 0; // m, the contact's Janosi shear displacement
  double slip_x = 0, slip_y = 0;   // m, the contact's slip during this step
  double bulldoze_x = 0, bulldoze_y = 0;  // m, sideways motion in its rut this step
};

struct LoadOutput {
  double sinkage = 0;              // m, the soil's total sinkage under the load
  double vertical_energy = 0;      // J
  double horizontal_energy = 0;    // J
  double power = 0;                // W
  double shear_force = 0;          // N, the soil's shear resistance (Janosi-Hanamoto)
  double bulldozing_force = 0;     // N, the berm's resistance to sideways motion
};

struct LoadsResult {
  uint64_t step = 0;
  uint64_t sequence = 0;           // the request's sequence, echoed
  std::vector<LoadOutput> loads;   // one per load, in request order
  double vertical_energy = 0, horizontal_energy = 0;  // J
  double power = 0;                // W
  double compacted_volume = 0, bulldozed_volume = 0;  // m^3
  double max_sinkage = 0;          // m
  double max_stress = 0;           // Pa
};

struct Snapshot {
  std::string name;
  int64_t version = 0;      // the store's soil version it names (0: pristine)
  std::string created_utc;
};

// Bits of Client::ReadRegion's `fields` (proto RegionField); 0 asks for all.
enum RegionField : uint32_t {
  kRegionAll = 0,
  kRegionHeightChange = 1,
  kRegionBerm = 2,
  kRegionEnergy = 4,
  kRegionDensity = 8,
};

// The part of one soil tile inside the box: column (i, j) is centred at
// (x0 + i * spacing, y0 + j * spacing); values row j first.
struct RegionTile {
  int32_t tx = 0, ty = 0;
  double x0 = 0, y0 = 0, spacing = 0;
  uint32_t columns_x = 0, columns_y = 0, layers = 0;
  std::vector<float> height_change;  // m
  std::vector<float> berm;           // m
  std::vector<float> energy;         // J
  std::vector<float> density;        // kg/m^3, (j * columns_x + i) * layers + k
};

}  // namespace vtim::client
