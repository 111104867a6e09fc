// StepWheels: the activity array of each tire, the deformed terrain under its
// candidate elements (one batched query for all wheels), the tire contacts (on the
// backend), the forces and loads, one soil step for all wheels' loads, and the
// spindle forces with the soil's bulldozing resistance. The wheels' element state
// is written only once the soil step has succeeded: a refused step leaves it as it was.
//
// Requests that arrive together (from several sessions) are batched: one caller
// leads, and runs the batch in arrival order in as few backend passes as the ground
// allows. A request joins the pass under way when its tire stage read no soil
// column, and its regions touch none, that an earlier request of the pass writes;
// then the result is that of the requests applied one at a time in that order, and
// they are numbered so. Otherwise it starts the next pass.
#include <algorithm>
#include <chrono>
#include <cmath>

#include "vtim/cache/step_trace.h"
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
                                 std::vector<WheelResult>* out, ApplyResult* soil, const StepTag* tag) {
  StatusOr<TerrainInfo> found = TerrainById(terrain);
  if (!found.ok()) return found.status();
  const TerrainInfo& t = *found;
  VTIM_RETURN_IF_ERROR(ValidateDt(dt));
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
  WheelStep me;
  me.terrain = &t;
  me.wheels = &wheels;
  me.dt = dt;
  me.out = out;
  me.soil = soil;
  me.tag = tag;
  std::unique_lock<std::mutex> lock(batch_mu_);
  pending_.push_back(&me);
  // A leader waiting out its batch window goes as soon as the batch is full.
  if (leading_ && pending_.size() >= options_.max_batch_steps) batch_cv_.notify_all();
  while (!me.done) {
    if (leading_) {
      batch_cv_.wait(lock);
      continue;
    }
    // This caller leads the next batch: what arrived while the last one ran (and,
    // with a batch window, for that long more).
    leading_ = true;
    if (options_.batch_window_us > 0) {
      batch_cv_.wait_for(lock, std::chrono::microseconds(options_.batch_window_us),
                         [&] { return pending_.size() >= options_.max_batch_steps; });
    }
    const size_t n = std::min<size_t>(pending_.size(), options_.max_batch_steps);
    std::vector<WheelStep*> batch(pending_.begin(), pending_.begin() + std::ptrdiff_t(n));
    pending_.erase(pending_.begin(), pending_.begin() + std::ptrdiff_t(n));
    lock.unlock();
    // Whatever happens in the batch, its requests are answered and another caller
    // may lead the next one.
    struct Answer {
      TerrainEngine* e;
      std::unique_lock<std::mutex>* lock;
      const std::vector<WheelStep*>* batch;
      ~Answer() {
        lock->lock();
        for (WheelStep* s : *batch) s->done = true;
        e->leading_ = false;
        e->batch_cv_.notify_all();
      }
    } answer{this, &lock, &batch};
    RunWheelSteps(batch);
  }
  return me.status;
}

