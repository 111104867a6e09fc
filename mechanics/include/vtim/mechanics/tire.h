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
#include "vtim/mechanics/shear.h"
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

// An element's ring hub (from the wheel centre) and unit radial direction, in the
// local frame. Element index = ring * elements + i; element i of a ring points
// 2 pi (i + 1/2) / elements from straight down, turning towards the wheel's forward x.
struct TireElementFrame {
  float hub[3];
  float dir[3];
};

VTIM_HOSTDEV VTIM_INLINE TireElementFrame ElementFrame(const TireParameters& t, const WheelState& w, int32_t index) {
  const int32_t ring = index / t.elements, i = index % t.elements;
  const float phi = float(6.283185307179586 * (i + 0.5) / t.elements);
  const float lateral[3] = {0.0f, float(-0.5 * t.width + t.width * (ring + 0.5) / t.rings), 0.0f};
  const float radial[3] = {sinf(phi), 0.0f, -cosf(phi)};
  TireElementFrame f;
  Rotate(w.orientation, lateral, f.hub);
  Rotate(w.orientation, radial, f.dir);
  return f;
}

// A wheel's element frames for one step, factored. ElementFrame's direction depends
// only on the element's place around its ring (i) and its hub only on its ring, so a
// wheel needs `elements` + `rings` rotations instead of two per element (and no sine
// or cosine per element). Frame(e) is ElementFrame(t, w, e) to the bit. Host only;
// its vectors keep their room from step to step.
struct WheelFrames {
  std::vector<float> hub;  // [rings][3]
  std::vector<float> dir;  // [elements][3]
  int32_t elements = 0;

  void Compute(const TireParameters& t, const WheelState& w);
  TireElementFrame Frame(int32_t e) const {
    const float* h = &hub[size_t(e / elements) * 3];
    const float* d = &dir[size_t(e % elements) * 3];
    return TireElementFrame{{h[0], h[1], h[2]}, {d[0], d[1], d[2]}};
  }
};

// Eq. 1: the element's length from its hub to the terrain sample along its direction;
// R where the terrain lies beyond its undeformed end (and never below 0.05 R).
VTIM_HOSTDEV VTIM_INLINE float ElementLength(const TireParameters& t, const WheelState& w, const TireElementFrame& f,
                                             const TerrainSample& s) {
  const float R = float(t.radius);
  const float hub_z = float(w.center[2]) + f.hub[2];
  const float l = (s.height - hub_z) / f.dir[2];
  return l < R ? fmaxf(l, 0.05f * R) : R;
}

// What one candidate element does in a step.
struct ElementContact {
  int32_t active = 0;        // 1: it presses the ground (one soil load), 0: passive
  float tire[3] = {0, 0, 0}; // force of the ground on the tire at the contact, N
  float rel[3] = {0, 0, 0};  // the contact point from the wheel centre, m
  float pressing = 0;        // normal force, N
  float slip_speed = 0;      // m/s of the contact over the ground
  SurfaceLoad load;          // the soil's load
  TireElementState next;     // the element's state after the step (where active)
};

