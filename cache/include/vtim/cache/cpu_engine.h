// CpuEngine: the Engine on the host. A fixed pool of tile slots with a TileHashTable
// from key to slot, least-recently-used eviction of unpinned slots, page-in from the
// TileSource outside the lock, and per-point evaluation with the same host/device
// functions (mechanics/) that the CUDA backend runs in kernels.
//
// Thread safety: all public methods are thread-safe. mu_ guards the resident table,
// slot metadata and counters; a query pins the slots it reads, and a pinned slot's
// tile data is never changed, so points are evaluated without the lock.
#pragma once

#include <array>
#include <chrono>
#include <condition_variable>
#include <map>
#include <mutex>
#include <unordered_map>
#include <vector>

#include "vtim/cache/engine.h"
#include "vtim/cache/tile_hash.h"

namespace vtim {

class CpuEngine : public Engine {
 public:
  // REQUIRES: options.Validate().ok(); source outlives the engine. Reads the
  // source's durable step, from which steps are numbered on.
  CpuEngine(TileSource* source, const EngineOptions& options);

  std::string backend_name() const override { return "cpu"; }
  ~CpuEngine() override = default;
  Status ListTerrains(std::vector<TerrainInfo>* out) override;
  StatusOr<TerrainInfo> FindTerrain(const std::string& name) override;
  Status Query(const QueryBatch& batch, QueryResult* result) override;
  CacheStats stats() const override;
  Status ApplyLoads(uint32_t terrain, const std::vector<SurfaceLoad>& loads, float dt, ApplyResult* out) override;
  Status StepWheels(uint32_t terrain, std::vector<WheelInput>& wheels, float dt, std::vector<WheelResult>* out,
                    ApplyResult* soil) override;
  Status Checkpoint(CheckpointResult* result = nullptr) override;
  Status CreateSnapshot(uint32_t terrain, const std::string& name) override;
  Status ListSnapshots(uint32_t terrain, std::vector<SnapshotInfo>* out) override;
  Status ResetToSnapshot(uint32_t terrain, const std::string& name) override;
  Status ReadRegion(uint32_t terrain, const LocalBox& box, std::vector<RegionTile>* out) override;

