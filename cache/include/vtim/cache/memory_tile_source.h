// MemoryTileSource: a TileSource that keeps its terrains in memory. For synthetic
// terrains in tests and benchmarks, and for the device-only build (no SQLite).
// Thread-safe: a mutex guards everything.
#pragma once

#include <map>
#include <string>
#include <mutex>
#include <vector>

#include "vtim/tile/terrain_rasters.h"
#include "vtim/tile/tile_source.h"

namespace vtim {

class MemoryTileSource : public TileSource {
 public:
  // Adds a terrain and cuts `rasters` into its tiles (with its road blocks, where
  // rasters has them). Sets info.grid.terrain to the
  // new id (1, 2, ...) and returns it. REQUIRES: rasters match info.grid.
  uint32_t AddTerrain(TerrainInfo info, const TerrainRasters& rasters);
  // REQUIRES: ValidateNurbsPatch(patch).ok(). Sets patch.id.
  void AddPatch(uint32_t terrain, NurbsPatch patch);
  // How many tiles were read (to check the cache pages in only what it misses).
  uint64_t tile_reads() const;

  Status ListTerrains(std::vector<TerrainInfo>* out) override;
  Status ReadSurfaceTile(const TileKey& key, SurfaceTile* out) override;
  Status ReadRoadBlock(const TileKey& key, std::vector<float>* block) override;
  Status FindPatches(uint32_t terrain, const LocalBox& box, std::vector<NurbsPatch>* out) override;
  Status ReadSoilTile(const TileKey& key, SoilTile* out) override;
  using TileSource::WriteSoilTiles;
  Status WriteSoilTiles(const std::vector<const SoilTile*>& tiles, uint64_t durable_step,
                        const std::vector<StepTag>& tags) override;
  StatusOr<StepTag> LastStepTag(const std::string& session) override;
  StatusOr<uint64_t> DurableStep() override;
  Status ReadSoilClasses(uint32_t terrain, std::vector<SoilParameters>* out) override;
  Status CreateSnapshot(uint32_t terrain, const std::string& name) override;
  Status ListSnapshots(uint32_t terrain, std::vector<SnapshotInfo>* out) override;
  Status ResetToSnapshot(uint32_t terrain, const std::string& name) override;
  size_t soil_tile_count() const;

 private:
  mutable std::mutex mu_;
  std::vector<TerrainInfo> terrains_;
  std::map<TileKey, SurfaceTile> tiles_;
  std::vector<std::pair<uint32_t, NurbsPatch>> patches_;
  std::map<TileKey, std::vector<float>> roads_;
  std::map<TileKey, SoilTile> soil_;
  std::map<std::pair<uint32_t, std::string>, std::map<TileKey, SoilTile>> snapshots_;  // full copies
  uint64_t tile_reads_ = 0;
  uint64_t durable_step_ = 0;
  std::map<std::string, StepTag> tags_;  // GUARDED_BY(mu_)
};

}  // namespace vtim