// Eq. 2 and the contact of candidate element e, from this step's lengths of every
// element (`length`, R for the passive ones), the terrain sample under it, and its
// state before the step. Host and device.
VTIM_HOSTDEV VTIM_INLINE ElementContact TireElementContact(const TireParameters& t, const WheelState& w,
                                                           const SoilConstants& soil, float dt, int32_t e,
                                                           const TireElementFrame& f, const float* length,
                                                           const TerrainSample& s, const TireElementState& before) {
  ElementContact c;
  const float R = float(t.radius);
  const float l = length[e];
  if (!(l < R)) return c;
  const float k_r = float(t.radial_stiffness), q = float(t.interradial_stiffness), damping = float(t.radial_damping);
  const float area = float(t.width / t.rings * t.radius * 6.283185307179586 / t.elements);
  const int32_t ring = e / t.elements, i = e % t.elements;
  const float next = length[ring * t.elements + (i + 1) % t.elements];
  const float prev = length[ring * t.elements + (i + t.elements - 1) % t.elements];
  const float last = before.length > 0 ? before.length : R;
  // Eq. 2; an element pushes but never pulls.
  const float F = fmaxf(0.0f, k_r * (R - l) + q * (next - l) + q * (prev - l) - damping * (l - last) / dt);
  // Force on the ground along the element, split with the terrain normal.
  const float fg[3] = {F * f.dir[0], F * f.dir[1], F * f.dir[2]};
  const float pressing = -(fg[0] * s.normal[0] + fg[1] * s.normal[1] + fg[2] * s.normal[2]);
  if (!(pressing > 0)) return c;
  c.active = 1;
  c.pressing = pressing;
  const float rel[3] = {f.hub[0] + l * f.dir[0], f.hub[1] + l * f.dir[1], f.hub[2] + l * f.dir[2]};
  // Velocity of the tire at the contact point, and its slip over the ground.
  const float* om = w.angular_velocity;
  const float vc[3] = {w.velocity[0] + om[1] * rel[2] - om[2] * rel[1], w.velocity[1] + om[2] * rel[0] - om[0] * rel[2],
                       w.velocity[2] + om[0] * rel[1] - om[1] * rel[0]};
  const float vn = vc[0] * s.normal[0] + vc[1] * s.normal[1] + vc[2] * s.normal[2];
  const float vs[2] = {vc[0] - vn * s.normal[0], vc[1] - vn * s.normal[1]};
  const float vs_norm = hypotf(vs[0], vs[1]);
  TireElementState st = before;
  st.length = l;
  st.shear_x += vs[0] * dt;
  st.shear_y += vs[1] * dt;
  // Eq. 13 under the element's normal pressure, along the slip.
  const float j = hypotf(st.shear_x, st.shear_y);
  const float strength = JanosiShearStress(soil.cohesion, soil.tan_friction, pressing / area, j, soil.shear_modulus) * area;
  float shear[2] = {0, 0};
  if (t.tread_tangential_stiffness > 0 || t.tread_lateral_stiffness > 0) {
    // Tread masses: the springs' force, capped by the soil's strength (then sliding).
    st.tread_x += vs[0] * dt;
    st.tread_y += vs[1] * dt;
    float sx = float(t.tread_tangential_stiffness) * st.tread_x, sy = float(t.tread_lateral_stiffness) * st.tread_y;
    const float m = hypotf(sx, sy);
    if (m > strength && m > 0) {
      sx *= strength / m;
      sy *= strength / m;
      if (t.tread_tangential_stiffness > 0) st.tread_x = sx / float(t.tread_tangential_stiffness);
      if (t.tread_lateral_stiffness > 0) st.tread_y = sy / float(t.tread_lateral_stiffness);
    }
    shear[0] = sx;
    shear[1] = sy;
  } else if (vs_norm > 1e-6f || j > 0) {
    const float ux = vs_norm > 1e-6f ? vs[0] / vs_norm : st.shear_x / j, uy = vs_norm > 1e-6f ? vs[1] / vs_norm : st.shear_y / j;
    shear[0] = strength * ux;
    shear[1] = strength * uy;
  }
  c.next = st;
  // The contact pushes the ground with fg and drags it along its slip; the tire feels the opposite.
  const float ground[3] = {fg[0] + shear[0], fg[1] + shear[1], fg[2]};
  for (int a = 0; a < 3; ++a) {
    c.tire[a] = -ground[a];
    c.rel[a] = rel[a];
  }
  c.slip_speed = vs_norm;
  // The soil's load: the normal part, the horizontal part of the rest, the slip, and
  // the sideways motion of the contact (along the horizontal axle).
  SurfaceLoad& L = c.load;
  L.x = float(w.center[0] + rel[0]);
  L.y = float(w.center[1] + rel[1]);
  L.fz = pressing;
  L.fx = ground[0] + pressing * s.normal[0];
  L.fy = ground[1] + pressing * s.normal[1];
  L.area = area;
  L.shear_x = st.shear_x;
  L.shear_y = st.shear_y;
  L.slip_x = vs[0] * dt;
  L.slip_y = vs[1] * dt;
  const float axle_w[3] = {0, 1, 0};
  float axle[3];
  Rotate(w.orientation, axle_w, axle);
  const float ah = hypotf(axle[0], axle[1]);
  if (ah > 1e-3f) {
    const float ax = axle[0] / ah, ay = axle[1] / ah, lateral = (vc[0] * ax + vc[1] * ay) * dt;
    L.bulldoze_x = lateral * ax;
    L.bulldoze_y = lateral * ay;
  }
  return c;
}

