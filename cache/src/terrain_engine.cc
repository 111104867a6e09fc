#include "vtim/cache/terrain_engine.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <sstream>

#include "vtim/base/quote.h"
#include "vtim/cache/cpu_backend.h"
#include "vtim/cache/step_trace.h"
#include "vtim/mechanics/surface.h"

namespace vtim {
namespace {

std::string Point(size_t i, double x, double y) {
  std::ostringstream m;
  m.precision(12);
  m << "point " << i << " (x[" << i << "] = " << x << ", y[" << i << "] = " << y << ")";
  return m.str();
}

// Queries of this many points and more evaluate the surface on the query pool, in
// blocks of kQueryBlock points.
constexpr size_t kPooledQueryPoints = 8192;
constexpr size_t kQueryBlock = 2048;

size_t TileBytes(const SurfaceTile& t, const std::vector<NurbsPatch>& patches) {
  size_t b = t.height.size() * 4 + t.rci.size() * 4 + t.uscs.size() + t.road.size() * 4;
  for (const NurbsPatch& p : patches) b += sizeof(p.header) + p.data.size() * 4;
  return b;
}

}  // namespace

TerrainEngine::TerrainEngine(TileSource* source, const EngineOptions& options)
    : source_(source),
      options_(options),
      budget_(options.memory_budget_bytes),
      resident_(options.cache_tiles),
      slots_(options.cache_tiles),
      pool_(std::make_unique<ThreadPool>(options.step_threads)),
      query_pool_(std::make_unique<ThreadPool>(options.query_threads)),
      backend_(std::make_unique<CpuBackend>(pool_.get())) {
  stats_.capacity_tiles = options.cache_tiles;
  shared_ = source_->SharesSoilTiles();
  StatusOr<uint64_t> durable = source_->DurableStep();
  if (durable.ok()) {
    soil_stats_.steps = soil_stats_.durable_step = written_step_ = *durable;
    last_soil_ = soil_stats_;
  } else {
    start_error_ = durable.status().WithContext("reading the last durable step; steps are refused");
  }
}

TerrainEngine::~TerrainEngine() = default;

Status TerrainEngine::ReserveCaches() {
  std::vector<TerrainInfo> terrains;
  VTIM_RETURN_IF_ERROR(source_->ListTerrains(&terrains));
  uint64_t soil_tile = 0;
  for (const TerrainInfo& t : terrains) {
    const uint64_t columns = uint64_t(t.soil_columns_per_tile) * uint64_t(t.soil_columns_per_tile);
    soil_tile = std::max<uint64_t>(soil_tile, columns * (1 + sizeof(SoilColumn) +
                                                         t.layer_thickness.size() * sizeof(SoilNode)));
  }
  // A surface slot: heights, RCI and USCS of 64 x 64 cells and its patches, about 38 KiB.
  const uint64_t surface = uint64_t(options_.cache_tiles) * (uint64_t(38) << 10);
  const uint64_t soil = uint64_t(options_.soil_cache_tiles) * soil_tile;
  VTIM_RETURN_IF_ERROR(budget_.Reserve(
      surface + soil, "the tile caches (--cache-tiles " + std::to_string(options_.cache_tiles) + ": " +
                          MebibyteText(surface) + "; --soil-cache-tiles " + std::to_string(options_.soil_cache_tiles) +
                          ": " + MebibyteText(soil) + ")"));
  caches_memory_ = MemoryReservation(&budget_, surface + soil);
  return Status::Ok();
}

void TerrainEngine::UseBackend(std::unique_ptr<StepBackend> backend) { backend_ = std::move(backend); }

SurfaceLoader TerrainEngine::surface_loader() {
  return [this](const TerrainGrid& grid, const TileKey& key, SurfaceTile* tile, std::vector<NurbsPatch>* patches) {
    Loaded loaded;
    VTIM_RETURN_IF_ERROR(LoadTile(grid, key, &loaded));
    *tile = std::move(loaded.tile);
    *patches = std::move(loaded.patches);
    return Status::Ok();
  };
}

Status TerrainEngine::ListTerrains(std::vector<TerrainInfo>* out) {
  std::vector<TerrainInfo> list;
  VTIM_RETURN_IF_ERROR(source_->ListTerrains(&list));
  std::lock_guard<std::mutex> lock(mu_);
  terrains_ = list;
  *out = std::move(list);
  return Status::Ok();
}

StatusOr<TerrainInfo> TerrainEngine::FindTerrain(const std::string& name) {
  for (int attempt = 0; attempt < 2; ++attempt) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (const TerrainInfo& t : terrains_) {
        if (t.name == name) return t;
      }
    }
    if (attempt == 0) {
      std::vector<TerrainInfo> list;
      VTIM_RETURN_IF_ERROR(ListTerrains(&list));
    }
  }
  return Status::NotFound("no terrain named " + QuoteUserText(name));
}

