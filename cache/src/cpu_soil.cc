// The soil state of the CPU engine: soil tiles created on the first load, kept in
// memory, written back on checkpoint and eviction; the soil steps of ApplyLoads and
// StepWheels.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <iostream>
#include <map>
#include <sstream>

#include "vtim/cache/cpu_engine.h"
#include "vtim/mechanics/compaction.h"

namespace vtim {
namespace {

// Soil columns across the terrain's extent.
int32_t SoilColumnsX(const TerrainInfo& t) { return int32_t(std::ceil(t.grid.width() / t.soil_grid_spacing)); }
int32_t SoilColumnsY(const TerrainInfo& t) { return int32_t(std::ceil(t.grid.height() / t.soil_grid_spacing)); }

// A floor or ceil of a coordinate as a column index in [0, hi]. A coordinate far off
// the terrain (1e104 m in a request's box) clamps before the conversion to int, which
// would be undefined beyond int's range.
int32_t ClampIndex(double index, int32_t hi) {
  if (!(index > 0)) return 0;  // NaN too
  if (index >= double(hi)) return hi;
  return int32_t(index);
}

// The column's change in height; its compaction sinkage from `sinkage` where given
// (the entry's kept sinkage), else from the nodes.
float ColumnChange(const std::vector<float>& h0, const SoilTile& tile, const float* sinkage, size_t column) {
  const float sunk = sinkage ? sinkage[column] : ColumnSinkage(tile.nodes.data() + column * size_t(tile.layers), h0.data(),
                                                               tile.layers);
  return tile.column[column].berm - tile.column[column].removed - sunk;
}

std::vector<float> Thickness(const TerrainInfo& t) { return {t.layer_thickness.begin(), t.layer_thickness.end()}; }

std::string Where(size_t i, const SurfaceLoad& L) {
  std::ostringstream m;
  m << "loads[" << i << "] at local (" << L.x << ", " << L.y << ")";
  return m.str();
}

}  // namespace

StatusOr<const CpuEngine::SoilModel*> CpuEngine::ModelFor(uint32_t terrain) {
  auto it = models_.find(terrain);
  if (it != models_.end()) return &it->second;
  SoilModel m;
  VTIM_RETURN_IF_ERROR(source_->ReadSoilClasses(terrain, &m.params));
  if (m.params.size() != size_t(kUscsCount)) return Status::Internal("the source gave no soil class table");
  for (int c = 0; c < kUscsCount; ++c) m.constants[size_t(c)] = MakeSoilConstants(m.params[size_t(c)]);
  return &models_.emplace(terrain, std::move(m)).first->second;
}

uint8_t* CpuEngine::Presence(const TerrainInfo& terrain, const TileKey& key) {
  const int32_t C = terrain.soil_columns_per_tile;
  const int32_t tx = (SoilColumnsX(terrain) + C - 1) / C, ty = (SoilColumnsY(terrain) + C - 1) / C;
  if (key.tx < 0 || key.ty < 0 || key.tx >= tx || key.ty >= ty) return nullptr;
  std::vector<uint8_t>& map = presence_[terrain.grid.terrain];
  if (map.size() != size_t(tx) * size_t(ty)) map.assign(size_t(tx) * size_t(ty), 0);
  return &map[size_t(key.ty) * size_t(tx) + size_t(key.tx)];
}

StatusOr<CpuEngine::SoilEntry*> CpuEngine::SoilEntryFor(const TerrainInfo& terrain, const TileKey& key, bool create) {
  const uint64_t packed = PackTileKey(key);
  auto it = soil_.find(packed);
  if (it == soil_.end()) {
    // A tile that failed its checks is neither read again nor overwritten.
    VTIM_RETURN_IF_ERROR(quarantine_.Check(TileQuarantine::Kind::kSoil, key));
    SoilEntry e;
    Status read = source_->ReadSoilTile(key, &e.tile);
    if (read.ok()) {
      e.exists = true;
      if (e.tile.layers != int32_t(terrain.layer_thickness.size()) || e.tile.columns != terrain.soil_columns_per_tile) {
        read = Status::Corruption("soil tile (" + std::to_string(key.tx) + ", " + std::to_string(key.ty) +
                                  ") of terrain '" + terrain.name + "' does not match its soil grid");
      }
    }
    if (read.code() == Status::Code::kCorruption) {
      return quarantine_.Add(TileQuarantine::Kind::kSoil, key, terrain.name, read);
    }
    if (!read.ok() && read.code() != Status::Code::kNotFound) return read;
    it = soil_.emplace(packed, std::move(e)).first;
  }
  SoilEntry& e = it->second;
  e.last_use = ++soil_clock_;
  if (uint8_t* p = Presence(terrain, key)) *p = e.exists ? 2 : 1;
  if (e.exists || !create) return &e;
  // First load here: the columns start at rest, from the class and RCI of each place.
  StatusOr<const SoilModel*> model = ModelFor(terrain.grid.terrain);
  if (!model.ok()) return model.status();
  const int32_t C = terrain.soil_columns_per_tile, L = int32_t(terrain.layer_thickness.size());
  const double s = terrain.soil_grid_spacing;
  std::vector<double> x(size_t(C) * C), y(size_t(C) * C);
  for (int32_t j = 0; j < C; ++j) {
    for (int32_t i = 0; i < C; ++i) {
      x[size_t(j) * C + i] = std::clamp((key.tx * C + i + 0.5) * s, 0.0, terrain.grid.width());
      y[size_t(j) * C + i] = std::clamp((key.ty * C + j + 0.5) * s, 0.0, terrain.grid.height());
    }
  }
  QueryResult place;
  VTIM_RETURN_IF_ERROR(QueryLocal(terrain, x.data(), y.data(), x.size(), kQueryRci | kQueryUscs, false, &place));
  SoilTile tile;
  tile.key = key;
  tile.Resize(C, L);
  for (size_t c = 0; c < size_t(C) * C; ++c) {
    tile.soil_class[c] = place.uscs[c] < kUscsCount ? place.uscs[c] : uint8_t(Uscs::kNone);
    const float rho0 = InitialDensity((*model)->params[tile.soil_class[c]], place.rci[c]);
    for (int32_t k = 0; k < L; ++k) tile.nodes[c * size_t(L) + size_t(k)] = RestingNode(rho0);
  }
  e.tile = std::move(tile);
  e.exists = true;
  e.dirty = true;
  if (uint8_t* p = Presence(terrain, key)) *p = 2;
  ++soil_stats_.soil_tiles_created;
  return &e;
}

Status CpuEngine::SampleHeightChange(const TerrainInfo& terrain, double lx, double ly, SoilMemo* memo, float* change,
                                     float* dx, float* dy) {
  *change = *dx = *dy = 0;
  const double s = terrain.soil_grid_spacing;
  const int32_t C = terrain.soil_columns_per_tile, nx = SoilColumnsX(terrain), ny = SoilColumnsY(terrain);
  // Bilinear between the four column centres around the point (edge columns held).
  const double u = lx / s - 0.5, v = ly / s - 0.5;
  const int32_t i0 = int32_t(std::floor(u)), j0 = int32_t(std::floor(v));
  const float fu = float(u - i0), fv = float(v - j0);
  float h[2][2];
  for (int b = 0; b < 2; ++b) {
    for (int a = 0; a < 2; ++a) {
      const int32_t I = std::clamp(i0 + a, 0, nx - 1), J = std::clamp(j0 + b, 0, ny - 1);
      const TileKey key{terrain.grid.terrain, I / C, J / C};
      if (!memo->presence) {
        Presence(terrain, key);  // sizes the map
        memo->presence = &presence_[terrain.grid.terrain];
        memo->tiles_x = (nx + C - 1) / C;
        memo->tiles_y = (ny + C - 1) / C;
      }
      if ((*memo->presence)[size_t(key.ty) * size_t(memo->tiles_x) + size_t(key.tx)] == 1) {
        h[b][a] = 0.0f;  // no load has been on this tile
        continue;
      }
      const uint64_t packed = PackTileKey(key);
      const size_t slot = size_t((I / C) & 3) * 2 + size_t((J / C) & 1);
      SoilEntry* e = memo->entry[slot];
      if (!e || memo->key[slot] != packed) {
        StatusOr<SoilEntry*> found = SoilEntryFor(terrain, key, false);
        if (!found.ok()) return found.status();
        e = memo->entry[slot] = *found;
        memo->key[slot] = packed;
      }
      if (memo->thickness.empty()) memo->thickness = Thickness(terrain);
      // A query reads four columns a point; each would sum all its layers again.
      if (e->exists) KeepSinkage(e, memo->thickness.data());
      h[b][a] = e->exists ? ColumnChange(memo->thickness, e->tile, e->sinkage.data(), size_t(J % C) * C + size_t(I % C))
                          : 0.0f;
    }
  }
  *change = (1 - fv) * ((1 - fu) * h[0][0] + fu * h[0][1]) + fv * ((1 - fu) * h[1][0] + fu * h[1][1]);
  *dx = float(((1 - fv) * (h[0][1] - h[0][0]) + fv * (h[1][1] - h[1][0])) / s);
  *dy = float(((1 - fu) * (h[1][0] - h[0][0]) + fu * (h[1][1] - h[0][1])) / s);
  return Status::Ok();
}

void CpuEngine::KeepSinkage(SoilEntry* e, const float* h0) {
  if (e->sinkage.size() == e->tile.column.size()) return;
  e->sinkage.resize(e->tile.column.size());
  for (size_t c = 0; c < e->sinkage.size(); ++c) {
    e->sinkage[c] = ColumnSinkage(e->tile.nodes.data() + c * size_t(e->tile.layers), h0, e->tile.layers);
  }
}

Status CpuEngine::WriteBack(std::vector<SoilEntry*>& entries, uint64_t durable_step) {
  std::vector<const SoilTile*> tiles;
  for (SoilEntry* e : entries) tiles.push_back(&e->tile);
  if (tiles.empty() && durable_step == written_step_ && write_error_.ok()) return Status::Ok();
  // Nodes kept elsewhere (the device) come back first; failing that is a failed write.
  Status written = FetchNodes(entries);
  if (written.ok()) written = source_->WriteSoilTiles(tiles, durable_step);
  if (!written.ok()) {
    ++soil_stats_.write_failures;
    if (write_error_.ok()) {
      std::cerr << "vtim: writing the soil state failed; steps are refused until a write succeeds "
                   "(Query and ReadRegion are served): "
                << written.ToString() << std::endl;
    }
    write_error_ = written;
    write_failed_at_ = std::chrono::steady_clock::now();
    return written;
  }
  if (!write_error_.ok()) {
    std::cerr << "vtim: the soil state was written again (through step " << durable_step
              << "); steps are accepted" << std::endl;
    write_error_ = Status::Ok();
  }
  for (SoilEntry* e : entries) e->dirty = false;
  soil_stats_.soil_tiles_written += tiles.size();
  written_step_ = durable_step;
  return Status::Ok();
}

Status CpuEngine::WriteAllDirty(size_t* written) {
  std::vector<SoilEntry*> dirty;
  for (auto& [key, e] : soil_) {
    if (e.dirty) dirty.push_back(&e);
  }
  VTIM_RETURN_IF_ERROR(WriteBack(dirty, soil_stats_.steps));
  ++soil_stats_.checkpoints;
  soil_stats_.durable_step = soil_stats_.steps;
  if (written) *written = dirty.size();
  return Status::Ok();
}

Status CpuEngine::StepsAllowed() {
  VTIM_RETURN_IF_ERROR(start_error_);
  Status writable = source_->CheckWritable();
  if (!writable.ok()) return writable.WithContext("steps are refused while the soil state cannot be written");
  std::lock_guard<std::mutex> lock(soil_mu_);
  if (write_error_.ok()) return Status::Ok();
  // The last write failed: try again (a checkpoint) at most every kWriteRetrySeconds.
  const auto retry = std::chrono::duration<double>(kWriteRetrySeconds);
  if (std::chrono::steady_clock::now() - write_failed_at_ >= retry && WriteAllDirty().ok()) return Status::Ok();
  return write_error_.WithContext(
      "steps are refused until the soil state can be written (a Checkpoint call tries at once); the last write failed");
}

Status CpuEngine::EvictSoil() {
  size_t existing = 0;
  for (const auto& [key, e] : soil_) existing += e.exists ? 1 : 0;
  if (soil_.size() - existing > 65536) {  // forget where there is no soil state; it is cheap to ask again
    for (auto it = soil_.begin(); it != soil_.end();) it = it->second.exists ? std::next(it) : soil_.erase(it);
  }
  if (existing <= options_.soil_cache_tiles) return Status::Ok();
  std::vector<std::pair<uint64_t, uint64_t>> by_age;  // (last use, key) of the tiles with state
  for (const auto& [key, e] : soil_) {
    if (e.exists) by_age.emplace_back(e.last_use, key);
  }
  std::sort(by_age.begin(), by_age.end());
  const size_t drop = existing - options_.soil_cache_tiles / 2;  // down to half
  // Eviction is a checkpoint: every changed tile is written in one transaction, so the
  // file always holds the state after one whole step, never a mix of steps.
  // A failed write keeps everything in memory; WriteBack said so, and steps are
  // refused until a write succeeds (StepsAllowed).
  if (!WriteAllDirty().ok()) return Status::Ok();
  for (size_t k = 0; k < drop; ++k) {
    auto it = soil_.find(by_age[k].second);
    DropNodes(&it->second);
    soil_.erase(it);
  }
  soil_stats_.evictions_soil += drop;
  return Status::Ok();
}

Status CpuEngine::Checkpoint(CheckpointResult* result) {
  // A source that cannot be written says so, also when nothing is waiting to be written.
  VTIM_RETURN_IF_ERROR(source_->CheckWritable());
  std::lock_guard<std::mutex> step(step_mu_);  // no step half-applied
  std::lock_guard<std::mutex> lock(soil_mu_);
  size_t written = 0;
  VTIM_RETURN_IF_ERROR(WriteAllDirty(&written));
  if (result) {
    result->durable_step = soil_stats_.steps;
    result->tiles_written = written;
  }
  return Status::Ok();
}

Status CpuEngine::CreateSnapshot(uint32_t terrain, const std::string& name) {
  VTIM_RETURN_IF_ERROR(TerrainById(terrain).status());
  std::lock_guard<std::mutex> step(step_mu_);
  std::lock_guard<std::mutex> lock(soil_mu_);
  VTIM_RETURN_IF_ERROR(WriteAllDirty());
  return source_->CreateSnapshot(terrain, name);
}

Status CpuEngine::ListSnapshots(uint32_t terrain, std::vector<SnapshotInfo>* out) {
  VTIM_RETURN_IF_ERROR(TerrainById(terrain).status());
  return source_->ListSnapshots(terrain, out);
}

Status CpuEngine::ResetToSnapshot(uint32_t terrain, const std::string& name) {
  VTIM_RETURN_IF_ERROR(TerrainById(terrain).status());
  std::lock_guard<std::mutex> step(step_mu_);
  std::lock_guard<std::mutex> lock(soil_mu_);
  // Write the other terrains' changes first: the reset must not lose them.
  std::vector<SoilEntry*> others;
  for (auto& [key, e] : soil_) {
    if (e.dirty && e.tile.key.terrain != terrain) others.push_back(&e);
  }
  // Not a checkpoint: this terrain's changes are not written, so the durable step stays.
  VTIM_RETURN_IF_ERROR(WriteBack(others, written_step_));
  VTIM_RETURN_IF_ERROR(source_->ResetToSnapshot(terrain, name));
  quarantine_.ReleaseSoil(terrain);
  presence_.erase(terrain);
  for (auto it = soil_.begin(); it != soil_.end();) {
    if (it->second.tile.key.terrain != terrain && it->second.exists) {
      ++it;
      continue;
    }
    DropNodes(&it->second);
    it = soil_.erase(it);
  }
  return Status::Ok();
}

Status CpuEngine::ReadRegion(uint32_t terrain, const LocalBox& box, std::vector<RegionTile>* out) {
  out->clear();
  StatusOr<TerrainInfo> found = TerrainById(terrain);
  if (!found.ok()) return found.status();
  const TerrainInfo& t = *found;
  const double s = t.soil_grid_spacing;
  const int32_t C = t.soil_columns_per_tile, L = int32_t(t.layer_thickness.size());
  const int32_t nxa = SoilColumnsX(t), nya = SoilColumnsY(t);
  if (box.max_x < 0 || box.max_y < 0 || box.min_x > t.grid.width() || box.min_y > t.grid.height()) {
    return Status::Ok();  // wholly outside the terrain
  }
  const int32_t I0 = ClampIndex(std::ceil(box.min_x / s - 0.5), nxa - 1);
  const int32_t I1 = ClampIndex(std::floor(box.max_x / s - 0.5), nxa - 1);
  const int32_t J0 = ClampIndex(std::ceil(box.min_y / s - 0.5), nya - 1);
  const int32_t J1 = ClampIndex(std::floor(box.max_y / s - 0.5), nya - 1);
  if (I1 < I0 || J1 < J0) return Status::Ok();
  if (double(I1 / C - I0 / C + 1) * double(J1 / C - J0 / C + 1) > 4096) {
    return Status::ResourceExhausted("the box covers more than 4096 soil tiles; read it in parts");
  }
  const std::vector<float> thickness = Thickness(t);
  std::lock_guard<std::mutex> lock(soil_mu_);
  for (int32_t ty = J0 / C; ty <= J1 / C; ++ty) {
    for (int32_t tx = I0 / C; tx <= I1 / C; ++tx) {
      StatusOr<SoilEntry*> e = SoilEntryFor(t, TileKey{t.grid.terrain, tx, ty}, false);
      if (!e.ok()) return e.status();
      if (!(*e)->exists) continue;
      VTIM_RETURN_IF_ERROR(FetchNodes({*e}));
      const SoilTile& tile = (*e)->tile;
      const int32_t i0 = std::max(I0, tx * C), i1 = std::min(I1, tx * C + C - 1);
      const int32_t j0 = std::max(J0, ty * C), j1 = std::min(J1, ty * C + C - 1);
      RegionTile r;
      r.tx = tx;
      r.ty = ty;
      r.x0 = (i0 + 0.5) * s;
      r.y0 = (j0 + 0.5) * s;
      r.columns_x = i1 - i0 + 1;
      r.columns_y = j1 - j0 + 1;
      r.layers = L;
      for (int32_t J = j0; J <= j1; ++J) {
        for (int32_t I = i0; I <= i1; ++I) {
          const size_t c = size_t(J - ty * C) * C + size_t(I - tx * C);
          r.height_change.push_back(ColumnChange(thickness, tile, nullptr, c));
          r.berm.push_back(tile.column[c].berm);
          float energy = tile.column[c].horizontal_energy;
          for (int32_t k = 0; k < L; ++k) {
            energy += tile.nodes[c * size_t(L) + size_t(k)].energy;
            r.density.push_back(tile.nodes[c * size_t(L) + size_t(k)].density);
          }
          r.energy.push_back(energy);
        }
      }
      out->push_back(std::move(r));
    }
  }
  return Status::Ok();
}

Status CpuEngine::GatherNodes(const TerrainInfo&, RegionBuffers* b) {
  const int32_t L = b->layers;
  b->nodes.resize(size_t(b->nx) * b->ny * L);
  b->ForEach([&](size_t r, SoilTile& tile, size_t c) {
    std::copy_n(tile.nodes.begin() + std::ptrdiff_t(c * L), L, b->nodes.begin() + std::ptrdiff_t(r * L));
  });
  return Status::Ok();
}

Status CpuEngine::StepVerticalRegions(std::vector<RegionBuffers>&, std::vector<SoilRegionView>& views,
                                      const std::vector<std::vector<SurfaceLoad>>& loads, float dt,
                                      const SoilStepOptions& options, std::vector<SoilStepScratch>* scratch,
                                      std::vector<std::vector<LoadResponse>>* per_load) {
  for (size_t r = 0; r < views.size(); ++r) {
    StepSoilVertical(views[r], loads[r], dt, options, &(*scratch)[r], &(*per_load)[r]);
  }
  return Status::Ok();
}

Status CpuEngine::CommitNodes(std::vector<RegionBuffers>& regions) {
  for (RegionBuffers& b : regions) {
    const int32_t L = b.layers;
    b.ForEachEntry([&](size_t r, SoilEntry* e, size_t c) {
      std::copy_n(b.nodes.begin() + std::ptrdiff_t(r * L), L, e->tile.nodes.begin() + std::ptrdiff_t(c * L));
      // A kept sinkage follows the nodes (queries fill it where it is missing).
      if (e->sinkage.size() == e->tile.column.size()) {
        e->sinkage[c] = ColumnSinkage(b.nodes.data() + r * size_t(L), b.thickness.data(), L);
      }
    });
  }
  return Status::Ok();
}

Status CpuEngine::FetchNodes(const std::vector<SoilEntry*>&) { return Status::Ok(); }

void CpuEngine::DropNodes(SoilEntry*) {}

Status CpuEngine::ApplyLoads(uint32_t terrain, const std::vector<SurfaceLoad>& loads, float dt, ApplyResult* out) {
  StatusOr<TerrainInfo> info = TerrainById(terrain);
  if (!info.ok()) return info.status();
  std::lock_guard<std::mutex> step(step_mu_);
  VTIM_RETURN_IF_ERROR(StepsAllowed());
  return ApplyLoadsLocked(*info, loads, dt, out);
}

Status CpuEngine::ApplyLoadsLocked(const TerrainInfo& t, const std::vector<SurfaceLoad>& loads, float dt,
                                   ApplyResult* out) {
  *out = ApplyResult();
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
  using Clock = std::chrono::steady_clock;
  const auto since = [](Clock::time_point t0) { return std::chrono::duration<double>(Clock::now() - t0).count(); };
  const Clock::time_point t_plan = Clock::now();
  const double margin = std::min(options_.region_margin, t.soil_depth());
  std::vector<std::vector<size_t>> groups = GroupLoads(loads, margin);
  std::vector<StepPlan> plans;
  for (const std::vector<size_t>& g : groups) {
    StatusOr<StepPlan> p = PlanRegion(t, loads, g, margin);
    if (!p.ok()) return p.status();
    plans.push_back(*p);
  }
  // Regions must not share (or touch) a column: merge groups whose rectangles would,
  // until none do (a group's box can reach around another's loads).
  for (bool merged = true; merged;) {
    merged = false;
    for (size_t a = 0; a < plans.size() && !merged; ++a) {
      for (size_t b = a + 1; b < plans.size() && !merged; ++b) {
        const StepPlan &p = plans[a], &q = plans[b];
        if (p.I0 > q.I1 + 1 || q.I0 > p.I1 + 1 || p.J0 > q.J1 + 1 || q.J0 > p.J1 + 1) continue;
        std::vector<size_t> both = p.loads;
        both.insert(both.end(), q.loads.begin(), q.loads.end());
        StatusOr<StepPlan> m = PlanRegion(t, loads, both, margin);
        if (!m.ok()) return m.status();
        plans[a] = *m;
        plans.erase(plans.begin() + std::ptrdiff_t(b));
        merged = true;
      }
    }
  }
  const double planned = since(t_plan);
  std::lock_guard<std::mutex> lock(soil_mu_);
  soil_stats_.phases.plan += planned;
  out->loads.assign(loads.size(), LoadResponse());
  // A step is whole: every region is gathered and stepped on copies first; only when
  // all of them succeeded are they written back into their tiles.
  std::vector<RegionBuffers>& regions = step_regions_;  // their vectors keep their room
  regions.resize(plans.size());
  ++step_attempt_;
  const Clock::time_point t_gather = Clock::now();
  for (size_t r = 0; r < plans.size(); ++r) VTIM_RETURN_IF_ERROR(GatherRegion(t, plans[r], &regions[r]));
  soil_stats_.phases.gather += since(t_gather);
  // Every region's vertical step (on the device where the engine has one), then
  // each one's shear, bulldozing and totals; the regions share no column.
  StatusOr<const SoilModel*> model = ModelFor(t.grid.terrain);
  if (!model.ok()) return model.status();
  std::vector<std::vector<SurfaceLoad>> parts(plans.size());
  std::vector<SoilRegionView> views(plans.size());
  for (size_t r = 0; r < plans.size(); ++r) {
    for (size_t i : plans[r].loads) parts[r].push_back(loads[i]);
    RegionBuffers& b = regions[r];
    const double s = t.soil_grid_spacing;
    views[r] = SoilRegionView{b.nx, b.ny, b.layers, float(s), float((b.plan.I0 + 0.5) * s), float((b.plan.J0 + 0.5) * s),
                              b.thickness.data(), b.nodes.empty() ? nullptr : b.nodes.data(), b.columns.data(),
                              b.classes.data(), (*model)->constants.data()};
  }
  SoilStepOptions options;
  options.threads = options_.step_threads;
  options.cluster_ratio = options_.cluster_ratio;
  for (size_t r = 0; r < plans.size(); ++r) {
    if (regions[r].nodes.empty()) continue;  // on the device: checked there
    VTIM_RETURN_IF_ERROR(CheckRegion(views[r]));
  }
  std::vector<SoilStepScratch>& scratch = step_scratch_;
  scratch.resize(plans.size());
  for (SoilStepScratch& s : scratch) {
    s.pairs = -1;
    s.has_node_sums = false;
    s.has_contacts = false;
  }
  std::vector<std::vector<LoadResponse>> responses(plans.size());
  std::vector<StepTotals> region_totals(plans.size());
  const Clock::time_point t_vertical = Clock::now();
  VTIM_RETURN_IF_ERROR(StepVerticalRegions(regions, views, parts, dt, options, &scratch, &responses));
  const Clock::time_point t_finish = Clock::now();
  soil_stats_.phases.vertical += std::chrono::duration<double>(t_finish - t_vertical).count();
  for (size_t r = 0; r < plans.size(); ++r) {
    if (!regions[r].sinkage.empty()) views[r].column_sinkage = regions[r].sinkage.data();
    FinishSoilStep(views[r], parts[r], dt, options, &scratch[r], &responses[r], &region_totals[r]);
  }
  soil_stats_.phases.finish += since(t_finish);
  const Clock::time_point t_scatter = Clock::now();
  VTIM_RETURN_IF_ERROR(CommitNodes(regions));
  for (RegionBuffers& region : regions) ScatterRegion(region);
  soil_stats_.phases.scatter += since(t_scatter);
  for (size_t r = 0; r < plans.size(); ++r) {
    const StepPlan& plan = plans[r];
    const StepTotals& totals = region_totals[r];
    for (size_t k = 0; k < plan.loads.size(); ++k) out->loads[plan.loads[k]] = responses[r][k];
    StepTotals& sum = out->totals;
    sum.vertical_energy += totals.vertical_energy;
    sum.horizontal_energy += totals.horizontal_energy;
    sum.power += totals.power;
    sum.compacted_volume += totals.compacted_volume;
    sum.bulldozed_volume += totals.bulldozed_volume;
    sum.max_sinkage = std::max(sum.max_sinkage, totals.max_sinkage);
    sum.max_stress = std::max(sum.max_stress, totals.max_stress);
    sum.stress_pairs += totals.stress_pairs;
  }
  // The step is applied: it gets its number now (a failed step takes none).
  ++soil_stats_.steps;
  out->step = soil_stats_.steps;
  return EvictSoil();
}

std::vector<std::vector<size_t>> CpuEngine::GroupLoads(const std::vector<SurfaceLoad>& loads, double margin) {
  // Union-find over cells of side `margin`: each cell's loads form one box; two cells
  // join when their boxes, each widened by the margin, would overlap (their regions
  // must not share a column in one step). Such cells are at most two cells apart.
  std::vector<size_t> parent(loads.size());
  for (size_t i = 0; i < parent.size(); ++i) parent[i] = i;
  std::function<size_t(size_t)> find = [&](size_t i) { return parent[i] == i ? i : parent[i] = find(parent[i]); };
  struct Cell {
    size_t load;  // one load of the cell
    float x0, y0, x1, y1;
  };
  std::unordered_map<uint64_t, Cell> cells;
  auto key = [](int64_t cx, int64_t cy) { return (uint64_t(cx + (1 << 30)) << 32) | uint64_t(cy + (1 << 30)); };
  for (size_t i = 0; i < loads.size(); ++i) {
    const float x = loads[i].x, y = loads[i].y;
    const uint64_t k = key(int64_t(std::floor(x / margin)), int64_t(std::floor(y / margin)));
    auto [it, fresh] = cells.emplace(k, Cell{i, x, y, x, y});
    if (fresh) continue;
    Cell& c = it->second;
    parent[find(i)] = find(c.load);
    c.x0 = std::min(c.x0, x);
    c.x1 = std::max(c.x1, x);
    c.y0 = std::min(c.y0, y);
    c.y1 = std::max(c.y1, y);
  }
  for (const auto& [k, a] : cells) {
    const int64_t cx = int64_t(k >> 32) - (1 << 30), cy = int64_t(k & 0xffffffffu) - (1 << 30);
    for (int64_t dy = -2; dy <= 2; ++dy) {
      for (int64_t dx = -2; dx <= 2; ++dx) {
        auto it = cells.find(key(cx + dx, cy + dy));
        if (it == cells.end()) continue;
        const Cell& b = it->second;
        const double gap = std::max({0.0, double(std::max(a.x0, b.x0) - std::min(a.x1, b.x1)),
                                     double(std::max(a.y0, b.y0) - std::min(a.y1, b.y1))});
        if (gap < 2 * margin) parent[find(a.load)] = find(b.load);
      }
    }
  }
  std::map<size_t, std::vector<size_t>> by_root;
  for (size_t i = 0; i < loads.size(); ++i) by_root[find(i)].push_back(i);
  std::vector<std::vector<size_t>> groups;
  for (auto& [root, g] : by_root) groups.push_back(std::move(g));
  return groups;
}

StatusOr<CpuEngine::StepPlan> CpuEngine::PlanRegion(const TerrainInfo& t, const std::vector<SurfaceLoad>& loads,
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

Status CpuEngine::GatherRegion(const TerrainInfo& t, const StepPlan& p, RegionBuffers* out) {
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
  out->sinkage.clear();
  for (int32_t ty = J0 / C; ty <= J1 / C; ++ty) {
    for (int32_t tx = I0 / C; tx <= I1 / C; ++tx) {
      StatusOr<SoilEntry*> e = SoilEntryFor(t, TileKey{t.grid.terrain, tx, ty}, true);
      if (!e.ok()) return e.status();
      out->tiles.push_back(*e);
    }
  }
  out->columns.resize(size_t(out->nx) * out->ny);
  out->classes.resize(size_t(out->nx) * out->ny);
  out->ForEach([&](size_t r, SoilTile& tile, size_t c) {
    out->columns[r] = tile.column[c];
    out->classes[r] = tile.soil_class[c];
  });
  return GatherNodes(t, out);
}

void CpuEngine::ScatterRegion(RegionBuffers& b) {
  b.ForEach([&](size_t r, SoilTile& tile, size_t c) { tile.column[c] = b.columns[r]; });
  for (SoilEntry* e : b.tiles) e->dirty = true;
}

}  // namespace vtim