void TerrainEngine::RunWheelSteps(const std::vector<WheelStep*>& batch) {
  std::lock_guard<std::mutex> step(step_mu_);
  using Clock = std::chrono::steady_clock;
  StepPhaseTimes phases;
  if (step_.wheels.size() < batch.size()) step_.wheels.resize(batch.size());
  std::vector<SoilPassStep> pass;
  std::vector<size_t> members;  // the batch's requests in the pass
  std::vector<TireContactJob>& jobs = step_.jobs;
  std::vector<std::vector<ElementContact>>& contacts = step_.contacts;
  size_t next = 0;
  while (next < batch.size()) {
    // Before each pass, as before each step: a failed write (a pass's eviction may
    // have failed one) refuses what is left.
    if (Status allowed = StepsAllowed(); !allowed.ok()) {
      for (size_t k = next; k < batch.size(); ++k) batch[k]->status = allowed;
      break;
    }
    // 1. A pass: requests from `next` on, of one terrain and one dt, whose reach is
    //    apart from every earlier one's; each one's surface stage on the committed state.
    members.clear();
    const WheelStep& first = *batch[next];
    size_t end = next;
    for (; end < batch.size(); ++end) {
      WheelStep& s = *batch[end];
      if (s.terrain->grid.terrain != first.terrain->grid.terrain || s.dt != first.dt) break;
      WheelStage& stage = step_.wheels[end];
      s.status = SurfaceStage(s, &stage, &phases);
      if (!s.status.ok()) {
        s.out->clear();
        continue;  // refused alone: it changed nothing
      }
      bool apart = true;
      for (size_t m : members) apart = apart && !stage.reach.Touches(step_.wheels[m].reach);
      if (!apart) break;  // it starts the next pass, from the ground this one leaves
      members.push_back(end);
    }
    // 2. Every member's contacts in one call of the backend.
    const Clock::time_point t_tire = Clock::now();
    jobs.clear();
    for (size_t m : members) jobs.insert(jobs.end(), step_.wheels[m].jobs.begin(), step_.wheels[m].jobs.end());
    StepTraceSpan contacts_span("tire.contacts");
    const Status touched = jobs.empty() ? Status::Ok() : backend_->TireContacts(jobs, first.dt, &contacts);
    contacts_span.End();
    size_t at = 0;
    for (size_t m : members) {
      WheelStage& stage = step_.wheels[m];
      stage.contacts.resize(stage.jobs.size());
      for (size_t w = 0; w < stage.jobs.size() && touched.ok(); ++w) stage.contacts[w].swap(contacts[at + w]);
      at += stage.jobs.size();
    }
    // 3. Each member's forces, loads and regions. A region lies inside its request's
    //    reach (the loads lie between the wheels and their candidates); a request
    //    whose regions would not is put off to the next pass, with every request
    //    after it, so that the order stays.
    pass.clear();
    std::vector<size_t> stepping;  // the members with a soil step in this pass
    size_t included = 0;
    for (; included < members.size(); ++included) {
      WheelStep& s = *batch[members[included]];
      WheelStage& stage = step_.wheels[members[included]];
      SoilPassStep soil;
      s.status = touched;
      if (s.status.ok()) {
        StepTraceSpan forces("tire.forces");
        ForceStage(s, &stage);
        forces.End();
        StepTraceSpan plan("tire.plan");
        s.status = PlanSoil(*s.terrain, stage.loads, s.dt, &soil.plans, &phases);
      }
      if (!s.status.ok()) {
        s.out->clear();  // refused alone: it changed nothing
        continue;
      }
      bool inside = true;
      for (const StepPlan& p : soil.plans) {
        inside = inside && stage.reach.I0 <= p.I0 && p.I1 <= stage.reach.I1 && stage.reach.J0 <= p.J0 &&
                 p.J1 <= stage.reach.J1;
      }
      // Outside its reach it may touch a later member's ground: it is the last of
      // this pass (the first always goes: nothing before it in the pass to touch).
      const bool last = !inside;
      if (last && !pass.empty()) break;
      soil.loads = &stage.loads;
      soil.out = s.soil;
      soil.tag = s.tag;
      pass.push_back(std::move(soil));
      stepping.push_back(members[included]);
      if (last) {
        ++included;
        break;
      }
    }
    phases.tire += std::chrono::duration<double>(Clock::now() - t_tire).count();
    next = included < members.size() ? members[included] : end;
    if (pass.empty()) continue;
    // 4. One soil pass for them all.
    bool committing = false;
    Status applied = RunSoilPass(*first.terrain, first.dt, pass, &phases, &committing);
    if (!applied.ok() && pass.size() > 1 && !committing) {
      // Whose was it? Each alone then (a failed pass changed nothing, and they are
      // on separate ground), so that only the one that fails is refused.
      for (size_t m = 0; m < pass.size(); ++m) {
        std::vector<SoilPassStep> one = {std::move(pass[m])};
        batch[stepping[m]]->status = RunSoilPass(*first.terrain, first.dt, one, &phases);
      }
    } else {
      for (size_t m : stepping) batch[m]->status = applied;
    }
    StepTraceSpan finish("wheels.finish");
    for (size_t m : stepping) {
      WheelStep& s = *batch[m];
      if (s.status.ok()) {
        FinishWheels(s, step_.wheels[m]);
      } else {
        s.out->clear();
      }
    }
  }
  std::lock_guard<std::mutex> lock(soil_mu_);
  soil_stats_.phases += phases;
}