StatusOr<TerrainInfo> TerrainEngine::TerrainById(uint32_t id) {
  for (int attempt = 0; attempt < 2; ++attempt) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      for (const TerrainInfo& t : terrains_) {
        if (t.grid.terrain == id) return t;
      }
    }
    if (attempt == 0) {
      std::vector<TerrainInfo> list;
      VTIM_RETURN_IF_ERROR(ListTerrains(&list));
    }
  }
  return Status::NotFound("no terrain with id " + std::to_string(id));
}

Status TerrainEngine::LoadTile(const TerrainGrid& grid, const TileKey& key, Loaded* out) {
  VTIM_RETURN_IF_ERROR(quarantine_.Check(TileQuarantine::Kind::kSurface, key));
  Status s = source_->ReadSurfaceTile(key, &out->tile);
  // Every tile of a terrain's extent is written at import: a missing one is lost data.
  if (s.code() == Status::Code::kNotFound) s = Status::Corruption(s.message());
  if (s.ok() && out->tile.cells != grid.tile_cells) {
    s = Status::Corruption("tile (" + std::to_string(key.tx) + ", " + std::to_string(key.ty) + ") has " +
                           std::to_string(out->tile.cells) + " cells, its terrain " + std::to_string(grid.tile_cells));
  }
  if (s.ok()) s = source_->ReadRoadBlock(key, &out->tile.road);
  if (s.ok()) {
    const double size = grid.tile_size();
    const LocalBox box{key.tx * size, key.ty * size, (key.tx + 1) * size, (key.ty + 1) * size};
    s = source_->FindPatches(key.terrain, box, &out->patches);
  }
  if (s.code() == Status::Code::kCorruption) {
    StatusOr<TerrainInfo> t = TerrainById(key.terrain);
    return quarantine_.Add(TileQuarantine::Kind::kSurface, key, t.ok() ? t->name : "#" + std::to_string(key.terrain), s);
  }
  return s;
}

StatusOr<uint32_t> TerrainEngine::TakeSlot() {
  uint32_t best = kTileHashMiss;
  for (uint32_t i = 0; i < slots_.size(); ++i) {
    const Slot& s = slots_[i];
    if (!s.used) return i;
    if (s.pins == 0 && (best == kTileHashMiss || s.last_use < slots_[best].last_use)) best = i;
  }
  if (best == kTileHashMiss) {
    return Status::ResourceExhausted("all " + std::to_string(slots_.size()) +
                                     " tile cache slots are in use by concurrent requests; raise the cache size");
  }
  Slot& s = slots_[best];
  resident_.Erase(s.key);
  s.used = false;
  s.tile = SurfaceTile();
  s.patches.clear();
  ++stats_.evictions;
  return best;
}

