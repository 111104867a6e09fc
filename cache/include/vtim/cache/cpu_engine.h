// CpuEngine: the Engine on the host. A fixed pool of tile slots with a TileHashTable
// from key to slot, least-recently-used eviction of unpinned slots, page-in from the
// TileSource outside the lock, and per-point evaluation with the same host/device
// functions (mechanics/) that the CUDA backend runs in kernels.
//
// Thread safety: all public methods are thread-safe. mu_ guards the resident table,
// slot metadata and counters; a query pins the slots it reads, and a pinned slot's
// tile data is never changed, so points are evaluated without the lock.
#pragma once

#include <condition_variable>
#include <mutex>
#include <vector>

#include "vtim/cache/engine.h"
#include "vtim/cache/tile_hash.h"

namespace vtim {

class CpuEngine : public Engine {
 public:
  // REQUIRES: options.Validate().ok(); source outlives the engine.
  CpuEngine(TileSource* source, const EngineOptions& options);

  std::string backend_name() const override { return "cpu"; }
  Status ListTerrains(std::vector<TerrainInfo>* out) override;
  StatusOr<TerrainInfo> FindTerrain(const std::string& name) override;
  Status Query(const QueryBatch& batch, QueryResult* result) override;
  CacheStats stats() const override;

 private:
  struct Slot {
    TileKey key;
    bool used = false;
    int pins = 0;            // GUARDED_BY(mu_)
    uint64_t last_use = 0;   // GUARDED_BY(mu_)
    SurfaceTile tile;        // immutable while pinned
    std::vector<NurbsPatch> patches;
    std::vector<const NurbsPatchHeader*> patch_headers;
    std::vector<const float*> patch_data;
  };
  struct Loaded {
    size_t unique_index;
    SurfaceTile tile;
    std::vector<NurbsPatch> patches;
  };

  StatusOr<TerrainInfo> TerrainById(uint32_t id);
  // Pins the slots of keys[first, last) into slot_of[first, last), paging in what is
  // missing. On failure nothing stays pinned.
  Status Acquire(const TerrainGrid& grid, const std::vector<TileKey>& keys, size_t first, size_t last,
                 std::vector<uint32_t>* slot_of);
  void Release(const std::vector<uint32_t>& slot_of, size_t first, size_t last);
  Status LoadTile(const TerrainGrid& grid, const TileKey& key, Loaded* out);
  // A free slot, or the least recently used unpinned one (evicted). REQUIRES: mu_ held.
  StatusOr<uint32_t> TakeSlot();

  TileSource* source_;
  const EngineOptions options_;
  mutable std::mutex mu_;
  std::condition_variable released_;   // signalled when a query unpins slots
  std::vector<TerrainInfo> terrains_;  // GUARDED_BY(mu_)
  TileHashTable resident_;             // GUARDED_BY(mu_)
  std::vector<Slot> slots_;            // metadata GUARDED_BY(mu_)
  uint64_t clock_ = 0;                 // GUARDED_BY(mu_)
  CacheStats stats_;                   // GUARDED_BY(mu_)
};

}  // namespace vtim
