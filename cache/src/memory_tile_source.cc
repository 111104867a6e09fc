#include "vtim/cache/memory_tile_source.h"

#include "vtim/base/quote.h"

#include <algorithm>
#include <limits>

namespace vtim {

uint32_t MemoryTileSource::AddTerrain(TerrainInfo info, const TerrainRasters& rasters) {
  std::lock_guard<std::mutex> lock(mu_);
  info.grid.terrain = uint32_t(terrains_.size() + 1);
  float lo = std::numeric_limits<float>::max(), hi = std::numeric_limits<float>::lowest();
  for (float h : rasters.height) {
    lo = std::min(lo, h);
    hi = std::max(hi, h);
  }
  info.min_height = info.grid.z_reference + lo;
  info.max_height = info.grid.z_reference + hi;
  for (int32_t ty = 0; ty < info.grid.tiles_y(); ++ty) {
    for (int32_t tx = 0; tx < info.grid.tiles_x(); ++tx) {
      SurfaceTile t = CutSurfaceTile(info.grid, rasters, tx, ty);
      tiles_[t.key] = std::move(t);
    }
  }
  for (const TileRoadBlock& b : rasters.road_blocks) roads_[TileKey{info.grid.terrain, b.tx, b.ty}] = b.block;
  terrains_.push_back(info);
  return info.grid.terrain;
}

Status MemoryTileSource::ReadRoadBlock(const TileKey& key, std::vector<float>* block) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = roads_.find(key);
  if (it == roads_.end()) {
    block->clear();
  } else {
    *block = it->second;
  }
  return Status::Ok();
}

void MemoryTileSource::AddPatch(uint32_t terrain, NurbsPatch patch) {
  std::lock_guard<std::mutex> lock(mu_);
  patch.id = int64_t(patches_.size() + 1);
  patches_.emplace_back(terrain, std::move(patch));
  for (TerrainInfo& t : terrains_) {
    if (t.grid.terrain == terrain) ++t.nurbs_patch_count;
  }
}

uint64_t MemoryTileSource::tile_reads() const {
  std::lock_guard<std::mutex> lock(mu_);
  return tile_reads_;
}

Status MemoryTileSource::ListTerrains(std::vector<TerrainInfo>* out) {
  std::lock_guard<std::mutex> lock(mu_);
  *out = terrains_;
  return Status::Ok();
}

Status MemoryTileSource::ReadSurfaceTile(const TileKey& key, SurfaceTile* out) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = tiles_.find(key);
  if (it == tiles_.end()) {
    return Status::NotFound("terrain #" + std::to_string(key.terrain) + " tile (" + std::to_string(key.tx) + ", " +
                            std::to_string(key.ty) + ") is not stored");
  }
  ++tile_reads_;
  *out = it->second;
  return Status::Ok();
}

Status MemoryTileSource::FindPatches(uint32_t terrain, const LocalBox& box, std::vector<NurbsPatch>* out) {
  std::lock_guard<std::mutex> lock(mu_);
  out->clear();
  for (const auto& [t, p] : patches_) {
    const NurbsPatchHeader& h = p.header;
    if (t == terrain && h.x_max >= box.min_x && h.x_min <= box.max_x && h.y_max >= box.min_y && h.y_min <= box.max_y) {
      out->push_back(p);
    }
  }
  return Status::Ok();
}

Status MemoryTileSource::ReadSoilTile(const TileKey& key, SoilTile* out) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = soil_.find(key);
  if (it == soil_.end()) return Status::NotFound("no soil state at this tile");
  *out = it->second;
  return Status::Ok();
}

Status MemoryTileSource::WriteSoilTiles(const std::vector<const SoilTile*>& tiles, uint64_t durable_step,
                                        const std::vector<StepTag>& tags) {
  std::lock_guard<std::mutex> lock(mu_);
  for (const SoilTile* t : tiles) soil_[t->key] = *t;
  durable_step_ = durable_step;
  for (const StepTag& t : tags) tags_[t.session] = t;
  return Status::Ok();
}

StatusOr<StepTag> MemoryTileSource::LastStepTag(const std::string& session) {
  std::lock_guard<std::mutex> lock(mu_);
  auto it = tags_.find(session);
  if (it == tags_.end()) return Status::NotFound("no numbered step of this session");
  return it->second;
}

StatusOr<uint64_t> MemoryTileSource::DurableStep() {
  std::lock_guard<std::mutex> lock(mu_);
  return durable_step_;
}

Status MemoryTileSource::ReadSoilClasses(uint32_t, std::vector<SoilParameters>* out) {
  out->clear();
  for (int c = 0; c < kUscsCount; ++c) out->push_back(DefaultSoilParameters(Uscs(c)));
  return Status::Ok();
}

Status MemoryTileSource::CreateSnapshot(uint32_t terrain, const std::string& name) {
  std::lock_guard<std::mutex> lock(mu_);
  if (name == kPristineSnapshot || snapshots_.count({terrain, name})) {
    return Status::AlreadyExists("a snapshot named " + QuoteUserText(name) + " exists");
  }
  auto& copy = snapshots_[{terrain, name}];
  for (const auto& [key, tile] : soil_) {
    if (key.terrain == terrain) copy[key] = tile;
  }
  return Status::Ok();
}

Status MemoryTileSource::ListSnapshots(uint32_t terrain, std::vector<SnapshotInfo>* out) {
  std::lock_guard<std::mutex> lock(mu_);
  out->assign(1, SnapshotInfo{kPristineSnapshot, 0, ""});
  int64_t n = 0;
  for (const auto& [key, tiles] : snapshots_) {
    if (key.first == terrain) out->push_back(SnapshotInfo{key.second, ++n, ""});
  }
  return Status::Ok();
}

Status MemoryTileSource::ResetToSnapshot(uint32_t terrain, const std::string& name) {
  std::lock_guard<std::mutex> lock(mu_);
  const bool pristine = name == kPristineSnapshot;
  auto it = snapshots_.find({terrain, name});
  if (!pristine && it == snapshots_.end()) return Status::NotFound("no snapshot named " + QuoteUserText(name));
  for (auto k = soil_.begin(); k != soil_.end();) k = k->first.terrain == terrain ? soil_.erase(k) : std::next(k);
  if (!pristine) {
    for (const auto& [key, tile] : it->second) soil_[key] = tile;
  }
  return Status::Ok();
}

size_t MemoryTileSource::soil_tile_count() const {
  std::lock_guard<std::mutex> lock(mu_);
  return soil_.size();
}

}  // namespace vtim