Status TerrainEngine::Acquire(const TerrainGrid& grid, const std::vector<TileKey>& keys, size_t first, size_t last,
                          std::vector<uint32_t>* slot_of) {
  std::vector<size_t> missing;
  {
    std::lock_guard<std::mutex> lock(mu_);
    for (size_t u = first; u < last; ++u) {
      const uint32_t s = resident_.Find(keys[u]);
      if (s == kTileHashMiss) {
        (*slot_of)[u] = kTileHashMiss;
        missing.push_back(u);
        continue;
      }
      ++slots_[s].pins;
      slots_[s].last_use = ++clock_;
      (*slot_of)[u] = s;
      ++stats_.hits;
    }
  }
  // Page in outside the lock: the source may be slow (SQLite, disk).
  std::vector<Loaded> loaded(missing.size());
  Status status;
  for (size_t m = 0; m < missing.size() && status.ok(); ++m) {
    loaded[m].unique_index = missing[m];
    status = LoadTile(grid, keys[missing[m]], &loaded[m]);
  }
  std::lock_guard<std::mutex> lock(mu_);
  for (size_t m = 0; m < loaded.size() && status.ok(); ++m) {
    const size_t u = loaded[m].unique_index;
    uint32_t s = resident_.Find(keys[u]);
    if (s == kTileHashMiss) {  // not paged in by another request meanwhile
      StatusOr<uint32_t> taken = TakeSlot();
      if (!taken.ok()) {
        status = taken.status();
        break;
      }
      s = *taken;
      Slot& slot = slots_[s];
      slot.key = keys[u];
      slot.used = true;
      slot.tile = std::move(loaded[m].tile);
      slot.patches = std::move(loaded[m].patches);
      slot.patch_headers.clear();
      slot.patch_data.clear();
      for (const NurbsPatch& p : slot.patches) {
        slot.patch_headers.push_back(&p.header);
        slot.patch_data.push_back(p.data.data());
      }
      resident_.Insert(slot.key, s);
      ++stats_.misses;
      stats_.bytes_paged_in += TileBytes(slot.tile, slot.patches);
    } else {
      ++stats_.hits;
    }
    ++slots_[s].pins;
    slots_[s].last_use = ++clock_;
    (*slot_of)[u] = s;
  }
  stats_.resident_tiles = resident_.size();
  if (!status.ok()) {
    for (size_t u = first; u < last; ++u) {
      if ((*slot_of)[u] != kTileHashMiss) --slots_[(*slot_of)[u]].pins;
      (*slot_of)[u] = kTileHashMiss;
    }
  }
  return status;
}

void TerrainEngine::Release(const std::vector<uint32_t>& slot_of, size_t first, size_t last) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    for (size_t u = first; u < last; ++u) --slots_[slot_of[u]].pins;
  }
  released_.notify_all();
}

Status TerrainEngine::Query(const QueryBatch& batch, QueryResult* result) {
  *result = QueryResult();
  if (batch.count > options_.max_query_points) {
    return Status::ResourceExhausted("a query holds " + std::to_string(batch.count) + " points; the limit is " +
                                     std::to_string(options_.max_query_points));
  }
  StatusOr<TerrainInfo> terrain = TerrainById(batch.terrain);
  if (!terrain.ok()) return terrain.status();
  const TerrainGrid& grid = terrain->grid;
  const size_t n = batch.count;
  std::vector<double> lx(n), ly(n);
  for (size_t i = 0; i < n; ++i) {
    const double x = batch.x[i], y = batch.y[i];
    if (!std::isfinite(x) || !std::isfinite(y)) {
      return Status::InvalidArgument(Point(i, x, y) + ": coordinates must be finite");
    }
    lx[i] = x - grid.origin_x;
    ly[i] = y - grid.origin_y;
    if (!grid.ContainsServed(lx[i], ly[i])) {
      std::ostringstream m;
      m.precision(12);
      m << Point(i, x, y) << " is outside terrain '" << terrain->name << "', whose extent is x in ["
        << grid.served_min_x() << ", " << grid.served_max_x() << "], y in [" << grid.served_min_y() << ", "
        << grid.served_max_y() << "]";
      return Status::OutOfRange(m.str());
    }
    // In the edge margin (a DEM's outer half pixel) the ground is the edge's, carried
    // outward: the point is answered as the nearest point of the nodes' rectangle.
    lx[i] = std::clamp(lx[i], 0.0, grid.width());
    ly[i] = std::clamp(ly[i], 0.0, grid.height());
  }
  Status s = QueryLocal(*terrain, lx.data(), ly.data(), n, batch.fields == 0 ? kQueryAll : batch.fields, true, result);
  if (!s.ok()) {
    *result = QueryResult();
    return s;
  }
  std::lock_guard<std::mutex> lock(mu_);
  ++stats_.queries;
  stats_.points += n;
  return Status::Ok();
}