 protected:
  // --- where a step's soil nodes live (REQUIRES: soil_mu_ held) ---
  struct SoilEntry {
    SoilTile tile;
    bool exists = false;  // false: no soil state there (not in the source either)
    bool dirty = false;   // changed since it was last written to the source
    // The nodes' present values are elsewhere (the CUDA engine's device copy);
    // tile.nodes is older, and `sinkage` holds each column's compaction sinkage.
    // FetchNodes brings them back before anything reads them on the host.
    bool nodes_elsewhere = false;
    std::vector<float> sinkage;  // [columns^2]: always where nodes_elsewhere; where not,
                                 // empty or the sinkage of tile.nodes (kept for queries)
    uint64_t last_use = 0;
  };
  // A soil region of one step: whole soil columns [I0, I1] x [J0, J1] and the loads in it.
  struct StepPlan {
    std::vector<size_t> loads;
    int32_t I0 = 0, I1 = 0, J0 = 0, J1 = 0;
  };
  // One region's columns copied out of their tiles, stepped, and copied back.
  struct RegionBuffers {
    StepPlan plan;
    int32_t nx = 0, ny = 0, layers = 0, C = 1;
    std::vector<float> thickness;   // [layers] initial thickness H0, m
    std::vector<SoilEntry*> tiles;  // row by row of tiles over the plan
    std::vector<SoilNode> nodes;      // empty where the nodes stay on the device
    std::vector<float> sinkage;       // per column after the vertical step, where nodes is empty
    std::vector<SoilColumn> columns;
    std::vector<uint8_t> classes;
    // Calls f(region index, entry, index in the tile) for every column of the region.
    template <typename F>
    void ForEachEntry(F&& f) {
      const int32_t tiles_x = plan.I1 / C - plan.I0 / C + 1;
      for (int32_t j = 0; j < ny; ++j) {
        for (int32_t i = 0; i < nx; ++i) {
          const int32_t I = plan.I0 + i, J = plan.J0 + j;
          SoilEntry* e = tiles[size_t(J / C - plan.J0 / C) * size_t(tiles_x) + size_t(I / C - plan.I0 / C)];
          f(size_t(j) * size_t(nx) + size_t(i), e, size_t(J % C) * size_t(C) + size_t(I % C));
        }
      }
    }
    // Calls f(region index, tile, index in the tile) for every column of the region.
    template <typename F>
    void ForEach(F&& f) {
      ForEachEntry([&](size_t r, SoilEntry* e, size_t c) { f(r, e->tile, c); });
    }
  };
  // Fills the entry's sinkage from its host nodes where it has none (h0: the layers'
  // initial thickness); steps keep it current after that.
  static void KeepSinkage(SoilEntry* e, const float* h0);
  // Counts the steps begun (applied or not): which tiles a step under way uses.
  uint64_t step_attempt_ = 0;  // GUARDED_BY(soil_mu_)
  // The nodes of a region's tiles into its buffers (after GatherRegion has the
  // entries, columns and classes): the CPU engine copies them into b->nodes.
  virtual Status GatherNodes(const TerrainInfo& t, RegionBuffers* b);
  // The vertical half of a step (stress, compaction, energy of every node) for every
  // region, each on its own buffers: views[r] is region r, loads[r] its loads. Fills
  // scratch[r] and per_load[r] (vertical_energy) as StepSoilVertical does, and for a
  // region without host nodes regions[r].sinkage. The CPU runs StepSoilVertical.
  virtual Status StepVerticalRegions(std::vector<RegionBuffers>& regions, std::vector<SoilRegionView>& views,
                                     const std::vector<std::vector<SurfaceLoad>>& loads, float dt,
                                     const SoilStepOptions& options, std::vector<SoilStepScratch>* scratch,
                                     std::vector<std::vector<LoadResponse>>* per_load);
  // The stepped nodes back into their tiles, once every region of the step succeeded
  // (before the columns are). The CPU copies b.nodes back.
  virtual Status CommitNodes(std::vector<RegionBuffers>& regions);
  // Makes the entries' tile.nodes current (nodes_elsewhere false) before the host
  // reads or writes them. Nothing to do on the CPU.
  virtual Status FetchNodes(const std::vector<SoilEntry*>& entries);
  // The entry is about to be forgotten (eviction, reset): drop any copy elsewhere.
  virtual void DropNodes(SoilEntry* entry);

  // Every wheel's contacts (TireContacts): out[w][k] for jobs[w]'s candidate k. The
  // CPU computes them on a thread per wheel where `threaded`; the CUDA engine in one
  // pair of kernels for all wheels.
  virtual Status ComputeTireContacts(const std::vector<TireContactJob>& jobs, float dt, bool threaded,
                                     std::vector<std::vector<ElementContact>>* out);

  // The undisturbed surface at local points (REQUIRES: inside the grid's extent):
  // where base is given, z_reference + height and the slopes; where rci or uscs is
  // given, the cell's value. Every output has n entries. The CPU's tile cache here;
  // the CUDA engine answers from its device cache.
  virtual Status EvaluateSurface(const TerrainGrid& grid, const double* lx, const double* ly, size_t n, double* base,
                                 float* slope_x, float* slope_y, float* rci, uint8_t* uscs);

  // A surface tile and the NURBS patches over it, read from the source.
  struct Loaded {
    size_t unique_index = 0;
    SurfaceTile tile;
    std::vector<NurbsPatch> patches;
  };
  Status LoadTile(const TerrainGrid& grid, const TileKey& key, Loaded* out);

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
  struct SoilModel {      // per terrain
    std::array<SoilConstants, kUscsCount> constants;
    std::vector<SoilParameters> params;
  };

