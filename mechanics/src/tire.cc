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

void TireCandidates(const TireParameters& t, const WheelState& w, double highest, std::vector<int32_t>* index,
                    std::vector<double>* x, std::vector<double>* y) {
  index->clear();
  x->clear();
  y->clear();
  for (int32_t e = 0; e < t.element_count(); ++e) {
    const TireElementFrame f = ElementFrame(t, w, e);
    if (f.dir[2] > -kCandidateCos) continue;
    const double end_z = w.center[2] + f.hub[2] + t.radius * f.dir[2];
    if (end_z >= highest) continue;
    index->push_back(e);
    x->push_back(w.center[0] + f.hub[0] + t.radius * f.dir[0]);
    y->push_back(w.center[1] + f.hub[1] + t.radius * f.dir[1]);
  }
}

void TireContacts(const TireParameters& t, const WheelState& w, const SoilConstants& soil, float dt,
                  const std::vector<int32_t>& candidates, const std::vector<TerrainSample>& samples,
                  const TireElementState* state, std::vector<ElementContact>* contacts) {
  // Lengths of this step: R for every passive element (Eq. 2's neighbours).
  std::vector<float> length(size_t(t.element_count()), float(t.radius));
  std::vector<TireElementFrame> frames(candidates.size());
  for (size_t k = 0; k < candidates.size(); ++k) {
    frames[k] = ElementFrame(t, w, candidates[k]);
    length[size_t(candidates[k])] = ElementLength(t, w, frames[k], samples[k]);
  }
  contacts->resize(candidates.size());
  for (size_t k = 0; k < candidates.size(); ++k) {
    const int32_t e = candidates[k];
    (*contacts)[k] = TireElementContact(t, w, soil, dt, e, frames[k], length.data(), samples[k], state[e]);
  }
}

void FinishTireForces(const TireParameters& t, const std::vector<int32_t>& candidates,
                      const std::vector<ElementContact>& contacts, TireElementState* state,
                      std::vector<SurfaceLoad>* loads, std::vector<int32_t>* load_element, WheelForces* out) {
  *out = WheelForces();
  loads->clear();
  load_element->clear();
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
    for (int a = 0; a < 3; ++a) out->force[a] += c.tire[a];
    out->moment[0] += c.rel[1] * c.tire[2] - c.rel[2] * c.tire[1];
    out->moment[1] += c.rel[2] * c.tire[0] - c.rel[0] * c.tire[2];
    out->moment[2] += c.rel[0] * c.tire[1] - c.rel[1] * c.tire[0];
    out->contacts += 1;
    out->contact_area += area;
    out->slip_velocity += double(c.slip_speed) * c.pressing;
    slip_weight += c.pressing;
    loads->push_back(c.load);
    load_element->push_back(e);
  }
  if (slip_weight > 0) out->slip_velocity /= slip_weight;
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