Status TerrainEngine::EvaluateSurface(const TerrainGrid& grid, const SurfacePoints& p) {
  StatusOr<bool> answered = backend_->EvaluateSurface(grid, p);
  if (!answered.ok()) return answered.status();
  return *answered ? Status::Ok() : EvaluateOnHost(grid, p);
}

Status TerrainEngine::EvaluateOnHost(const TerrainGrid& grid, const SurfacePoints& p) {
  const double *lx = p.lx, *ly = p.ly;
  const size_t n = p.n;
  double* base = p.base;
  float *slope_x = p.slope_x, *slope_y = p.slope_y, *rci = p.rci;
  uint8_t* uscs = p.uscs;
  // Map: each point to its tile key; reduce: the unique keys (spatial hash).
  std::vector<uint32_t> unique_of(n);
  std::vector<TileKey> unique;
  TileHashTable dedupe(uint32_t(std::min<size_t>(n, size_t(grid.tiles_x()) * grid.tiles_y()) + 1));
  // A point in the tile of the point before (a tire's candidates lie in one or two)
  // takes its number without a look-up: the same numbers in the same order.
  TileKey last{};
  for (size_t i = 0; i < n; ++i) {
    const TileKey key = grid.TileOfLocal(lx[i], ly[i]);
    if (i > 0 && key == last) {
      unique_of[i] = unique_of[i - 1];
      continue;
    }
    last = key;
    unique_of[i] = dedupe.Insert(key, uint32_t(unique.size()));
    if (unique_of[i] == unique.size()) unique.push_back(key);
  }
  const bool heights = base != nullptr;
  // Passes of at most half the pool, so that concurrent queries can share it.
  const size_t per_pass = std::max<size_t>(1, options_.cache_tiles / 2);
  std::vector<uint32_t> slot_of(unique.size(), kTileHashMiss);
  const float h = float(grid.spacing);
  const int cells = grid.tile_cells;
  for (size_t first = 0; first < unique.size(); first += per_pass) {
    const size_t last = std::min(unique.size(), first + per_pass);
    // When concurrent queries hold every slot, wait for them to release some.
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(2);
    Status acquired;
    while (true) {
      acquired = Acquire(grid, unique, first, last, &slot_of);
      if (acquired.code() != Status::Code::kResourceExhausted || std::chrono::steady_clock::now() > deadline) break;
      std::unique_lock<std::mutex> lock(mu_);
      released_.wait_for(lock, std::chrono::milliseconds(5));
    }
    VTIM_RETURN_IF_ERROR(acquired);
    auto point = [&](size_t i) {
      const uint32_t u = unique_of[i];
      if (u < first || u >= last) return;
      const Slot& slot = slots_[slot_of[u]];  // pinned: unchanged while it is read
      SurfaceTileView view;
      view.base = HaloGridView{slot.tile.height.data(), HeightStride(cells), kHaloLow, cells, h, grid.interpolation};
      view.origin_x = float(slot.key.tx * grid.tile_size());
      view.origin_y = float(slot.key.ty * grid.tile_size());
      view.patch_count = int(slot.patch_headers.size());
      view.patch_headers = slot.patch_headers.data();
      view.patch_data = slot.patch_data.data();
      view.road = slot.tile.road.empty() ? nullptr : slot.tile.road.data();
      if (heights) {
        const SurfaceSample s = EvaluateUndisturbed(view, float(lx[i]), float(ly[i]));
        base[i] = grid.z_reference + double(s.height);
        slope_x[i] = s.dhdx;
        slope_y[i] = s.dhdy;
      }
      if (rci || uscs) {
        const int ci = std::clamp(int(std::floor((lx[i] - view.origin_x) / grid.spacing)), 0, cells - 1);
        const int cj = std::clamp(int(std::floor((ly[i] - view.origin_y) / grid.spacing)), 0, cells - 1);
        const size_t c = size_t(cj) * cells + ci;
        if (rci) rci[i] = slot.tile.rci[c];
        if (uscs) uscs[i] = slot.tile.uscs[c];
      }
    };
    // Large queries on the query pool, in blocks of points (each point writes only
    // its own outputs); small ones here, where handing them out would cost more.
    if (n < kPooledQueryPoints) {
      for (size_t i = 0; i < n; ++i) point(i);
    } else {
      query_pool_->ParallelFor((n + kQueryBlock - 1) / kQueryBlock, [&](size_t b, int) {
        for (size_t i = b * kQueryBlock; i < std::min(n, (b + 1) * kQueryBlock); ++i) point(i);
      });
    }
    Release(slot_of, first, last);
  }
  return Status::Ok();
}

