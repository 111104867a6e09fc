// The engine's side of several servers on one terrain (docs/ARCHITECTURE.md,
// "Several servers, one terrain"), behind the TileSource's claims: which soil tiles
// this engine owns, the claims before a step writes a tile, the copies of tiles
// owned elsewhere read again after a while, the step numbers from reserved blocks,
// and the idle tiles given back. None of it runs where the source has one writer.
#include <algorithm>
#include <set>

#include "soil_grid.h"
#include "vtim/cache/terrain_engine.h"

namespace vtim {

Status TerrainEngine::ClaimPassTiles(const TerrainInfo& t, const std::vector<const StepPlan*>& plans, size_t steps) {
  const int32_t C = t.soil_columns_per_tile;
  std::set<std::pair<int32_t, int32_t>> tiles;  // (ty, tx) the regions write
  for (const StepPlan* p : plans) {
    for (int32_t ty = p->J0 / C; ty <= p->J1 / C; ++ty) {
      for (int32_t tx = p->I0 / C; tx <= p->I1 / C; ++tx) tiles.insert({ty, tx});
    }
  }
  const SteadyClock::time_point now = SteadyClock::now();
  std::vector<uint64_t> newly;  // claimed by this pass: given back again if it is refused
  auto refuse = [&](Status why) {
    for (uint64_t packed : newly) {
      if (source_->ReleaseTile(owned_[packed].key).ok()) {
        owned_.erase(packed);
        ++tiles_released_;
      }
    }
    return why;
  };
  for (const auto& [ty, tx] : tiles) {
    const TileKey key{t.grid.terrain, tx, ty};
    const uint64_t packed = PackTileKey(key);
    if (owned_.count(packed)) continue;
    std::string owner;
    Status claimed = source_->ClaimTile(key, &owner);
    if (!claimed.ok()) {
      if (claimed.code() != Status::Code::kFailedPrecondition || owner.empty()) return refuse(claimed);
      return refuse(Status::Aborted("tile (" + std::to_string(tx) + ", " + std::to_string(ty) + ") of terrain '" + t.name +
                             "' is owned by " + owner + "; the step was not applied: send it to that server, "
                             "or here again once the tile is given back"));
    }
    owned_[packed] = OwnedTile{key, now};
    newly.push_back(packed);
    ++tiles_claimed_;
    // Its state is the source's last checkpoint, which its last owner wrote before
    // giving it back: a copy here may be older.
    auto it = soil_.find(packed);
    if (it != soil_.end()) {
      backend_->DropNodes(&it->second);
      soil_.erase(it);
    }
    if (uint8_t* p = Presence(t, key)) *p = 0;
  }
  for (const auto& [ty, tx] : tiles) owned_[PackTileKey(TileKey{t.grid.terrain, tx, ty})].last_step = now;
  if (block_last_ + 1 - block_next_ < steps) {  // the block's rest cannot number the pass
    uint64_t first = 0, last = 0;
    Status reserved = source_->ReserveStepNumbers(&first, &last);
    if (!reserved.ok()) return refuse(reserved.WithContext("the step was not applied"));
    if (last - first + 1 < steps) return Status::Internal("a block of step numbers smaller than a pass");
    block_next_ = first;
    block_last_ = last;
  }
  return Status::Ok();
}

uint64_t TerrainEngine::TakeStepNumber() {
  if (!shared_) return ++soil_stats_.steps;
  soil_stats_.steps = block_next_++;  // ClaimPassTiles reserved it
  return soil_stats_.steps;
}

bool TerrainEngine::StaleCopy(uint64_t packed, const SoilEntry& e) const {
  if (!shared_ || e.dirty || owned_.count(packed)) return false;
  return SteadyClock::now() - e.read_at > std::chrono::duration<double>(options_.shared_refresh_s);
}

void TerrainEngine::RefreshPresence() {
  if (!shared_) return;
  const SteadyClock::time_point now = SteadyClock::now();
  if (now - presence_read_at_ <= std::chrono::duration<double>(options_.shared_refresh_s)) return;
  presence_.clear();
  presence_read_at_ = now;
}

Status TerrainEngine::ReleaseIdleTiles(double idle_seconds, size_t* released) {
  if (released) *released = 0;
  if (!shared_) return Status::Ok();
  // A checkpoint writing meanwhile ends first, while this holds nothing.
  std::lock_guard<std::mutex> one(checkpoint_mu_);
  std::lock_guard<std::mutex> step(step_mu_);  // no step half-applied
  std::lock_guard<std::mutex> lock(soil_mu_);
  const SteadyClock::time_point now = SteadyClock::now();
  std::vector<uint64_t> idle;
  for (const auto& [packed, tile] : owned_) {
    if (idle_seconds <= 0 || now - tile.last_step >= std::chrono::duration<double>(idle_seconds)) {
      idle.push_back(packed);
    }
  }
  if (idle.empty()) return Status::Ok();
  // Written first: the next owner reads the source.
  VTIM_RETURN_IF_ERROR(WriteAllDirty().WithContext("giving idle tiles back"));
  for (uint64_t packed : idle) {
    VTIM_RETURN_IF_ERROR(source_->ReleaseTile(owned_[packed].key));
    owned_.erase(packed);
    ++tiles_released_;
    if (released) ++*released;
    // The copy here is what the source holds now; it is read again once it is old.
    auto it = soil_.find(packed);
    if (it != soil_.end()) it->second.read_at = now;
  }
  return Status::Ok();
}

}  // namespace vtim
