// StepWheels: the activity array of each tire, the deformed terrain under its
// candidate elements (one batched query for all wheels), the tire contacts (on the
// backend), the forces and loads, one soil step for all wheels' loads, and the
// spindle forces with the soil's bulldozing resistance. The wheels' element state
// is written only once the soil step has succeeded: a refused step leaves it as it was.
#include <algorithm>
#include <chrono>
#include <cmath>

#include "vtim/cache/terrain_engine.h"

namespace vtim {
namespace {

// Tires of this many elements in all (the paper's 8 x 10,800) run their activity
// arrays and forces on the pool, a wheel a task; small ones (a car's 4 x 864) on
// the calling thread, where handing them out would cost more.
constexpr size_t kPooledElements = 16384;

template <typename F>
void ForEachWheel(ThreadPool* pool, size_t wheels, bool pooled, F&& f) {
  if (!pooled || wheels < 2) {
    for (size_t w = 0; w < wheels; ++w) f(w);
    return;
  }
  pool->ParallelFor(wheels, [&](size_t w, int) { f(w); });
}

}  // namespace

Status TerrainEngine::StepWheels(uint32_t terrain, std::vector<WheelInput>& wheels, float dt,
                                 std::vector<WheelResult>* out, ApplyResult* soil) {
  StatusOr<TerrainInfo> found = TerrainById(terrain);
  if (!found.ok()) return found.status();
  const TerrainInfo& t = *found;
  VTIM_RETURN_IF_ERROR(ValidateDt(dt));
  size_t elements = 0;
  for (size_t w = 0; w < wheels.size(); ++w) {
    const WheelInput& in = wheels[w];
    const std::string at = "wheels[" + std::to_string(w) + "]";
    if (!in.tire || !in.elements || in.elements->size() != size_t(in.tire->element_count())) {
      return Status::InvalidArgument(at + ": no tire or element state");
    }
    const double* c = in.state.center;
    const double R = in.tire->radius;
    if (!(c[0] >= -R && c[1] >= -R && c[0] <= t.grid.width() + R && c[1] <= t.grid.height() + R)) {
      return Status::OutOfRange(at + ": the wheel centre is outside terrain '" + t.name + "'");
    }
    elements += in.elements->size();
  }
  std::lock_guard<std::mutex> step(step_mu_);
  VTIM_RETURN_IF_ERROR(StepsAllowed());
  using Clock = std::chrono::steady_clock;
  StepPhaseTimes phases;
  const Clock::time_point t_surface = Clock::now();
  const size_t W = wheels.size();
  const bool pooled = elements >= kPooledElements;
  StepScratch& k = step_;
  k.candidates.resize(W);
  k.cand_x.resize(W);
  k.cand_y.resize(W);
  k.samples.resize(W);
  k.wheel_loads.resize(W);
  k.load_element.resize(W);
  k.elements.resize(W);
  out->assign(W, WheelResult());
  // 1. The activity array: a height bound under each wheel from one query at its
  //    centre (the deformed surface).
  std::vector<double> cx(W), cy(W);
  for (size_t w = 0; w < W; ++w) {
    cx[w] = std::clamp(wheels[w].state.center[0], 0.0, t.grid.width());
    cy[w] = std::clamp(wheels[w].state.center[1], 0.0, t.grid.height());
  }
  QueryResult centre;
  VTIM_RETURN_IF_ERROR(QueryLocal(t, cx.data(), cy.data(), W, kQueryHeight | kQueryUscs, true, &centre));
  ForEachWheel(pool_.get(), W, pooled, [&](size_t w) {
    const double highest = ActivityHeightBound(*wheels[w].tire, centre.height[w] - t.grid.z_reference);
    TireCandidates(*wheels[w].tire, wheels[w].state, highest, &k.candidates[w], &k.cand_x[w], &k.cand_y[w]);
  });
  std::vector<double> qx, qy;
  std::vector<size_t> first(W);
  for (size_t w = 0; w < W; ++w) {
    first[w] = qx.size();
    for (size_t c = 0; c < k.cand_x[w].size(); ++c) {
      qx.push_back(std::clamp(k.cand_x[w][c], 0.0, t.grid.width()));
      qy.push_back(std::clamp(k.cand_y[w][c], 0.0, t.grid.height()));
    }
    (*out)[w].queried = int32_t(k.cand_x[w].size());
  }
  // 2. The deformed surface under every candidate of every wheel, in one query.
  QueryResult under;
  if (!qx.empty()) {
    VTIM_RETURN_IF_ERROR(QueryLocal(t, qx.data(), qy.data(), qx.size(), kQueryHeight | kQueryNormal, true, &under));
  }
  const Clock::time_point t_tire = Clock::now();
  phases.surface += std::chrono::duration<double>(t_tire - t_surface).count();
  // 3. Each wheel's contacts (on the backend), then its forces, loads and its element
  //    state after the step (into the step's scratch).
  const SoilModel* model = nullptr;
  {
    std::lock_guard<std::mutex> lock(soil_mu_);
    StatusOr<const SoilModel*> m = ModelFor(terrain);
    if (!m.ok()) return m.status();
    model = *m;
  }
  std::vector<TireContactJob> jobs(W);
  ForEachWheel(pool_.get(), W, pooled, [&](size_t w) {
    std::vector<TerrainSample>& samples = k.samples[w];
    samples.resize(k.candidates[w].size());
    for (size_t c = 0; c < samples.size(); ++c) {
      const size_t q = first[w] + c;
      TerrainSample& s = samples[c];
      s.height = float(under.height[q] - t.grid.z_reference);
      s.normal[0] = under.normal_x[q];
      s.normal[1] = under.normal_y[q];
      s.normal[2] = under.normal_z[q];
    }
    TireContactJob& j = jobs[w];
    j.tire = wheels[w].tire;
    j.state = &wheels[w].state;
    j.soil = model->constants[centre.uscs[w] < kUscsCount ? centre.uscs[w] : 0];
    j.candidates = &k.candidates[w];
    j.samples = &samples;
    j.elements = wheels[w].elements->data();
  });
  VTIM_RETURN_IF_ERROR(backend_->TireContacts(jobs, dt, &k.contacts));
  ForEachWheel(pool_.get(), W, pooled, [&](size_t w) {
    k.elements[w].resize(wheels[w].elements->size());
    FinishTireForces(*wheels[w].tire, k.candidates[w], k.contacts[w], k.elements[w].data(), &k.wheel_loads[w],
                     &k.load_element[w], &(*out)[w].forces);
  });
  std::vector<SurfaceLoad> loads;
  std::vector<size_t> owner;
  for (size_t w = 0; w < W; ++w) {
    for (SurfaceLoad& L : k.wheel_loads[w]) {
      L.x = std::clamp(L.x, 0.0f, float(t.grid.width()));
      L.y = std::clamp(L.y, 0.0f, float(t.grid.height()));
      loads.push_back(L);
      owner.push_back(w);
    }
  }
  phases.tire += std::chrono::duration<double>(Clock::now() - t_tire).count();
  // 4. One soil step for all of them; only when it succeeded is the step the wheels'.
  Status stepped = StepSoil(t, loads, dt, soil, &phases);
  {
    std::lock_guard<std::mutex> lock(soil_mu_);
    soil_stats_.phases += phases;
  }
  if (!stepped.ok()) {
    out->clear();
    return stepped;
  }
  for (size_t w = 0; w < W; ++w) wheels[w].elements->swap(k.elements[w]);
  // 5. Per wheel: sinkage, energy, and the bulldozing resistance against its sideways motion.
  for (size_t i = 0; i < loads.size(); ++i) {
    WheelResult& r = (*out)[owner[i]];
    const LoadResponse& resp = soil->loads[i];
    r.sinkage = std::max(r.sinkage, double(resp.sinkage));
    r.energy += resp.vertical_energy + resp.horizontal_energy;
    AddBulldozingResistance(loads[i], resp.bulldozing_force, &r.forces);
  }
  for (WheelResult& r : *out) r.power = r.energy / dt;
  return Status::Ok();
}

}  // namespace vtim
