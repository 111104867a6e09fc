// StepWheels on the CPU: the activity array of each tire, the deformed terrain under
// its candidate elements (one batched query for all wheels), the tire forces, one
// soil step for all wheels' loads, and the spindle forces with the soil's
// bulldozing resistance.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <thread>

#include "vtim/cache/cpu_engine.h"

namespace vtim {
namespace {

// Tires of this many elements in all (the paper's 8 x 10,800) get a thread per wheel
// for their activity arrays and forces; small ones (a car's 4 x 864) stay on one.
constexpr size_t kThreadedElements = 16384;

// f(w) for every wheel: on a thread each when `threaded`; wheels share only inputs.
template <typename F>
void ForEachWheel(size_t wheels, bool threaded, F&& f) {
  if (!threaded || wheels < 2) {
    for (size_t w = 0; w < wheels; ++w) f(w);
    return;
  }
  std::vector<std::thread> pool;
  for (size_t w = 1; w < wheels; ++w) pool.emplace_back([&f, w] { f(w); });
  f(0);
  for (std::thread& th : pool) th.join();
}

}  // namespace

Status CpuEngine::StepWheels(uint32_t terrain, std::vector<WheelInput>& wheels, float dt,
                             std::vector<WheelResult>* out, ApplyResult* soil) {
  StatusOr<TerrainInfo> found = TerrainById(terrain);
  if (!found.ok()) return found.status();
  const TerrainInfo& t = *found;
  if (!(dt > 0 && dt <= 10.0f)) return Status::InvalidArgument("dt must be in (0, 10] s");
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
  }
  std::lock_guard<std::mutex> step(step_mu_);
  VTIM_RETURN_IF_ERROR(StepsAllowed());
  const auto t_surface = std::chrono::steady_clock::now();
  out->assign(wheels.size(), WheelResult());
  // 1. The activity array: a height bound under each wheel from one query at its
  //    centre (deformed surface, plus a third of the radius for relief under the tire).
  std::vector<double> cx, cy;
  for (const WheelInput& in : wheels) {
    cx.push_back(std::clamp(in.state.center[0], 0.0, t.grid.width()));
    cy.push_back(std::clamp(in.state.center[1], 0.0, t.grid.height()));
  }
  QueryResult centre;
  VTIM_RETURN_IF_ERROR(QueryLocal(t, cx.data(), cy.data(), cx.size(), kQueryHeight | kQueryUscs, true, &centre));
  std::vector<std::vector<int32_t>> candidates(wheels.size());
  std::vector<std::vector<double>> cand_x(wheels.size()), cand_y(wheels.size());
  size_t elements = 0;
  for (const WheelInput& in : wheels) elements += size_t(in.tire->element_count());
  ForEachWheel(wheels.size(), elements >= kThreadedElements, [&](size_t w) {
    const double highest = centre.height[w] - t.grid.z_reference + wheels[w].tire->radius / 3.0;
    TireCandidates(*wheels[w].tire, wheels[w].state, highest, &candidates[w], &cand_x[w], &cand_y[w]);
  });
  std::vector<double> qx, qy;
  std::vector<size_t> first(wheels.size());
  for (size_t w = 0; w < wheels.size(); ++w) {
    first[w] = qx.size();
    for (size_t k = 0; k < cand_x[w].size(); ++k) {
      qx.push_back(std::clamp(cand_x[w][k], 0.0, t.grid.width()));
      qy.push_back(std::clamp(cand_y[w][k], 0.0, t.grid.height()));
    }
    (*out)[w].queried = int32_t(cand_x[w].size());
  }
  // 2. The deformed surface under every candidate of every wheel, in one query.
  QueryResult under;
  if (!qx.empty()) VTIM_RETURN_IF_ERROR(QueryLocal(t, qx.data(), qy.data(), qx.size(), kQueryHeight | kQueryNormal, true, &under));
  const auto t_tire = std::chrono::steady_clock::now();
  // 3. Tire forces and the soil loads of all wheels.
  const SoilModel* model = nullptr;
  {
    std::lock_guard<std::mutex> lock(soil_mu_);
    StatusOr<const SoilModel*> m = ModelFor(terrain);
    if (!m.ok()) return m.status();
    model = *m;
  }
  // Each wheel's contacts (on the device where the engine has one), then its forces,
  // loads and element state, on a thread per wheel where the tires are large.
  const bool threaded = elements >= kThreadedElements;
  std::vector<std::vector<TerrainSample>> samples(wheels.size());
  std::vector<TireContactJob> jobs(wheels.size());
  ForEachWheel(wheels.size(), threaded, [&](size_t w) {
    samples[w].resize(candidates[w].size());
    for (size_t k = 0; k < samples[w].size(); ++k) {
      const size_t q = first[w] + k;
      TerrainSample& s = samples[w][k];
      s.height = float(under.height[q] - t.grid.z_reference);
      s.normal[0] = under.normal_x[q];
      s.normal[1] = under.normal_y[q];
      s.normal[2] = under.normal_z[q];
    }
    TireContactJob& j = jobs[w];
    j.tire = wheels[w].tire;
    j.state = &wheels[w].state;
    j.soil = model->constants[centre.uscs[w] < kUscsCount ? centre.uscs[w] : 0];
    j.candidates = &candidates[w];
    j.samples = &samples[w];
    j.elements = wheels[w].elements->data();
  });
  std::vector<std::vector<ElementContact>> contacts;
  VTIM_RETURN_IF_ERROR(ComputeTireContacts(jobs, dt, threaded, &contacts));
  std::vector<std::vector<SurfaceLoad>> wheel_loads(wheels.size());
  ForEachWheel(wheels.size(), threaded, [&](size_t w) {
    std::vector<int32_t> element;
    FinishTireForces(*wheels[w].tire, candidates[w], contacts[w], wheels[w].elements->data(), &wheel_loads[w], &element,
                     &(*out)[w].forces);
  });
  std::vector<SurfaceLoad> loads;
  std::vector<size_t> owner;
  for (size_t w = 0; w < wheels.size(); ++w) {
    for (SurfaceLoad& L : wheel_loads[w]) {
      L.x = std::clamp(L.x, 0.0f, float(t.grid.width()));
      L.y = std::clamp(L.y, 0.0f, float(t.grid.height()));
      loads.push_back(L);
      owner.push_back(w);
    }
  }
  {
    const auto t_done = std::chrono::steady_clock::now();
    std::lock_guard<std::mutex> lock(soil_mu_);
    soil_stats_.phases.surface += std::chrono::duration<double>(t_tire - t_surface).count();
    soil_stats_.phases.tire += std::chrono::duration<double>(t_done - t_tire).count();
  }
  // 4. One soil step for all of them.
  VTIM_RETURN_IF_ERROR(ApplyLoadsLocked(t, loads, dt, soil));
  // 5. Per wheel: sinkage, energy, and the bulldozing resistance against its sideways motion.
  for (size_t k = 0; k < loads.size(); ++k) {
    WheelResult& r = (*out)[owner[k]];
    const LoadResponse& resp = soil->loads[k];
    r.sinkage = std::max(r.sinkage, double(resp.sinkage));
    r.energy += resp.vertical_energy + resp.horizontal_energy;
    const float push = std::hypot(loads[k].bulldoze_x, loads[k].bulldoze_y);
    if (resp.bulldozing_force > 0 && push > 0) {
      r.forces.force[0] -= resp.bulldozing_force * loads[k].bulldoze_x / push;
      r.forces.force[1] -= resp.bulldozing_force * loads[k].bulldoze_y / push;
    }
  }
  for (WheelResult& r : *out) r.power = r.energy / dt;
  return Status::Ok();
}

Status CpuEngine::ComputeTireContacts(const std::vector<TireContactJob>& jobs, float dt, bool threaded,
                                      std::vector<std::vector<ElementContact>>* out) {
  out->resize(jobs.size());
  ForEachWheel(jobs.size(), threaded, [&](size_t w) {
    const TireContactJob& j = jobs[w];
    TireContacts(*j.tire, *j.state, j.soil, dt, *j.candidates, *j.samples, j.elements, &(*out)[w]);
  });
  return Status::Ok();
}

}  // namespace vtim