Status TerrainEngine::QueryLocal(const TerrainInfo& terrain, const double* lx, const double* ly, size_t n, uint32_t fields,
                             bool with_soil, QueryResult* result) {
  const TerrainGrid& grid = terrain.grid;
  const bool heights = fields & (kQueryHeight | kQueryUndisturbedHeight | kQueryHeightChange | kQueryNormal);
  std::vector<double> base(heights ? n : 0);
  std::vector<float> slope_x(heights ? n : 0), slope_y(heights ? n : 0);
  if (fields & kQueryRci) result->rci.resize(n);
  if (fields & kQueryUscs) result->uscs.resize(n);

  SurfacePoints points;
  points.lx = lx;
  points.ly = ly;
  points.n = n;
  points.base = heights ? base.data() : nullptr;
  points.slope_x = heights ? slope_x.data() : nullptr;
  points.slope_y = heights ? slope_y.data() : nullptr;
  points.rci = (fields & kQueryRci) ? result->rci.data() : nullptr;
  points.uscs = (fields & kQueryUscs) ? result->uscs.data() : nullptr;
  StepTraceSpan evaluate_span("query.evaluate");
  VTIM_RETURN_IF_ERROR(EvaluateSurface(grid, points));
  evaluate_span.End();
  if (fields & kQueryGroundFilled) VTIM_RETURN_IF_ERROR(GroundFilled(terrain, lx, ly, n, &result->ground_filled));
  if (!heights) return Status::Ok();
  // The soil state's change in height and its slopes, where loads have been.
  std::vector<float> change(n, 0.0f);
  const bool has_soil_grid = terrain.soil_grid_spacing > 0 && terrain.soil_columns_per_tile > 0 &&
                             !terrain.layer_thickness.empty();
  StepTraceSpan soil_span("query.soil");
  if (with_soil && has_soil_grid) {
    std::lock_guard<std::mutex> lock(soil_mu_);
    VTIM_RETURN_IF_ERROR(SampleHeightChanges(terrain, lx, ly, n, change.data(), slope_x.data(), slope_y.data()));
  }
  soil_span.End();
  StepTraceSpan assemble_span("query.assemble");
  if (fields & kQueryHeight) {
    result->height.resize(n);
    for (size_t i = 0; i < n; ++i) result->height[i] = base[i] + double(change[i]);
  }
  if (fields & kQueryUndisturbedHeight) result->undisturbed_height = base;
  if (fields & kQueryHeightChange) result->height_change = change;
  if (fields & kQueryNormal) {
    result->normal_x.resize(n);
    result->normal_y.resize(n);
    result->normal_z.resize(n);
    for (size_t i = 0; i < n; ++i) {
      const Normal nrm = SurfaceNormal(SurfaceSample{0.0f, slope_x[i], slope_y[i]});
      result->normal_x[i] = nrm.x;
      result->normal_y[i] = nrm.y;
      result->normal_z[i] = nrm.z;
    }
  }
  return Status::Ok();
}

