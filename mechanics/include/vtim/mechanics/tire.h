// The lumped-mass radial-interradial tire (Eqs. 1-2): `rings` rings across the
// width, `elements` radial spring-dampers around each ring ending at a lumped mass.
// An element whose end would lie below the terrain is active: its length is the
// distance from the hub to the terrain contact point (Eq. 1) and its radial force is
// F_i = k (R - l_i) + q (l_(i+1) - l_i) + q (l_(i-1) - l_i) - c dl_i/dt (Eq. 2), zero
// for passive elements and never pulling. The force is split with the terrain normal
// into the normal load and a tangential part; the soil's Janosi shear (Eq. 13)
// resists the contact's slip. Their sum, moved to the wheel centre, is the spindle
// force and moment.
//
// Frames: positions are in the terrain's local frame (m), heights relative to its
// z_reference; the wheel frame has x forward, y along the axle (left) and z up when the
// orientation is the identity. Thread safety: plain data and stateless functions;
// TireElementState belongs to one wheel and is updated by one caller at a time.
#pragma once

#include <cmath>
#include <cstdint>
#include <vector>

#include "vtim/base/hostdev.h"
#include "vtim/base/status.h"
#include "vtim/mechanics/soil_state.h"
#include "vtim/mechanics/subsoil_stress.h"

namespace vtim {

struct TireParameters {
  double radius = 0.4572;               // R, undeformed radius, m (36 in tire)
  double width = 0.3048;                // m (12 in)
  int32_t rings = 60;                   // radial rings across the width
  int32_t elements = 180;               // radial elements around each ring
  double radial_stiffness = 400.0;      // k, N/m per element: about 20 kN at 5 cm deflection
  double interradial_stiffness = 100.0; // q, N/m between neighbours of a ring
  double radial_damping = 2.0;          // c, N s/m per element
  // Tread masses with tangential and lateral springs to the rim (0: no tread masses;
  // the contact then carries the soil's Janosi shear directly). With them, the
  // tangential force is the tread spring's, k_t times the tread deflection, capped by
  // the Janosi shear strength.
  double tread_tangential_stiffness = 0.0;  // N/m per element
  double tread_lateral_stiffness = 0.0;     // N/m per element

  int32_t element_count() const { return rings * elements; }
  // Names the first field out of its range: radius (0.05, 3] m, width (0, 2] m, rings
  // [1, 256], elements [8, 4096], at most 200,000 elements, stiffness and damping >= 0.
  Status Validate() const;
};

// The seed paper's tire: 36 in x 12 in, 60 rings x 180 elements = 10,800 nodes.
TireParameters PaperTire();
// A passenger-car tire, 205/55 R16: R = 0.316 m, 0.205 m wide, 20 x 120 elements,
// about 4 kN at 2 cm deflection.
TireParameters PassengerCarTire();

// The wheel as the simulator sends it for one step.
struct WheelState {
  double center[3] = {0, 0, 0};      // local frame, m (z relative to z_reference)
  float orientation[4] = {1, 0, 0, 0};  // unit quaternion (w, x, y, z), wheel -> local frame
  float velocity[3] = {0, 0, 0};     // m/s of the centre
  float angular_velocity[3] = {0, 0, 0};  // rad/s, local frame
};

// Per-element memory carried from step to step.
struct TireElementState {
  float length = 0;         // l at the end of the last step (0: passive then)
  float shear_x = 0;        // Janosi shear displacement of the contact, local x, m
  float shear_y = 0;
  float tread_x = 0;        // tread spring deflection (with tread masses), m
  float tread_y = 0;
};

// What the terrain is under one element, at the xy of its undeformed end point.
struct TerrainSample {
  float height = 0;               // deformed height, m (relative to z_reference)
  float normal[3] = {0, 0, 1};    // unit upward normal of the deformed surface
};

// Rotates v by the unit quaternion q (w, x, y, z).
VTIM_HOSTDEV VTIM_INLINE void Rotate(const float q[4], const float v[3], float out[3]) {
  const float w = q[0], x = q[1], y = q[2], z = q[3];
  const float tx = 2.0f * (y * v[2] - z * v[1]), ty = 2.0f * (z * v[0] - x * v[2]), tz = 2.0f * (x * v[1] - y * v[0]);
  out[0] = v[0] + w * tx + (y * tz - z * ty);
  out[1] = v[1] + w * ty + (z * tx - x * tz);
  out[2] = v[2] + w * tz + (x * ty - y * tx);
}

// The activity array: which elements can touch the terrain this step, from the
// wheel's pose and rotation. An element is a candidate when it points downward (its
// direction within 80 degrees of straight down) and its undeformed end lies below
// `highest` (m, a bound on the terrain height under the wheel). Writes the
// candidates' indices (ring * elements + i) and the local xy of their end points.
void TireCandidates(const TireParameters& tire, const WheelState& wheel, double highest, std::vector<int32_t>* index,
                    std::vector<double>* x, std::vector<double>* y);

// The forces of one step.
struct WheelForces {
  double force[3] = {0, 0, 0};   // spindle force on the wheel, local frame, N
  double moment[3] = {0, 0, 0};  // about the wheel centre, N m
  int32_t contacts = 0;          // active elements
  double contact_area = 0;       // m^2, sum over active elements
  double slip_velocity = 0;      // m/s, force-weighted mean slip speed of the contacts
};

// Computes the element forces from the samples under the candidates, updates the
// per-element state (length, shear displacement; reset when an element leaves
// contact), and writes one soil load per active element (load_element[k] is its
// element). `state` has tire.element_count() entries; `soil` are the soil's constants
// under the wheel (Janosi's c, tan phi, K). REQUIRES dt > 0.
void TireForces(const TireParameters& tire, const WheelState& wheel, const SoilConstants& soil, float dt,
                const std::vector<int32_t>& candidates, const std::vector<TerrainSample>& samples,
                TireElementState* state, std::vector<SurfaceLoad>* loads, std::vector<int32_t>* load_element,
                WheelForces* out);

}  // namespace vtim