// The activity array: which elements can touch the terrain this step, from the
// wheel's pose and rotation. An element is a candidate when it points downward (its
// direction within 80 degrees of straight down) and its undeformed end lies below
// `highest` (m, a bound on the terrain height under the wheel). Writes the
// candidates' indices (ring * elements + i) and the local xy of their end points.
void TireCandidates(const TireParameters& tire, const WheelState& wheel, double highest, std::vector<int32_t>* index,
                    std::vector<double>* x, std::vector<double>* y);

// The activity array's bound on the terrain under the wheel, m: the deformed height
// at the wheel centre plus this fraction of the radius, for relief and ruts that
// rise under the tire's footprint (the project's choice, not the paper's: an
// element whose end is above it cannot touch the ground this step; docs/MODEL.md).
constexpr double kActivityReliefFraction = 1.0 / 3.0;
inline double ActivityHeightBound(const TireParameters& tire, double centre_height) {
  return centre_height + tire.radius * kActivityReliefFraction;
}

// The forces of one step.
struct WheelForces {
  double force[3] = {0, 0, 0};   // spindle force on the wheel, local frame, N
  double moment[3] = {0, 0, 0};  // about the wheel centre, N m
  int32_t contacts = 0;          // active elements
  double contact_area = 0;       // m^2, sum over active elements
  double slip_velocity = 0;      // m/s, force-weighted mean slip speed of the contacts
};

// One wheel's contacts to compute (TireContacts' inputs): its tire, pose and soil,
// and its candidates with the terrain under them.
struct TireContactJob {
  const TireParameters* tire = nullptr;
  const WheelState* state = nullptr;
  SoilConstants soil{};                               // under the wheel
  const std::vector<int32_t>* candidates = nullptr;
  const std::vector<TerrainSample>* samples = nullptr;
  const TireElementState* elements = nullptr;         // every element's state before the step
};

// TireForces' two halves, for a backend that computes the contacts elsewhere (the
// GPU): TireContacts gives each candidate's contact (contacts[k] of candidates[k]);
// FinishTireForces sums them into the wheel's forces, writes the soil loads of the
// active ones and the elements' state (every element not active starts again).
void TireContacts(const TireParameters& tire, const WheelState& wheel, const SoilConstants& soil, float dt,
                  const std::vector<int32_t>& candidates, const std::vector<TerrainSample>& samples,
                  const TireElementState* state, std::vector<ElementContact>* contacts);
void FinishTireForces(const TireParameters& tire, const std::vector<int32_t>& candidates,
                      const std::vector<ElementContact>& contacts, TireElementState* state,
                      std::vector<SurfaceLoad>* loads, std::vector<int32_t>* load_element, WheelForces* out);

// The soil's bulldozing resistance (Eq. 14, LoadResponse::bulldozing_force, N) at
// one of the wheel's loads, on its spindle force: against the load's sideways push
// (bulldoze_x, bulldoze_y), in the ground plane.
void AddBulldozingResistance(const SurfaceLoad& load, float bulldozing_force, WheelForces* forces);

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