  StatusOr<TerrainInfo> TerrainById(uint32_t id);
  // Evaluates points given in local coordinates (REQUIRES: inside the extent); with
  // with_soil, adds the soil state's change in height (takes soil_mu_).
  Status QueryLocal(const TerrainInfo& terrain, const double* lx, const double* ly, size_t n, uint32_t fields,
                    bool with_soil, QueryResult* result);
  // --- soil state (cpu_soil.cc); REQUIRES: soil_mu_ held ---
  StatusOr<SoilEntry*> SoilEntryFor(const TerrainInfo& terrain, const TileKey& key, bool create);
  // Entries looked up during one locked pass (points come in runs on one tile).
  struct SoilMemo {
    uint64_t key[8];
    SoilEntry* entry[8] = {};
    std::vector<uint8_t>* presence = nullptr;  // the terrain's presence map, found once
    int32_t tiles_x = 0, tiles_y = 0;
    std::vector<float> thickness;  // the terrain's layers' initial thickness
  };
  Status SampleHeightChange(const TerrainInfo& terrain, double lx, double ly, SoilMemo* memo, float* change, float* dx,
                            float* dy);
  StatusOr<const SoilModel*> ModelFor(uint32_t terrain);
  // Writes the entries with the durable step; records a failure in write_error_ (and
  // clears it on success), saying so on stderr when the state changes.
  Status WriteBack(std::vector<SoilEntry*>& entries, uint64_t durable_step);
  // Every changed tile, with the present step: a checkpoint.
  Status WriteAllDirty(size_t* written = nullptr);
  Status EvictSoil();
  // Ok when a step may be applied now; else why not (see Engine::ApplyLoads). May
  // retry the failed write. REQUIRES: step_mu_ held, soil_mu_ not held.
  Status StepsAllowed();
  static std::vector<std::vector<size_t>> GroupLoads(const std::vector<SurfaceLoad>& loads, double margin);
  static StatusOr<StepPlan> PlanRegion(const TerrainInfo& t, const std::vector<SurfaceLoad>& loads,
                                       const std::vector<size_t>& group, double margin);
  // REQUIRES: soil_mu_ held.
  Status GatherRegion(const TerrainInfo& t, const StepPlan& plan, RegionBuffers* out);
  void ScatterRegion(RegionBuffers& buffers);
  // REQUIRES: step_mu_ held.
  Status ApplyLoadsLocked(const TerrainInfo& terrain, const std::vector<SurfaceLoad>& loads, float dt, ApplyResult* out);
  // Pins the slots of keys[first, last) into slot_of[first, last), paging in what is
  // missing. On failure nothing stays pinned.
  Status Acquire(const TerrainGrid& grid, const std::vector<TileKey>& keys, size_t first, size_t last,
                 std::vector<uint32_t>* slot_of);
  void Release(const std::vector<uint32_t>& slot_of, size_t first, size_t last);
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

  std::mutex step_mu_;                 // one soil step at a time, each whole
  mutable std::mutex soil_mu_;         // guards the soil state below
  std::unordered_map<uint64_t, SoilEntry> soil_;   // by PackTileKey
  std::map<uint32_t, SoilModel> models_;
  // Per terrain and soil tile: 0 not known yet, 1 no soil state, 2 soil state exists.
  // Lets a query skip the tile table where no load has been.
  std::map<uint32_t, std::vector<uint8_t>> presence_;
  uint8_t* Presence(const TerrainInfo& terrain, const TileKey& key);  // REQUIRES: soil_mu_ held
  uint64_t soil_clock_ = 0;
  // A step's region buffers and scratch, kept for the next step (GUARDED_BY(soil_mu_)):
  // a step of the paper's 8 wheels would otherwise fault in 85 MB of fresh pages.
  std::vector<RegionBuffers> step_regions_;
  std::vector<SoilStepScratch> step_scratch_;
  CacheStats soil_stats_;              // steps, soil tiles created and written
  // The soil-state writes (GUARDED_BY(soil_mu_)): the last failure, when it happened,
  // and the durable step of the last write that succeeded.
  Status write_error_;
  std::chrono::steady_clock::time_point write_failed_at_;
  uint64_t written_step_ = 0;
  Status start_error_;                 // reading the source's durable step failed
  TileQuarantine quarantine_;
  // The soil counters as stats() last read them, for a call while a step runs.
  mutable std::mutex last_soil_mu_;
  mutable CacheStats last_soil_;       // GUARDED_BY(last_soil_mu_)
};

}  // namespace vtim
