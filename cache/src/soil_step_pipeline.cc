// The soil step: the loads grouped into regions, each region gathered from its soil
// tiles, the backend's vertical and contact stages, the totals, and the commit of
// every region into its tiles once all of them succeeded. Queries and ReadRegion
// are served from the committed tiles while the backend computes (the soil lock is
// released then).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>
#include <unordered_map>

#include "soil_grid.h"
#include "vtim/cache/step_trace.h"
#include "vtim/cache/terrain_engine.h"

namespace vtim {
namespace {

std::string Where(size_t i, const SurfaceLoad& L) {
  std::ostringstream m;
  m << "loads[" << i << "] at local (" << L.x << ", " << L.y << ")";
  return m.str();
}

// The largest float not above v (v >= 0): a clamped load stays inside the rectangle.
float FloatAtMost(double v) {
  const float f = float(v);
  return double(f) > v ? std::nextafter(f, 0.0f) : f;
}

}  // namespace

Status TerrainEngine::ApplyLoads(uint32_t terrain, const std::vector<SurfaceLoad>& loads, float dt, ApplyResult* out,
                                 const StepTag* tag) {
  StatusOr<TerrainInfo> info = TerrainById(terrain);
  if (!info.ok()) return info.status();
  std::lock_guard<std::mutex> step(step_mu_);
  VTIM_RETURN_IF_ERROR(StepsAllowed());
  StepPhaseTimes phases;
  Status s = StepSoil(*info, loads, dt, out, &phases, tag);
  std::lock_guard<std::mutex> lock(soil_mu_);
  soil_stats_.phases += phases;
  return s;
}

Status TerrainEngine::StepSoil(const TerrainInfo& t, const std::vector<SurfaceLoad>& loads, float dt, ApplyResult* out,
                               StepPhaseTimes* phases, const StepTag* tag) {
  *out = ApplyResult();
  // A load in the edge margin (a DEM's outer half pixel) acts where that ground is
  // answered from: the nearest point of the nodes' rectangle, as queries there are
  // (TerrainGrid). Loads inside are untouched.
  std::vector<SurfaceLoad> at_edge;
  const std::vector<SurfaceLoad>* use = &loads;
  const TerrainGrid& g = t.grid;
  for (size_t i = 0; i < loads.size(); ++i) {
    const SurfaceLoad& L = loads[i];
    if (g.ContainsLocal(L.x, L.y) || !g.ContainsServed(L.x, L.y)) continue;
    if (at_edge.empty()) at_edge = loads;
    at_edge[i].x = std::clamp(L.x, 0.0f, FloatAtMost(g.width()));
    at_edge[i].y = std::clamp(L.y, 0.0f, FloatAtMost(g.height()));
    use = &at_edge;
  }
  SoilPassStep one;
  one.loads = use;
  one.out = out;
  one.tag = tag;
  VTIM_RETURN_IF_ERROR(PlanSoil(t, *use, dt, &one.plans, phases));
  std::vector<SoilPassStep> pass = {std::move(one)};
  return RunSoilPass(t, dt, pass, phases);
}

Status TerrainEngine::PlanSoil(const TerrainInfo& t, const std::vector<SurfaceLoad>& loads, float dt,
                               std::vector<StepPlan>* plans, StepPhaseTimes* phases) const {
  plans->clear();
  VTIM_RETURN_IF_ERROR(ValidateLoads(loads, dt));
  for (size_t i = 0; i < loads.size(); ++i) {
    if (!t.grid.ContainsLocal(loads[i].x, loads[i].y)) {
      return Status::OutOfRange(Where(i, loads[i]) + " is outside terrain '" + t.name + "'");
    }
  }
  if (t.layer_thickness.empty() || !(t.soil_grid_spacing > 0) || t.soil_columns_per_tile <= 0) {
    return Status::FailedPrecondition("terrain '" + t.name + "' has no soil grid");
  }
  // Loads farther apart than twice the margin are stepped in separate regions: the
  // stress one group puts on the other's region is neglected (docs/MODEL.md).
  const auto t_plan = std::chrono::steady_clock::now();
  const double margin = std::min(options_.region_margin, t.soil_depth());
  std::vector<std::vector<size_t>> groups = GroupLoads(loads, margin);
  for (const std::vector<size_t>& g : groups) {
    StatusOr<StepPlan> p = PlanRegion(t, loads, g, margin);
    if (!p.ok()) return p.status();
    plans->push_back(*p);
  }
  // Regions must not share (or touch) a column: merge groups whose rectangles would,
  // until none do (a group's box can reach around another's loads).
  for (bool merged = true; merged;) {
    merged = false;
    for (size_t a = 0; a < plans->size() && !merged; ++a) {
      for (size_t b = a + 1; b < plans->size() && !merged; ++b) {
        const StepPlan &p = (*plans)[a], &q = (*plans)[b];
        if (p.I0 > q.I1 + 1 || q.I0 > p.I1 + 1 || p.J0 > q.J1 + 1 || q.J0 > p.J1 + 1) continue;
        std::vector<size_t> both = p.loads;
        both.insert(both.end(), q.loads.begin(), q.loads.end());
        StatusOr<StepPlan> m = PlanRegion(t, loads, both, margin);
        if (!m.ok()) return m.status();
        (*plans)[a] = *m;
        plans->erase(plans->begin() + std::ptrdiff_t(b));
        merged = true;
      }
    }
  }
  phases->plan += std::chrono::duration<double>(std::chrono::steady_clock::now() - t_plan).count();
  return Status::Ok();
}

Status TerrainEngine::RunSoilPass(const TerrainInfo& t, float dt, std::vector<SoilPassStep>& pass,
                                  StepPhaseTimes* phases, bool* committing) {
  if (committing) *committing = false;
  using Clock = std::chrono::steady_clock;
  const auto since = [](Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  // Every step's regions, one after the other: region r belongs to step owner[r].
  std::vector<const StepPlan*> plans;
  std::vector<size_t> owner;
  for (size_t k = 0; k < pass.size(); ++k) {
    *pass[k].out = ApplyResult();
    for (const StepPlan& p : pass[k].plans) {
      plans.push_back(&p);
      owner.push_back(k);
    }
  }

  // 0. The regions' memory, counted before any work: a pass beyond the budget is
  //    refused whole.
  const size_t R = plans.size();
  uint64_t nodes = 0;
  for (const StepPlan* p : plans) {
    nodes += uint64_t(p->I1 - p->I0 + 1) * uint64_t(p->J1 - p->J0 + 1) * uint64_t(t.layer_thickness.size());
  }
  const uint64_t region_bytes = nodes * kRegionBytesPerNode;
  VTIM_RETURN_IF_ERROR(budget_.Reserve(
      region_bytes, "the step's soil regions (" + std::to_string(R) + " regions, " + std::to_string(nodes) + " soil nodes)"));
  MemoryReservation region_memory(&budget_, region_bytes);
  // The regions' buffers keep their room for the next pass, up to kKeptRegionBytes:
  // a larger pass's are given back when it ends.
  struct Shrink {
    std::vector<RegionBuffers>* regions;
    bool large;
    ~Shrink() {
      if (large) std::vector<RegionBuffers>().swap(*regions);
    }
  } shrink{&step_.regions, region_bytes > kKeptRegionBytes};

  // 1. Gather every region's columns from its tiles (created on the first load), in
  //    buffers of the pass's own: a pass that fails leaves every tile as it was.
  const Clock::time_point t_gather = Clock::now();
  std::vector<RegionBuffers>& regions = step_.regions;  // their vectors keep their room
  regions.resize(R);
  step_.steps.resize(R);
  step_.views.resize(R);
  step_.parts.resize(R);
  SoilStepInput in;
  in.regions = &regions;
  in.views = &step_.views;
  in.loads = &step_.parts;
  in.dt = dt;
  in.options.threads = options_.step_threads;
  in.options.cluster_ratio = options_.cluster_ratio;
  in.attempt = ++step_attempt_;
  {
    std::lock_guard<std::mutex> lock(soil_mu_);
    StatusOr<const SoilModel*> model = ModelFor(t.grid.terrain);
    if (!model.ok()) return model.status();
    const double s = t.soil_grid_spacing;
    // A source shared with other servers: the tiles the pass writes become this
    // engine's first (tile_ownership.cc), or the pass is refused whole.
    if (shared_) VTIM_RETURN_IF_ERROR(ClaimPassTiles(t, plans, pass.size()));
    StepTraceSpan tiles_span("gather.tiles");
    for (size_t r = 0; r < R; ++r) VTIM_RETURN_IF_ERROR(GatherRegion(t, *plans[r], &regions[r]));
    tiles_span.End();
    StepTraceSpan columns_span("gather.columns");
    pool_->ParallelFor(R, [&](size_t r, int) { CopyRegionColumns(&regions[r]); });
    columns_span.End();
    for (size_t r = 0; r < R; ++r) {
      RegionBuffers& b = regions[r];
      StepTraceSpan nodes_span("gather.nodes");
      VTIM_RETURN_IF_ERROR(backend_->GatherNodes(in.attempt, &b));
      nodes_span.End();
      const std::vector<SurfaceLoad>& loads = *pass[owner[r]].loads;
      step_.parts[r].clear();
      for (size_t i : plans[r]->loads) step_.parts[r].push_back(loads[i]);
      step_.views[r] = SoilRegionView{b.nx, b.ny, b.layers, float(s), float((b.plan.I0 + 0.5) * s),
                                      float((b.plan.J0 + 0.5) * s), b.thickness.data(),
                                      b.nodes.empty() ? nullptr : b.nodes.data(), b.columns.data(), b.classes.data(),
                                      (*model)->constants.data()};
      step_.steps[r] = RegionStep();
    }
  }
  for (size_t r = 0; r < R; ++r) {
    if (step_.views[r].nodes) VTIM_RETURN_IF_ERROR(CheckRegion(step_.views[r]));  // else checked where they are
  }
  phases->gather += since(t_gather);

  // 2. The backend's stages, without the soil lock: queries and ReadRegion read the
  //    tiles, which no stage changes.
  const Clock::time_point t_vertical = Clock::now();
  VTIM_RETURN_IF_ERROR(backend_->StepVertical(in, &step_.steps));
  phases->vertical += since(t_vertical);
  const Clock::time_point t_finish = Clock::now();
  for (size_t r = 0; r < R; ++r) step_.views[r].column_sinkage = step_.steps[r].vertical.column_sinkage.data();
  StepTraceSpan contacts_span("finish.contacts");
  VTIM_RETURN_IF_ERROR(backend_->StepContacts(in, &step_.steps));
  contacts_span.End();
  StepTraceSpan totals_span("finish.totals");
  for (SoilPassStep& k : pass) k.out->loads.assign(k.loads->size(), LoadResponse());
  // A region a task (each writes its own loads' responses: a load is in one region),
  // then the totals summed in the regions' order.
  std::vector<StepTotals>& region_totals = step_.totals;
  region_totals.assign(R, StepTotals());
  pool_->ParallelFor(R, [&](size_t r, int) {
    RegionStep& done = step_.steps[r];
    FinishSoilStep(step_.views[r], step_.parts[r], dt, done.vertical, done.bulldozed_volume, &done.loads,
                   &region_totals[r]);
    ApplyResult& out = *pass[owner[r]].out;
    for (size_t k = 0; k < plans[r]->loads.size(); ++k) out.loads[plans[r]->loads[k]] = done.loads[k];
  });
  for (size_t r = 0; r < R; ++r) {
    const StepTotals& totals = region_totals[r];
    StepTotals& sum = pass[owner[r]].out->totals;
    sum.vertical_energy += totals.vertical_energy;
    sum.horizontal_energy += totals.horizontal_energy;
    sum.power += totals.power;
    sum.compacted_volume += totals.compacted_volume;
    sum.bulldozed_volume += totals.bulldozed_volume;
    sum.max_sinkage = std::max(sum.max_sinkage, totals.max_sinkage);
    sum.max_stress = std::max(sum.max_stress, totals.max_stress);
    sum.stress_pairs += totals.stress_pairs;
  }
  totals_span.End();
  phases->finish += since(t_finish);

  // 3. Commit: the nodes, the columns and the kept sinkage into their tiles; then
  //    the steps are applied, numbered in the pass's order.
  const Clock::time_point t_scatter = Clock::now();
  std::lock_guard<std::mutex> lock(soil_mu_);
  if (committing) *committing = true;  // from here a failure may have changed tiles
  StepTraceSpan commit_span("scatter.commit");
  VTIM_RETURN_IF_ERROR(backend_->CommitNodes(regions));
  commit_span.End();
  StepTraceSpan columns_span("scatter.columns");
  // Regions share no column (PlanSoil), so they write theirs in parallel; a tile two
  // regions share is marked dirty after.
  pool_->ParallelFor(R, [&](size_t r, int) { ScatterRegion(regions[r], step_.steps[r]); });
  const uint64_t generation = ++soil_generation_;
  for (RegionBuffers& b : regions) {
    for (SoilEntry* e : b.tiles) {
      e->dirty = true;
      e->generation = generation;
    }
  }
  columns_span.End();
  for (SoilPassStep& k : pass) {
    k.out->step = TakeStepNumber();
    if (k.tag && k.tag->sequence != 0) unwritten_tags_[k.tag->session] = {k.tag->session, k.tag->sequence, k.out->step};
  }
  ++soil_stats_.soil_passes;
  phases->scatter += since(t_scatter);
  StepTraceSpan evict_span("scatter.evict");
  return EvictSoil();
}

std::vector<std::vector<size_t>> TerrainEngine::GroupLoads(const std::vector<SurfaceLoad>& loads, double margin) {
  // Union-find over cells of side `margin`: each cell's loads form one box; two cells
  // join when their boxes, each widened by the margin, would overlap (their regions
  // must not share a column in one step). Such cells are at most two cells apart.
  // A step's loads come wheel by wheel, so most fall in the cell of the load before;
  // the cells are few (a wheel covers a few), the loads many: nothing is allocated
  // per load.
  const size_t n = loads.size();
  std::vector<uint32_t> parent(n);
  for (size_t i = 0; i < n; ++i) parent[i] = uint32_t(i);
  auto find = [&](uint32_t i) {
    while (parent[i] != i) {
      parent[i] = parent[parent[i]];
      i = parent[i];
    }
    return i;
  };
  auto unite = [&](uint32_t a, uint32_t b) {
    a = find(a);
    b = find(b);
    if (a != b) parent[std::max(a, b)] = std::min(a, b);
  };
  struct Cell {
    int64_t cx, cy;
    uint32_t load;  // the cell's first load
    float x0, y0, x1, y1;
  };
  std::vector<Cell> cells;
  std::unordered_map<uint64_t, uint32_t> cell_of;  // by key: index in cells
  auto key = [](int64_t cx, int64_t cy) { return (uint64_t(cx + (1 << 30)) << 32) | uint64_t(cy + (1 << 30)); };
  uint32_t last = UINT32_MAX;  // the cell of the load before
  for (size_t i = 0; i < n; ++i) {
    const float x = loads[i].x, y = loads[i].y;
    const int64_t cx = int64_t(std::floor(x / margin)), cy = int64_t(std::floor(y / margin));
    uint32_t c = last;
    if (c == UINT32_MAX || cells[c].cx != cx || cells[c].cy != cy) {
      auto it = cell_of.find(key(cx, cy));
      if (it == cell_of.end()) {
        c = uint32_t(cells.size());
        cell_of.emplace(key(cx, cy), c);
        cells.push_back(Cell{cx, cy, uint32_t(i), x, y, x, y});
        last = c;
        continue;
      }
      c = it->second;
    }
    last = c;
    Cell& cell = cells[c];
    unite(uint32_t(i), cell.load);
    cell.x0 = std::min(cell.x0, x);
    cell.x1 = std::max(cell.x1, x);
    cell.y0 = std::min(cell.y0, y);
    cell.y1 = std::max(cell.y1, y);
  }
  for (const Cell& a : cells) {
    for (int64_t dy = -2; dy <= 2; ++dy) {
      for (int64_t dx = -2; dx <= 2; ++dx) {
        auto it = cell_of.find(key(a.cx + dx, a.cy + dy));
        if (it == cell_of.end()) continue;
        const Cell& b = cells[it->second];
        const double gap = std::max({0.0, double(std::max(a.x0, b.x0) - std::min(a.x1, b.x1)),
                                     double(std::max(a.y0, b.y0) - std::min(a.y1, b.y1))});
        if (gap < 2 * margin) unite(a.load, b.load);
      }
    }
  }
  // The groups in the order of their first loads, each in the loads' order.
  std::vector<uint32_t> group_of(n, UINT32_MAX);
  std::vector<std::vector<size_t>> groups;
  for (size_t i = 0; i < n; ++i) {
    const uint32_t r = find(uint32_t(i));
    if (group_of[r] == UINT32_MAX) {
      group_of[r] = uint32_t(groups.size());
      groups.emplace_back();
    }
    groups[group_of[r]].push_back(i);
  }
  return groups;
}

StatusOr<StepPlan> TerrainEngine::PlanRegion(const TerrainInfo& t, const std::vector<SurfaceLoad>& loads,
                                                    const std::vector<size_t>& group, double margin) {
  // The region: the group's box and the margin, in whole soil columns within the terrain.
  const double s = t.soil_grid_spacing;
  double x0 = loads[group[0]].x, x1 = x0, y0 = loads[group[0]].y, y1 = y0;
  for (size_t i : group) {
    x0 = std::min(x0, double(loads[i].x));
    x1 = std::max(x1, double(loads[i].x));
    y0 = std::min(y0, double(loads[i].y));
    y1 = std::max(y1, double(loads[i].y));
  }
  const int32_t nxa = SoilColumnsX(t), nya = SoilColumnsY(t);
  StepPlan p;
  p.loads = group;
  p.I0 = ClampIndex(std::floor((x0 - margin) / s), nxa - 1);
  p.I1 = ClampIndex(std::floor((x1 + margin) / s), nxa - 1);
  p.J0 = ClampIndex(std::floor((y0 - margin) / s), nya - 1);
  p.J1 = ClampIndex(std::floor((y1 + margin) / s), nya - 1);
  const double nodes = double(p.I1 - p.I0 + 1) * (p.J1 - p.J0 + 1) * double(t.layer_thickness.size());
  if (nodes > 5e7) {
    return Status::ResourceExhausted("the loads span " + std::to_string(p.I1 - p.I0 + 1) + " x " +
                                     std::to_string(p.J1 - p.J0 + 1) +
                                     " soil columns; one region may hold at most 5e7 soil nodes");
  }
  return p;
}

Status TerrainEngine::GatherRegion(const TerrainInfo& t, const StepPlan& p, RegionBuffers* out) {
  const int32_t I0 = p.I0, I1 = p.I1, J0 = p.J0, J1 = p.J1;
  out->plan = p;
  out->nx = I1 - I0 + 1;
  out->ny = J1 - J0 + 1;
  out->layers = int32_t(t.layer_thickness.size());
  out->C = t.soil_columns_per_tile;
  out->thickness = Thickness(t);
  const int32_t C = out->C;
  // The region's tiles (created on the first load); entries stay put in the map.
  out->tiles.clear();
  for (int32_t ty = J0 / C; ty <= J1 / C; ++ty) {
    for (int32_t tx = I0 / C; tx <= I1 / C; ++tx) {
      StatusOr<SoilEntry*> e = SoilEntryFor(t, TileKey{t.grid.terrain, tx, ty}, true);
      if (!e.ok()) return e.status();
      out->tiles.push_back(*e);
    }
  }
  return Status::Ok();
}

void TerrainEngine::CopyRegionColumns(RegionBuffers* b) {
  b->columns.resize(size_t(b->nx) * b->ny);
  b->classes.resize(size_t(b->nx) * b->ny);
  b->ForEach([&](size_t r, SoilTile& tile, size_t c) {
    b->columns[r] = tile.column[c];
    b->classes[r] = tile.soil_class[c];
  });
}

void TerrainEngine::ScatterRegion(RegionBuffers& b, const RegionStep& step) {
  const std::vector<float>& sinkage = step.vertical.column_sinkage;
  b.ForEachEntry([&](size_t r, SoilEntry* e, size_t c) {
    e->tile.column[c] = b.columns[r];
    // The kept sinkage follows the nodes (queries fill it where it is missing; it is
    // always there where the nodes are the backend's).
    if (e->sinkage.size() == e->tile.column.size()) e->sinkage[c] = sinkage[r];
  });
}

}  // namespace vtim
