#include "vtim/mechanics/tire.h"

#include <algorithm>
#include <cmath>

#include "vtim/mechanics/shear.h"

namespace vtim {
namespace {

constexpr double kTwoPi = 6.283185307179586;
const float kCandidateCos = std::cos(80.0f * 3.14159265f / 180.0f);  // within 80 deg of straight down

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

void WheelFrames::Compute(const TireParameters& t, const WheelState& w) {
  // The same expressions as ElementFrame, one ring or one place around it at a time.
  elements = t.elements;
  hub.resize(size_t(t.rings) * 3);
  dir.resize(size_t(t.elements) * 3);
  for (int32_t ring = 0; ring < t.rings; ++ring) {
    const float lateral[3] = {0.0f, float(-0.5 * t.width + t.width * (ring + 0.5) / t.rings), 0.0f};
    Rotate(w.orientation, lateral, &hub[size_t(ring) * 3]);
  }
  for (int32_t i = 0; i < t.elements; ++i) {
    const float phi = float(6.283185307179586 * (i + 0.5) / t.elements);
    const float radial[3] = {sinf(phi), 0.0f, -cosf(phi)};
    Rotate(w.orientation, radial, &dir[size_t(i) * 3]);
  }
}

void TireCandidates(const TireParameters& t, const WheelState& w, double highest, std::vector<int32_t>* index,
                    std::vector<double>* x, std::vector<double>* y) {
  thread_local WheelFrames frames;
  thread_local std::vector<int32_t> downward;
  // Found into this thread's own room, then copied out once: the callers' vectors of
  // neighbouring wheels lie side by side, and a push_back a candidate into them (a
  // wheel a thread) bounced their cache lines between the cores (5 times slower on
  // 16 cores than on 2).
  thread_local std::vector<int32_t> found;
  thread_local std::vector<double> found_x, found_y;
  found.clear();
  found_x.clear();
  found_y.clear();
  frames.Compute(t, w);
  // The places around a ring that point downward are the same on every ring.
  downward.clear();
  for (int32_t i = 0; i < t.elements; ++i) {
    if (!(frames.dir[size_t(i) * 3 + 2] > -kCandidateCos)) downward.push_back(i);
  }
  for (int32_t ring = 0; ring < t.rings; ++ring) {
    const float* hub = &frames.hub[size_t(ring) * 3];
    for (const int32_t i : downward) {
      const float* dir = &frames.dir[size_t(i) * 3];
      const double end_z = w.center[2] + hub[2] + t.radius * dir[2];
      if (end_z >= highest) continue;
      found.push_back(ring * t.elements + i);
      found_x.push_back(w.center[0] + hub[0] + t.radius * dir[0]);
      found_y.push_back(w.center[1] + hub[1] + t.radius * dir[1]);
    }
  }
  index->assign(found.begin(), found.end());
  x->assign(found_x.begin(), found_x.end());
  y->assign(found_y.begin(), found_y.end());
}

void TireContacts(const TireParameters& t, const WheelState& w, const SoilConstants& soil, float dt,
                  const std::vector<int32_t>& candidates, const std::vector<TerrainSample>& samples,
                  const TireElementState* state, std::vector<ElementContact>* contacts) {
  // Lengths of this step: R for every passive element (Eq. 2's neighbours). Kept
  // per thread, so that a step allocates nothing here.
  thread_local std::vector<float> length;
  thread_local WheelFrames frames;
  length.assign(size_t(t.element_count()), float(t.radius));
  frames.Compute(t, w);
  for (size_t k = 0; k < candidates.size(); ++k) {
    length[size_t(candidates[k])] = ElementLength(t, w, frames.Frame(candidates[k]), samples[k]);
  }
  contacts->resize(candidates.size());
  for (size_t k = 0; k < candidates.size(); ++k) {
    const int32_t e = candidates[k];
    (*contacts)[k] = TireElementContact(t, w, soil, dt, e, frames.Frame(e), length.data(), samples[k], state[e]);
  }
}

void FinishTireForces(const TireParameters& t, const std::vector<int32_t>& candidates,
                      const std::vector<ElementContact>& contacts, TireElementState* state,
                      std::vector<SurfaceLoad>* loads, std::vector<int32_t>* load_element, WheelForces* out) {
  // The loads into this thread's room, copied out once (as in TireCandidates).
  thread_local std::vector<SurfaceLoad> found_loads;
  thread_local std::vector<int32_t> found_elements;
  found_loads.clear();
  found_elements.clear();
  WheelForces sums;  // summed here, written once (the callers' results lie side by side)
  const int32_t n = t.element_count();
  const float area = float(t.width / t.rings * t.radius * kTwoPi / t.elements);
  // Every element out of contact starts again (its shear displacement too); the
  // active ones then get their state after the step.
  std::fill(state, state + n, TireElementState());
  double slip_weight = 0;
  for (size_t k = 0; k < candidates.size(); ++k) {
    const ElementContact& c = contacts[k];
    if (!c.active) continue;
    const int32_t e = candidates[k];
    state[e] = c.next;
    for (int a = 0; a < 3; ++a) sums.force[a] += c.tire[a];
    sums.moment[0] += c.rel[1] * c.tire[2] - c.rel[2] * c.tire[1];
    sums.moment[1] += c.rel[2] * c.tire[0] - c.rel[0] * c.tire[2];
    sums.moment[2] += c.rel[0] * c.tire[1] - c.rel[1] * c.tire[0];
    sums.contacts += 1;
    sums.contact_area += area;
    sums.slip_velocity += double(c.slip_speed) * c.pressing;
    slip_weight += c.pressing;
    found_loads.push_back(c.load);
    found_elements.push_back(e);
  }
  if (slip_weight > 0) sums.slip_velocity /= slip_weight;
  *out = sums;
  loads->assign(found_loads.begin(), found_loads.end());
  load_element->assign(found_elements.begin(), found_elements.end());
}

void AddBulldozingResistance(const SurfaceLoad& L, float bulldozing_force, WheelForces* forces) {
  const float push = std::hypot(L.bulldoze_x, L.bulldoze_y);
  if (!(bulldozing_force > 0 && push > 0)) return;
  forces->force[0] -= bulldozing_force * L.bulldoze_x / push;
  forces->force[1] -= bulldozing_force * L.bulldoze_y / push;
}

void TireForces(const TireParameters& t, const WheelState& w, const SoilConstants& soil, float dt,
                const std::vector<int32_t>& candidates, const std::vector<TerrainSample>& samples,
                TireElementState* state, std::vector<SurfaceLoad>* loads, std::vector<int32_t>* load_element,
                WheelForces* out) {
  std::vector<ElementContact> contacts;
  TireContacts(t, w, soil, dt, candidates, samples, state, &contacts);
  FinishTireForces(t, candidates, contacts, state, loads, load_element, out);
}

}  // namespace vtim