Status TerrainEngine::GroundFilled(const TerrainInfo& terrain, const double* lx, const double* ly, size_t n,
                                  std::vector<uint8_t>* out) {
  out->assign(n, 0);
  if (terrain.filled_nodes == 0) return Status::Ok();  // every node measured
  const TerrainGrid& g = terrain.grid;
  const int32_t N = g.tile_cells;
  // The masks of the tiles these points touch (points come in runs on one tile).
  TileKey last_key{g.terrain, -1, -1};
  std::shared_ptr<const std::vector<uint8_t>> mask;
  for (size_t k = 0; k < n; ++k) {
    // The nearest node: for a DEM, the pixel whose square holds the point.
    const int32_t i = std::clamp(int32_t(std::lround(lx[k] / g.spacing)), 0, g.nodes_x - 1);
    const int32_t j = std::clamp(int32_t(std::lround(ly[k] / g.spacing)), 0, g.nodes_y - 1);
    const TileKey key{g.terrain, std::min(i / N, g.tiles_x() - 1), std::min(j / N, g.tiles_y() - 1)};
    if (!mask || !(key == last_key)) {
      std::lock_guard<std::mutex> lock(filled_mu_);
      auto it = filled_masks_.find(key);
      if (it == filled_masks_.end()) {
        auto bits = std::make_shared<std::vector<uint8_t>>();
        VTIM_RETURN_IF_ERROR(source_->ReadFilledNodes(key, bits.get()));
        if (filled_masks_.size() >= kMaxFilledMasks) filled_masks_.clear();
        it = filled_masks_.emplace(key, std::move(bits)).first;
      }
      mask = it->second;
      last_key = key;
    }
    (*out)[k] = FilledNodeBit(*mask, N, i - key.tx * N, j - key.ty * N) ? 1 : 0;
  }
  return Status::Ok();
}

CacheStats TerrainEngine::stats() const {
  CacheStats s;
  {
    std::lock_guard<std::mutex> lock(mu_);
    s = stats_;
  }
  CacheStats soil;
  // A long step holds the soil lock: then the counters as the last call saw them,
  // so that monitoring never waits for a step.
  std::unique_lock<std::mutex> lock(soil_mu_, std::try_to_lock);
  if (lock.owns_lock()) {
    soil = soil_stats_;
    if (!start_error_.ok()) {
      soil.write_error = start_error_.ToString();
    } else if (!write_error_.ok()) {
      soil.write_error = write_error_.ToString();
    } else if (Status w = source_->CheckWritable(); !w.ok()) {
      soil.write_error = w.ToString();
    }
    soil.owned_tiles = uint32_t(owned_.size());
    soil.tiles_claimed = tiles_claimed_;
    soil.tiles_released = tiles_released_;
    for (const auto& [key, entry] : soil_) {
      soil.soil_tiles += entry.exists ? 1 : 0;
      soil.dirty_soil_tiles += entry.dirty ? 1 : 0;
    }
    lock.unlock();
    std::lock_guard<std::mutex> last(last_soil_mu_);
    last_soil_ = soil;
  } else {
    std::lock_guard<std::mutex> last(last_soil_mu_);
    soil = last_soil_;
  }
  s.steps = soil.steps;
  s.soil_passes = soil.soil_passes;
  s.soil_tiles_created = soil.soil_tiles_created;
  s.soil_tiles_written = soil.soil_tiles_written;
  s.evictions_soil = soil.evictions_soil;
  s.checkpoints = soil.checkpoints;
  s.durable_step = soil.durable_step;
  s.write_failures = soil.write_failures;
  s.write_error = soil.write_error;
  s.soil_tiles = soil.soil_tiles;
  s.dirty_soil_tiles = soil.dirty_soil_tiles;
  s.owned_tiles = soil.owned_tiles;
  s.tiles_claimed = soil.tiles_claimed;
  s.tiles_released = soil.tiles_released;
  s.quarantined = quarantine_.List();
  s.phases = soil.phases;
  backend_->AddStats(&s);
  return s;
}

}  // namespace vtim
