// The engine's soil tiles: created on the first load, kept in memory, sampled by
// queries, written back on checkpoint and eviction, reset to snapshots, read by
// ReadRegion. The step that changes them is in soil_step_pipeline.cc.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <iostream>
#include <map>
#include <sstream>

#include "soil_grid.h"
#include "vtim/cache/step_trace.h"
#include "vtim/cache/terrain_engine.h"
#include "vtim/mechanics/compaction.h"

namespace vtim {
namespace {

// Queries of this many points sample the soil on the query pool, in blocks.
constexpr size_t kPooledSoilPoints = 4096;
constexpr size_t kSoilPointBlock = 1024;

// The column's change in height; its compaction sinkage from `sinkage` where given
// (the entry's kept sinkage), else from the nodes.
float ColumnChange(const std::vector<float>& h0, const SoilTile& tile, const float* sinkage, size_t column) {
  const float sunk = sinkage ? sinkage[column] : ColumnSinkage(tile.nodes.data() + column * size_t(tile.layers), h0.data(),
                                                               tile.layers);
  return tile.column[column].berm - tile.column[column].removed - sunk;
}

}  // namespace

StatusOr<const TerrainEngine::SoilModel*> TerrainEngine::ModelFor(uint32_t terrain) {
  auto it = models_.find(terrain);
  if (it != models_.end()) return &it->second;
  SoilModel m;
  VTIM_RETURN_IF_ERROR(source_->ReadSoilClasses(terrain, &m.params));
  if (m.params.size() != size_t(kUscsCount)) return Status::Internal("the source gave no soil class table");
  for (int c = 0; c < kUscsCount; ++c) m.constants[size_t(c)] = MakeSoilConstants(m.params[size_t(c)]);
  return &models_.emplace(terrain, std::move(m)).first->second;
}

uint8_t* TerrainEngine::Presence(const TerrainInfo& terrain, const TileKey& key) {
  const int32_t C = terrain.soil_columns_per_tile;
  const int32_t tx = (SoilColumnsX(terrain) + C - 1) / C, ty = (SoilColumnsY(terrain) + C - 1) / C;
  if (key.tx < 0 || key.ty < 0 || key.tx >= tx || key.ty >= ty) return nullptr;
  std::vector<uint8_t>& map = presence_[terrain.grid.terrain];
  if (map.size() != size_t(tx) * size_t(ty)) map.assign(size_t(tx) * size_t(ty), 0);
  return &map[size_t(key.ty) * size_t(tx) + size_t(key.tx)];
}

StatusOr<SoilEntry*> TerrainEngine::SoilEntryFor(const TerrainInfo& terrain, const TileKey& key, bool create) {
  const uint64_t packed = PackTileKey(key);
  auto it = soil_.find(packed);
  if (it != soil_.end() && StaleCopy(packed, it->second)) {  // owned by another server
    backend_->DropNodes(&it->second);
    soil_.erase(it);
    it = soil_.end();
  }
  if (it == soil_.end()) {
    // A tile that failed its checks is neither read again nor overwritten.
    VTIM_RETURN_IF_ERROR(quarantine_.Check(TileQuarantine::Kind::kSoil, key));
    SoilEntry e;
    e.read_at = std::chrono::steady_clock::now();
    StepTraceSpan lookup_span("soil.lookup");
    Status read = source_->ReadSoilTile(key, &e.tile);
    lookup_span.End();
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
  StepTraceSpan place_span("soil.create.place");
  VTIM_RETURN_IF_ERROR(QueryLocal(terrain, x.data(), y.data(), x.size(), kQueryRci | kQueryUscs, false, &place));
  place_span.End();
  StepTraceSpan fill_span("soil.create.fill");
  SoilTile tile = TakeSpareTile();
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
  e.generation = ++soil_generation_;
  if (uint8_t* p = Presence(terrain, key)) *p = 2;
  ++soil_stats_.soil_tiles_created;
  return &e;
}

Status TerrainEngine::SampleHeightChanges(const TerrainInfo& terrain, const double* lx, const double* ly, size_t n,
                                          float* change, float* slope_x, float* slope_y) {
  if (n == 0) return Status::Ok();
  const double s = terrain.soil_grid_spacing;
  const int32_t C = terrain.soil_columns_per_tile, nx = SoilColumnsX(terrain), ny = SoilColumnsY(terrain);
  const bool pooled = n >= kPooledSoilPoints;
  auto in_blocks = [&](auto&& f) {  // f(first, last) over [0, n)
    if (!pooled) return f(size_t(0), n);
    query_pool_->ParallelFor((n + kSoilPointBlock - 1) / kSoilPointBlock, [&](size_t b, int) {
      f(b * kSoilPointBlock, std::min(n, (b + 1) * kSoilPointBlock));
    });
  };
  auto clamp_i = [&](int32_t i) { return std::clamp(i, 0, nx - 1); };
  auto clamp_j = [&](int32_t j) { return std::clamp(j, 0, ny - 1); };
  // A point reads the columns (i0, j0) to (i0 + 1, j0 + 1), clamped to the grid, at
  // fractions fu, fv between them; they lie in the tiles (ta, tb) to (ta + 1, tb + 1)
  // where bit 0 (1) of `across` says that the second column (row) is the next tile's.
  StepTraceSpan corners_span("soil.corners");
  SoilSampleScratch& k = sample_scratch_;
  for (std::vector<int32_t>* v : {&k.ci, &k.cj, &k.ta, &k.tb}) v->resize(n);
  k.cu.resize(n);
  k.cv.resize(n);
  k.across.resize(n);
  int32_t *ci = k.ci.data(), *cj = k.cj.data(), *ta = k.ta.data(), *tb = k.tb.data();
  float *cu = k.cu.data(), *cv = k.cv.data();
  uint8_t* across = k.across.data();
  in_blocks([&](size_t first, size_t last) {
    for (size_t p = first; p < last; ++p) {
      const double u = lx[p] / s - 0.5, v = ly[p] / s - 0.5;
      const int32_t i0 = int32_t(std::floor(u)), j0 = int32_t(std::floor(v));
      ci[p] = i0;
      cj[p] = j0;
      cu[p] = float(u - i0);
      cv[p] = float(v - j0);
      const int32_t a0 = clamp_i(i0) / C, a1 = clamp_i(i0 + 1) / C, b0 = clamp_j(j0) / C, b1 = clamp_j(j0 + 1) / C;
      ta[p] = a0;
      tb[p] = b0;
      across[p] = uint8_t((a1 != a0 ? 1 : 0) | (b1 != b0 ? 2 : 0));
    }
  });
  corners_span.End();
  // 1. The tiles the points read, in the box of tiles around them.
  StepTraceSpan tiles_span("soil.tiles");
  RefreshPresence();
  int32_t tx0 = INT32_MAX, tx1 = INT32_MIN, ty0 = INT32_MAX, ty1 = INT32_MIN;
  for (size_t p = 0; p < n; ++p) {
    tx0 = std::min(tx0, ta[p]);
    tx1 = std::max(tx1, ta[p] + (across[p] & 1));
    ty0 = std::min(ty0, tb[p]);
    ty1 = std::max(ty1, tb[p] + (across[p] >> 1));
  }
  const size_t box_x = size_t(tx1 - tx0 + 1), box = box_x * size_t(ty1 - ty0 + 1);
  // A dense box where the points fill it; a sorted list of the tiles read where they
  // are scattered over a large one.
  const bool dense = box <= 2 * n + 256;
  std::vector<SoilEntry*> dense_entries(dense ? box : 0, nullptr);
  std::vector<uint8_t> read(dense ? box : 0, 0);
  struct Read {
    uint64_t packed;
    int32_t tx, ty;
    SoilEntry* entry;
  };
  std::vector<Read> sparse;
  int32_t last_tiles[3] = {-1, -1, -1};  // the tiles of the point before
  auto each_tile = [&](size_t p, auto&& f) {
    const int32_t a0 = ta[p], b0 = tb[p], a1 = a0 + (across[p] & 1), b1 = b0 + (across[p] >> 1);
    if (a0 == last_tiles[0] && b0 == last_tiles[1] && across[p] == last_tiles[2]) return;
    last_tiles[0] = a0, last_tiles[1] = b0, last_tiles[2] = across[p];
    f(a0, b0);
    if (a1 != a0) f(a1, b0);
    if (b1 != b0) {
      f(a0, b1);
      if (a1 != a0) f(a1, b1);
    }
  };
  for (size_t p = 0; p < n; ++p) {
    each_tile(p, [&](int32_t tx, int32_t ty) {
      if (dense) {
        read[size_t(ty - ty0) * box_x + size_t(tx - tx0)] = 1;
      } else {
        sparse.push_back(Read{PackTileKey(TileKey{terrain.grid.terrain, tx, ty}), tx, ty, nullptr});
      }
    });
  }
  if (!dense) {
    std::sort(sparse.begin(), sparse.end(), [](const Read& a, const Read& b) { return a.packed < b.packed; });
    sparse.erase(std::unique(sparse.begin(), sparse.end(), [](const Read& a, const Read& b) { return a.packed == b.packed; }),
                 sparse.end());
  }
  tiles_span.End();
  StepTraceSpan resolve_span("soil.resolve");
  const std::vector<float> thickness = Thickness(terrain);
  // Each tile read: its entry where it holds soil state (its kept sinkage current),
  // else null (no load has been there).
  auto resolve = [&](int32_t tx, int32_t ty, SoilEntry** out) -> Status {
    const TileKey key{terrain.grid.terrain, tx, ty};
    const uint8_t* presence = Presence(terrain, key);
    if (presence && *presence == 1) return Status::Ok();
    StatusOr<SoilEntry*> found = SoilEntryFor(terrain, key, false);
    if (!found.ok()) return found.status();
    if (!(*found)->exists) return Status::Ok();
    KeepSinkage(*found, thickness.data());
    *out = *found;
    return Status::Ok();
  };
  if (dense) {
    for (size_t b = 0; b < box; ++b) {
      if (!read[b]) continue;
      VTIM_RETURN_IF_ERROR(resolve(tx0 + int32_t(b % box_x), ty0 + int32_t(b / box_x), &dense_entries[b]));
    }
  } else {
    for (Read& r : sparse) VTIM_RETURN_IF_ERROR(resolve(r.tx, r.ty, &r.entry));
  }
  auto entry_of = [&](int32_t tx, int32_t ty) -> const SoilEntry* {
    if (dense) return dense_entries[size_t(ty - ty0) * box_x + size_t(tx - tx0)];
    const uint64_t packed = PackTileKey(TileKey{terrain.grid.terrain, tx, ty});
    auto it = std::lower_bound(sparse.begin(), sparse.end(), packed,
                               [](const Read& r, uint64_t k) { return r.packed < k; });
    return it->entry;
  };
  resolve_span.End();
  // 2. Every point from the tiles, which nothing changes while the lock is held.
  StepTraceSpan sample_span("soil.sample");
  auto sample = [&](size_t first, size_t last) {
    bool has_last = false;
    int32_t last_i0 = 0, last_j0 = 0;
    float h[2][2] = {};
    for (size_t p = first; p < last; ++p) {
      const int32_t i0 = ci[p], j0 = cj[p];
      const float fu = cu[p], fv = cv[p];
      // A tire's candidates lie close together: most points fall between the same
      // four columns as the one before.
      if (!has_last || i0 != last_i0 || j0 != last_j0) {
        for (int b = 0; b < 2; ++b) {
          for (int a = 0; a < 2; ++a) {
            const int32_t I = clamp_i(i0 + a), J = clamp_j(j0 + b);
            const SoilEntry* e = entry_of(I / C, J / C);
            h[b][a] = e ? ColumnChange(thickness, e->tile, e->sinkage.data(), size_t(J % C) * C + size_t(I % C)) : 0.0f;
          }
        }
        has_last = true;
        last_i0 = i0;
        last_j0 = j0;
      }
      change[p] = (1 - fv) * ((1 - fu) * h[0][0] + fu * h[0][1]) + fv * ((1 - fu) * h[1][0] + fu * h[1][1]);
      slope_x[p] += float(((1 - fv) * (h[0][1] - h[0][0]) + fv * (h[1][1] - h[1][0])) / s);
      slope_y[p] += float(((1 - fu) * (h[1][0] - h[0][0]) + fu * (h[1][1] - h[0][1])) / s);
    }
  };
  in_blocks(sample);
  return Status::Ok();
}

void KeepSinkage(SoilEntry* e, const float* h0) {
  if (e->sinkage.size() == e->tile.column.size()) return;
  e->sinkage.resize(e->tile.column.size());
  for (size_t c = 0; c < e->sinkage.size(); ++c) {
    e->sinkage[c] = ColumnSinkage(e->tile.nodes.data() + c * size_t(e->tile.layers), h0, e->tile.layers);
  }
}

namespace {
uint64_t CapacityBytes(const SoilTile& t) {
  return t.soil_class.capacity() + t.column.capacity() * sizeof(SoilColumn) + t.nodes.capacity() * sizeof(SoilNode);
}
}  // namespace

SoilTile TerrainEngine::TakeSpareTile() {
  if (spare_tiles_.empty()) return SoilTile();
  SoilTile t = std::move(spare_tiles_.back());
  spare_tiles_.pop_back();
  const uint64_t bytes = CapacityBytes(t);
  spare_bytes_ -= bytes;
  budget_.Release(bytes);
  return t;
}

void TerrainEngine::KeepSpareTile(SoilTile&& tile) {
  const uint64_t bytes = CapacityBytes(tile);
  if (bytes == 0 || spare_bytes_ + bytes > kKeptSpareBytes) return;
  if (!budget_.Reserve(bytes, "kept soil tile buffers").ok()) return;
  spare_bytes_ += bytes;
  spare_tiles_.push_back(std::move(tile));
}

Status TerrainEngine::TakeWrite(const std::vector<SoilEntry*>& entries, uint64_t durable_step, bool checkpoint,
                                SoilWrite* w) {
  w->ticket = ++write_ticket_;
  w->durable_step = durable_step;
  w->checkpoint = checkpoint;
  w->tiles.clear();
  w->written.clear();
  w->tags.clear();
  for (const auto& [session, tag] : unwritten_tags_) {
    if (tag.step <= durable_step) w->tags.push_back(tag);
  }
  // Nodes kept elsewhere (the device) come back first; failing that is a failed write.
  VTIM_RETURN_IF_ERROR(backend_->FetchNodes(entries));
  for (SoilEntry* e : entries) {
    w->tiles.push_back(&e->tile);
    w->written.emplace_back(PackTileKey(e->tile.key), e->generation);
  }
  return Status::Ok();
}

void TerrainEngine::FinishWrite(const SoilWrite& w, const Status& written) {
  // A later write that already ended holds all this one held: its outcome stands.
  const bool latest = w.ticket > ended_ticket_;
  if (latest) ended_ticket_ = w.ticket;
  if (!written.ok()) {
    ++soil_stats_.write_failures;
    if (!latest) return;
    if (write_error_.ok()) {
      std::cerr << "vtim: writing the soil state failed; steps are refused until a write succeeds "
                   "(Query and ReadRegion are served): "
                << written.ToString() << std::endl;
    }
    write_error_ = written;
    write_failed_at_ = std::chrono::steady_clock::now();
    return;
  }
  if (latest && !write_error_.ok()) {
    std::cerr << "vtim: the soil state was written again (through step " << w.durable_step
              << "); steps are accepted" << std::endl;
    write_error_ = Status::Ok();
  }
  // A tile a step changed after it was taken stays dirty: the next write has it.
  for (const auto& [packed, generation] : w.written) {
    auto it = soil_.find(packed);
    if (it != soil_.end() && it->second.generation == generation) it->second.dirty = false;
  }
  // A session that stepped again meanwhile keeps its newer tag for the next write.
  for (const StepTag& t : w.tags) {
    auto it = unwritten_tags_.find(t.session);
    if (it != unwritten_tags_.end() && it->second.sequence == t.sequence && it->second.step == t.step) {
      unwritten_tags_.erase(it);
    }
  }
  soil_stats_.soil_tiles_written += w.tiles.size();
  written_step_ = std::max(written_step_, w.durable_step);
  if (w.checkpoint) {
    ++soil_stats_.checkpoints;
    soil_stats_.durable_step = std::max(soil_stats_.durable_step, w.durable_step);
  }
}

Status TerrainEngine::WriteBack(std::vector<SoilEntry*>& entries, uint64_t durable_step, bool checkpoint) {
  bool tags = false;
  for (const auto& [session, tag] : unwritten_tags_) tags = tags || tag.step <= durable_step;
  if (entries.empty() && !tags && durable_step == written_step_ && write_error_.ok()) {
    if (checkpoint) {
      ++soil_stats_.checkpoints;
      soil_stats_.durable_step = std::max(soil_stats_.durable_step, durable_step);
    }
    return Status::Ok();
  }
  std::lock_guard<std::mutex> write(write_mu_);
  SoilWrite w;
  Status written = TakeWrite(entries, durable_step, checkpoint, &w);
  if (written.ok()) written = source_->WriteSoilTiles(w.tiles, w.durable_step, w.tags);
  FinishWrite(w, written);
  return written;
}

Status TerrainEngine::WriteAllDirty(size_t* written) {
  std::vector<SoilEntry*> dirty;
  for (auto& [key, e] : soil_) {
    if (e.dirty) dirty.push_back(&e);
  }
  VTIM_RETURN_IF_ERROR(WriteBack(dirty, soil_stats_.steps, true));
  if (written) *written = dirty.size();
  return Status::Ok();
}

Status TerrainEngine::StepsAllowed() {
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

Status TerrainEngine::EvictSoil() {
  size_t existing = 0;
  for (const auto& [key, e] : soil_) existing += e.exists ? 1 : 0;
  if (soil_.size() - existing > 65536) {  // forget where there is no soil state; it is cheap to ask again
    for (auto it = soil_.begin(); it != soil_.end();) it = it->second.exists ? std::next(it) : soil_.erase(it);
  }
  // The soil clock kWorkingSetPasses passes ago: tiles used since are the steps'
  // working set.
  uint64_t& ring = pass_clock_[soil_stats_.soil_passes % kWorkingSetPasses];
  const uint64_t working_since = ring;
  ring = soil_clock_;
  const size_t cap = options_.soil_cache_tiles;
  if (existing <= cap) return Status::Ok();
  std::vector<std::pair<uint64_t, uint64_t>> by_age;  // (last use, key) of the tiles with state
  for (const auto& [key, e] : soil_) {
    if (e.exists) by_age.emplace_back(e.last_use, key);
  }
  std::sort(by_age.begin(), by_age.end());
  const size_t drop = existing - cap / 2;  // down to half
  // The least recently used tiles that the source holds as they are (not dirty) go
  // without a write: the file keeps the state after one whole step.
  std::vector<uint64_t> victims;
  for (const auto& [use, key] : by_age) {
    if (victims.size() == drop) break;
    if (!soil_.at(key).dirty) victims.push_back(key);
  }
  if (victims.size() < existing - cap) {
    // Too few: a checkpoint, every changed tile in one transaction, then the least
    // recently used go. A failed write keeps everything in memory; FinishWrite said
    // so, and steps are refused until a write succeeds (StepsAllowed).
    if (!WriteAllDirty().ok()) return Status::Ok();
    victims.clear();
    for (size_t k = 0; k < drop; ++k) victims.push_back(by_age[k].second);
  }
  size_t working = 0;  // victims the last passes used: they will be read again soon
  for (uint64_t key : victims) {
    auto it = soil_.find(key);
    working += it->second.last_use > working_since ? 1 : 0;
    backend_->DropNodes(&it->second);
    KeepSpareTile(std::move(it->second.tile));
    soil_.erase(it);
  }
  soil_stats_.evictions_soil += victims.size();
  const auto now = std::chrono::steady_clock::now();
  if (working > 0 && (!small_cache_warned_ || now - small_cache_warned_at_ > std::chrono::seconds(60))) {
    small_cache_warned_ = true;
    small_cache_warned_at_ = now;
    std::cerr << "vtim: the soil cache (--soil-cache-tiles " << cap << ") is smaller than the steps' working set: "
              << "an eviction dropped " << working << " of " << victims.size() << " soil tiles used in the last "
              << kWorkingSetPasses << " passes, which will be read (and written) again; raise --soil-cache-tiles"
              << std::endl;
  }
  return Status::Ok();
}

Status TerrainEngine::Checkpoint(CheckpointResult* result) {
  // A source that cannot be written says so, also when nothing is waiting to be written.
  VTIM_RETURN_IF_ERROR(source_->CheckWritable());
  std::lock_guard<std::mutex> one(checkpoint_mu_);
  // Under the step and soil locks (no step half-applied), the state after the last
  // step is copied out; the write lock is taken before they are released, so that
  // writes reach the source in the order their state was taken. The write itself
  // holds neither: steps, queries and ReadRegion go on meanwhile.
  SoilWrite w;
  std::vector<SoilTile> copies;
  MemoryReservation copy_memory;
  std::unique_lock<std::mutex> write(write_mu_, std::defer_lock);
  Status written;
  {
    std::lock_guard<std::mutex> step(step_mu_);
    std::lock_guard<std::mutex> lock(soil_mu_);
    std::vector<SoilEntry*> dirty;
    uint64_t bytes = 0;
    for (auto& [key, e] : soil_) {
      if (!e.dirty) continue;
      dirty.push_back(&e);
      bytes += e.tile.nodes.size() * sizeof(SoilNode) + e.tile.column.size() * sizeof(SoilColumn) +
               e.tile.soil_class.size();
    }
    const uint64_t durable = soil_stats_.steps;
    // Where the copy does not fit the memory budget, the tiles are written from where
    // they are, under the locks, as an eviction writes them.
    Status room = budget_.Reserve(bytes, "a checkpoint's copy of " + std::to_string(dirty.size()) + " soil tiles");
    if (!room.ok() || dirty.empty()) {
      VTIM_RETURN_IF_ERROR(WriteBack(dirty, durable, true));
      if (result) {
        result->durable_step = durable;
        result->tiles_written = dirty.size();
      }
      return Status::Ok();
    }
    copy_memory = MemoryReservation(&budget_, bytes);
    written = TakeWrite(dirty, durable, true, &w);
    if (written.ok()) {
      // Into kept buffers where there are (no page faults), on the step pool, which
      // no step uses while the step lock is held.
      copies.resize(dirty.size());
      for (SoilTile& c : copies) c = TakeSpareTile();
      pool_->ParallelFor(dirty.size(), [&](size_t i, int) { copies[i] = dirty[i]->tile; });
      for (size_t i = 0; i < dirty.size(); ++i) w.tiles[i] = &copies[i];
    }
    write.lock();
  }
  if (written.ok()) written = source_->WriteSoilTiles(w.tiles, w.durable_step, w.tags);
  write.unlock();
  std::unique_lock<std::mutex> lock(soil_mu_);
  FinishWrite(w, written);
  copy_memory.Reset();  // the copies' room goes to the kept buffers
  const int32_t columns = copies.empty() ? 0 : copies[0].columns, layers = copies.empty() ? 0 : copies[0].layers;
  for (SoilTile& c : copies) KeepSpareTile(std::move(c));
  // As many buffers again as tiles were first touched since the last checkpoint,
  // faulted in here, off every lock: the next first touches and the next copy take
  // them (a step that finds none faults its own in under the soil lock).
  const uint64_t created = soil_stats_.soil_tiles_created - created_at_checkpoint_;
  created_at_checkpoint_ = soil_stats_.soil_tiles_created;
  const uint64_t tile_bytes = uint64_t(columns) * uint64_t(columns) * (1 + sizeof(SoilColumn) + uint64_t(layers) * sizeof(SoilNode));
  const uint64_t room = tile_bytes == 0 || spare_bytes_ >= kKeptSpareBytes ? 0 : (kKeptSpareBytes - spare_bytes_) / tile_bytes;
  std::vector<SoilTile> fresh(std::min(created, room));
  lock.unlock();
  for (SoilTile& t : fresh) t.Resize(columns, layers);
  lock.lock();
  for (SoilTile& t : fresh) KeepSpareTile(std::move(t));
  lock.unlock();
  VTIM_RETURN_IF_ERROR(written);
  if (result) {
    result->durable_step = w.durable_step;
    result->tiles_written = w.tiles.size();
  }
  return Status::Ok();
}

StatusOr<StepTag> TerrainEngine::LastStepTag(const std::string& session) {
  {
    std::lock_guard<std::mutex> lock(soil_mu_);
    auto it = unwritten_tags_.find(session);
    if (it != unwritten_tags_.end()) return it->second;
  }
  return source_->LastStepTag(session);
}

Status TerrainEngine::CreateSnapshot(uint32_t terrain, const std::string& name) {
  VTIM_RETURN_IF_ERROR(TerrainById(terrain).status());
  std::lock_guard<std::mutex> one(checkpoint_mu_);
  std::lock_guard<std::mutex> step(step_mu_);
  std::lock_guard<std::mutex> lock(soil_mu_);
  VTIM_RETURN_IF_ERROR(WriteAllDirty());
  std::lock_guard<std::mutex> write(write_mu_);
  return source_->CreateSnapshot(terrain, name);
}

Status TerrainEngine::ListSnapshots(uint32_t terrain, std::vector<SnapshotInfo>* out) {
  VTIM_RETURN_IF_ERROR(TerrainById(terrain).status());
  return source_->ListSnapshots(terrain, out);
}

Status TerrainEngine::ResetToSnapshot(uint32_t terrain, const std::string& name) {
  VTIM_RETURN_IF_ERROR(TerrainById(terrain).status());
  std::lock_guard<std::mutex> one(checkpoint_mu_);
  std::lock_guard<std::mutex> step(step_mu_);
  std::lock_guard<std::mutex> lock(soil_mu_);
  // Write the other terrains' changes first: the reset must not lose them.
  std::vector<SoilEntry*> others;
  for (auto& [key, e] : soil_) {
    if (e.dirty && e.tile.key.terrain != terrain) others.push_back(&e);
  }
  // Not a checkpoint: this terrain's changes are not written, so the durable step stays.
  VTIM_RETURN_IF_ERROR(WriteBack(others, written_step_));
  {
    std::lock_guard<std::mutex> write(write_mu_);
    VTIM_RETURN_IF_ERROR(source_->ResetToSnapshot(terrain, name));
  }
  quarantine_.ReleaseSoil(terrain);
  presence_.erase(terrain);
  for (auto it = soil_.begin(); it != soil_.end();) {
    if (it->second.tile.key.terrain != terrain && it->second.exists) {
      ++it;
      continue;
    }
    backend_->DropNodes(&it->second);
    it = soil_.erase(it);
  }
  return Status::Ok();
}

Status TerrainEngine::ReadRegion(uint32_t terrain, const LocalBox& box, std::vector<RegionTile>* out) {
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
      VTIM_RETURN_IF_ERROR(backend_->FetchNodes({*e}));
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

}  // namespace vtim
