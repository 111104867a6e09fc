#include "vtim/mechanics/tire.h"

#include <algorithm>
#include <cmath>

#include "vtim/mechanics/shear.h"

namespace vtim {
namespace {

constexpr double kTwoPi = 6.283185307179586;
const float kCandidateCos = std::cos(80.0f * 3.14159265f / 180.0f);  // within 80 deg of straight down

struct ElementFrame {
  float hub[3];  // ring hub relative to the wheel centre
  float dir[3];  // unit radial direction
};

ElementFrame Frame(const TireParameters& t, const WheelState& w, int32_t index) {
  const int32_t ring = index / t.elements, i = index % t.elements;
  const float phi = float(kTwoPi * (i + 0.5) / t.elements);
  const float lateral[3] = {0.0f, float(-0.5 * t.width + t.width * (ring + 0.5) / t.rings), 0.0f};
  const float radial[3] = {std::sin(phi), 0.0f, -std::cos(phi)};
  ElementFrame f;
  Rotate(w.orientation, lateral, f.hub);
  Rotate(w.orientation, radial, f.dir);
  return f;
}

}  // namespace

Status TireParameters::Validate() const {
  if (!(radius > 0.05 && radius <= 3.0)) return Status::InvalidArgument("radius must be in (0.05, 3] m");
  if (!(width > 0 && width <= 2.0)) return Status::InvalidArgument("width must be in (0, 2] m");
  if (rings < 1 || rings > 256) return Status::InvalidArgument("rings must be in [1, 256]");
  if (elements < 8 || elements > 4096) return Status::InvalidArgument("elements must be in [8, 4096]");
  if (int64_t(rings) * elements > 200000) return Status::InvalidArgument("rings x elements must be at most 200000");
  for (auto [v, name] : {std::pair{radial_stiffness, "radial_stiffness"}, {interradial_stiffness, "interradial_stiffness"},
                         {radial_damping, "radial_damping"}, {tread_tangential_stiffness, "tread_tangential_stiffness"},
                         {tread_lateral_stiffness, "tread_lateral_stiffness"}}) {
    if (!(std::isfinite(v) && v >= 0 && v < 1e9)) return Status::InvalidArgument(std::string(name) + " must be in [0, 1e9)");
  }
  if (!(radial_stiffness > 0)) return Status::InvalidArgument("radial_stiffness must be > 0 N/m");
  return Status::Ok();
}

TireParameters PaperTire() { return TireParameters(); }

TireParameters PassengerCarTire() {
  TireParameters t;
  t.radius = 0.316;
  t.width = 0.205;
  t.rings = 20;
  t.elements = 120;
  // 4 kN at 2 cm: F = rings k (N / 2 pi) (4/3) d^1.5 sqrt(2 / R).
  t.radial_stiffness = 4000.0 / (20 * (120 / kTwoPi) * (4.0 / 3.0) * std::pow(0.02, 1.5) * std::sqrt(2 / 0.316));
  t.interradial_stiffness = 0.25 * t.radial_stiffness;
  t.radial_damping = 1.0;
  return t;
}

void TireCandidates(const TireParameters& t, const WheelState& w, double highest, std::vector<int32_t>* index,
                    std::vector<double>* x, std::vector<double>* y) {
  index->clear();
  x->clear();
  y->clear();
  for (int32_t e = 0; e < t.element_count(); ++e) {
    const ElementFrame f = Frame(t, w, e);
    if (f.dir[2] > -kCandidateCos) continue;
    const double end_z = w.center[2] + f.hub[2] + t.radius * f.dir[2];
    if (end_z >= highest) continue;
    index->push_back(e);
    x->push_back(w.center[0] + f.hub[0] + t.radius * f.dir[0]);
    y->push_back(w.center[1] + f.hub[1] + t.radius * f.dir[1]);
  }
}

void TireForces(const TireParameters& t, const WheelState& w, const SoilConstants& soil, float dt,
                const std::vector<int32_t>& candidates, const std::vector<TerrainSample>& samples,
                TireElementState* state, std::vector<SurfaceLoad>* loads, std::vector<int32_t>* load_element,
                WheelForces* out) {
  *out = WheelForces();
  loads->clear();
  load_element->clear();
  const float R = float(t.radius);
  const int32_t n = t.element_count();
  // Lengths of this step: R for every passive element (Eq. 2's neighbours).
  std::vector<float> length(size_t(n), R);
  std::vector<ElementFrame> frames(candidates.size());
  for (size_t k = 0; k < candidates.size(); ++k) {
    frames[k] = Frame(t, w, candidates[k]);
    const ElementFrame& f = frames[k];
    const float hub_z = float(w.center[2]) + f.hub[2];
    // Eq. 1: the distance from the hub along the element to the terrain surface.
    const float l = (samples[k].height - hub_z) / f.dir[2];
    if (l < R) length[size_t(candidates[k])] = std::max(l, 0.05f * R);
  }
  const float k_r = float(t.radial_stiffness), q = float(t.interradial_stiffness), c = float(t.radial_damping);
  const float area = float(t.width / t.rings * t.radius * kTwoPi / t.elements);
  double slip_weight = 0;
  std::vector<uint8_t> active(size_t(n), 0);
  for (size_t k = 0; k < candidates.size(); ++k) {
    const int32_t e = candidates[k];
    const float l = length[size_t(e)];
    if (l >= R) continue;
    const int32_t ring = e / t.elements, i = e % t.elements;
    const float next = length[size_t(ring * t.elements + (i + 1) % t.elements)];
    const float prev = length[size_t(ring * t.elements + (i + t.elements - 1) % t.elements)];
    const float last = state[e].length > 0 ? state[e].length : R;
    // Eq. 2; an element pushes but never pulls.
    const float F = std::max(0.0f, k_r * (R - l) + q * (next - l) + q * (prev - l) - c * (l - last) / dt);
    const ElementFrame& f = frames[k];
    const TerrainSample& s = samples[k];
    // Force on the ground along the element, split with the terrain normal.
    const float fg[3] = {F * f.dir[0], F * f.dir[1], F * f.dir[2]};
    const float pressing = -(fg[0] * s.normal[0] + fg[1] * s.normal[1] + fg[2] * s.normal[2]);
    if (pressing <= 0) continue;
    active[size_t(e)] = 1;
    const float rel[3] = {f.hub[0] + l * f.dir[0], f.hub[1] + l * f.dir[1], f.hub[2] + l * f.dir[2]};
    // Velocity of the tire at the contact point, and its slip over the ground.
    const float* om = w.angular_velocity;
    const float vc[3] = {w.velocity[0] + om[1] * rel[2] - om[2] * rel[1], w.velocity[1] + om[2] * rel[0] - om[0] * rel[2],
                         w.velocity[2] + om[0] * rel[1] - om[1] * rel[0]};
    const float vn = vc[0] * s.normal[0] + vc[1] * s.normal[1] + vc[2] * s.normal[2];
    const float vs[2] = {vc[0] - vn * s.normal[0], vc[1] - vn * s.normal[1]};
    const float vs_norm = std::hypot(vs[0], vs[1]);
    TireElementState& st = state[e];
    st.shear_x += vs[0] * dt;
    st.shear_y += vs[1] * dt;
    // Eq. 13 under the element's normal pressure, along the slip.
    const float j = std::hypot(st.shear_x, st.shear_y);
    const float strength = JanosiShearStress(soil.cohesion, soil.tan_friction, pressing / area, j, soil.shear_modulus) * area;
    float shear[2] = {0, 0};
    if (t.tread_tangential_stiffness > 0 || t.tread_lateral_stiffness > 0) {
      // Tread masses: the springs' force, capped by the soil's strength (then sliding).
      st.tread_x += vs[0] * dt;
      st.tread_y += vs[1] * dt;
      float sx = float(t.tread_tangential_stiffness) * st.tread_x, sy = float(t.tread_lateral_stiffness) * st.tread_y;
      const float m = std::hypot(sx, sy);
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
    // The contact pushes the ground with fg and drags it along its slip; the tire feels the opposite.
    const float ground[3] = {fg[0] + shear[0], fg[1] + shear[1], fg[2]};
    const float tire[3] = {-ground[0], -ground[1], -ground[2]};
    for (int a = 0; a < 3; ++a) out->force[a] += tire[a];
    out->moment[0] += rel[1] * tire[2] - rel[2] * tire[1];
    out->moment[1] += rel[2] * tire[0] - rel[0] * tire[2];
    out->moment[2] += rel[0] * tire[1] - rel[1] * tire[0];
    out->contacts += 1;
    out->contact_area += area;
    out->slip_velocity += double(vs_norm) * pressing;
    slip_weight += pressing;

    // The soil's load: the normal part, the horizontal part of the rest, the slip,
    // and the sideways motion of the contact (along the horizontal axle).
    SurfaceLoad L;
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
    const float ah = std::hypot(axle[0], axle[1]);
    if (ah > 1e-3f) {
      const float ax = axle[0] / ah, ay = axle[1] / ah, lateral = (vc[0] * ax + vc[1] * ay) * dt;
      L.bulldoze_x = lateral * ax;
      L.bulldoze_y = lateral * ay;
    }
    loads->push_back(L);
    load_element->push_back(e);
  }
  for (int32_t e = 0; e < n; ++e) {
    if (active[size_t(e)]) {
      state[e].length = length[size_t(e)];
    } else {
      state[e] = TireElementState();  // out of contact: its shear displacement starts again
    }
  }
  if (slip_weight > 0) out->slip_velocity /= slip_weight;
}

}  // namespace vtim