Status TerrainEngine::SurfaceStage(WheelStep& step, WheelStage* stage, StepPhaseTimes* phases) {
  const TerrainInfo& t = *step.terrain;
  std::vector<WheelInput>& wheels = *step.wheels;
  using Clock = std::chrono::steady_clock;
  const Clock::time_point t_surface = Clock::now();
  const size_t W = wheels.size();
  size_t elements = 0;
  for (const WheelInput& in : wheels) elements += in.elements->size();
  const bool pooled = elements >= kPooledElements;
  WheelStage& k = *stage;
  k.candidates.resize(W);
  k.cand_x.resize(W);
  k.cand_y.resize(W);
  k.samples.resize(W);
  k.wheel_loads.resize(W);
  k.load_element.resize(W);
  k.elements.resize(W);
  step.out->assign(W, WheelResult());
  // 1. The activity array: a height bound under each wheel from one query at its
  //    centre (the deformed surface).
  std::vector<double> cx(W), cy(W);
  for (size_t w = 0; w < W; ++w) {
    cx[w] = std::clamp(wheels[w].state.center[0], 0.0, t.grid.width());
    cy[w] = std::clamp(wheels[w].state.center[1], 0.0, t.grid.height());
  }
  QueryResult& centre = k.centre;
  StepTraceSpan centre_span("surface.centre");
  VTIM_RETURN_IF_ERROR(QueryLocal(t, cx.data(), cy.data(), W, kQueryHeight | kQueryUscs, true, &centre));
  centre_span.End();
  StepTraceSpan candidates_span("surface.candidates");
  ForEachWheel(pool_.get(), W, pooled, [&](size_t w) {
    const double highest = ActivityHeightBound(*wheels[w].tire, centre.height[w] - t.grid.z_reference);
    TireCandidates(*wheels[w].tire, wheels[w].state, highest, &k.candidates[w], &k.cand_x[w], &k.cand_y[w]);
  });
  candidates_span.End();
  StepTraceSpan points_span("surface.points");
  std::vector<double>& qx = k.query_x;
  std::vector<double>& qy = k.query_y;
  qx.clear();
  qy.clear();
  std::vector<size_t> first(W);
  for (size_t w = 0; w < W; ++w) {
    first[w] = qx.size();
    for (size_t c = 0; c < k.cand_x[w].size(); ++c) {
      qx.push_back(std::clamp(k.cand_x[w][c], 0.0, t.grid.width()));
      qy.push_back(std::clamp(k.cand_y[w][c], 0.0, t.grid.height()));
    }
    (*step.out)[w].queried = int32_t(k.cand_x[w].size());
  }
  // The soil columns these queries read (the four around each point, with two of
  // slack each way) and the loads' regions can reach.
  double x0 = 1e300, x1 = -1e300, y0 = 1e300, y1 = -1e300;
  for (size_t i = 0; i < W; ++i) {
    x0 = std::min(x0, cx[i]), x1 = std::max(x1, cx[i]), y0 = std::min(y0, cy[i]), y1 = std::max(y1, cy[i]);
  }
  for (size_t i = 0; i < qx.size(); ++i) {
    x0 = std::min(x0, qx[i]), x1 = std::max(x1, qx[i]), y0 = std::min(y0, qy[i]), y1 = std::max(y1, qy[i]);
  }
  k.reach = ColumnBox();
  if (W > 0 && t.soil_grid_spacing > 0) {
    const double s = t.soil_grid_spacing;
    // A region is its loads' box widened by the margin, and the loads lie between
    // the wheels and their candidates (PlanRegion: floor((x -+ margin) / s)).
    const int64_t m = 2 + int64_t(std::ceil(std::min(options_.region_margin, t.soil_depth()) / s)) + 1;
    k.reach = ColumnBox{int64_t(std::floor(x0 / s)) - m, int64_t(std::floor(x1 / s)) + m,
                        int64_t(std::floor(y0 / s)) - m, int64_t(std::floor(y1 / s)) + m};
  }
  // 2. The deformed surface under every candidate of every wheel, in one query.
  points_span.End();
  QueryResult& under = k.under;
  StepTraceSpan query_span("surface.query");
  if (!qx.empty()) {
    VTIM_RETURN_IF_ERROR(QueryLocal(t, qx.data(), qy.data(), qx.size(), kQueryHeight | kQueryNormal, true, &under));
  }
  query_span.End();
  phases->surface += std::chrono::duration<double>(Clock::now() - t_surface).count();
  // 3. Each wheel's contact job for the backend.
  StepTraceSpan jobs_span("wheels.jobs");
  const SoilModel* model = nullptr;
  {
    std::lock_guard<std::mutex> lock(soil_mu_);
    StatusOr<const SoilModel*> m = ModelFor(t.grid.terrain);
    if (!m.ok()) return m.status();
    model = *m;
  }
  k.jobs.resize(W);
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
    TireContactJob& j = k.jobs[w];
    j.tire = wheels[w].tire;
    j.state = &wheels[w].state;
    j.soil = model->constants[centre.uscs[w] < kUscsCount ? centre.uscs[w] : 0];
    j.candidates = &k.candidates[w];
    j.samples = &samples;
    j.elements = wheels[w].elements->data();
  });
  return Status::Ok();
}

void TerrainEngine::ForceStage(WheelStep& step, WheelStage* stage) {
  const TerrainInfo& t = *step.terrain;
  std::vector<WheelInput>& wheels = *step.wheels;
  WheelStage& k = *stage;
  const size_t W = wheels.size();
  size_t elements = 0;
  for (const WheelInput& in : wheels) elements += in.elements->size();
  ForEachWheel(pool_.get(), W, elements >= kPooledElements, [&](size_t w) {
    k.elements[w].resize(wheels[w].elements->size());
    FinishTireForces(*wheels[w].tire, k.candidates[w], k.contacts[w], k.elements[w].data(), &k.wheel_loads[w],
                     &k.load_element[w], &(*step.out)[w].forces);
  });
  k.loads.clear();
  k.owner.clear();
  for (size_t w = 0; w < W; ++w) {
    for (SurfaceLoad& L : k.wheel_loads[w]) {
      L.x = std::clamp(L.x, 0.0f, float(t.grid.width()));
      L.y = std::clamp(L.y, 0.0f, float(t.grid.height()));
      k.loads.push_back(L);
      k.owner.push_back(w);
    }
  }
}

void TerrainEngine::FinishWheels(WheelStep& step, WheelStage& k) {
  std::vector<WheelInput>& wheels = *step.wheels;
  for (size_t w = 0; w < wheels.size(); ++w) wheels[w].elements->swap(k.elements[w]);
  // Per wheel: sinkage, energy, and the bulldozing resistance against its sideways motion.
  for (size_t i = 0; i < k.loads.size(); ++i) {
    WheelResult& r = (*step.out)[k.owner[i]];
    const LoadResponse& resp = step.soil->loads[i];
    r.sinkage = std::max(r.sinkage, double(resp.sinkage));
    r.energy += resp.vertical_energy + resp.horizontal_energy;
    AddBulldozingResistance(k.loads[i], resp.bulldozing_force, &r.forces);
  }
  for (WheelResult& r : *step.out) r.power = r.energy / step.dt;
}

}  // namespace vtim
