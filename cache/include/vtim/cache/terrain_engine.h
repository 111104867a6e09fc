// TerrainEngine: the one Engine. It owns the terrains, the host's surface tile cache
// (a fixed pool of slots with a TileHashTable from key to slot, least-recently-used
// eviction of unpinned slots, page-in from the TileSource outside the lock), the
// soil tiles and their durability (write-back, checkpoints, snapshots), and the
// order of a step's stages; a StepBackend (step_backend.h) computes the stages: the
// CPU's (the default) or the CUDA one (MakeEngine chooses).
//
// A step is whole: every stage computes into buffers of the step's own; only when
// all succeeded are the soil tiles and the wheels' element state written. Steps run
// one at a time (step_mu_). Queries and ReadRegion read the last committed state: the
// soil lock (soil_mu_) is held while a step gathers its regions and while it commits
// them, never while the backend computes the vertical and contact stages. A
// checkpoint copies the changed tiles under both locks and writes the copy holding
// neither (write_mu_ keeps the writes in order); see docs/ARCHITECTURE.md, "Threads".
//
// Thread safety: all public methods are thread-safe. mu_ guards the resident table,
// slot metadata and counters; a query pins the slots it reads, and a pinned slot's
// tile data is never changed, so points are evaluated without the lock.
#pragma once

#include <array>
#include <chrono>
#include <condition_variable>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <unordered_map>
#include <vector>

#include "vtim/cache/engine.h"
#include "vtim/cache/memory_budget.h"
#include "vtim/cache/step_backend.h"
#include "vtim/cache/tile_hash.h"
#include "vtim/mechanics/thread_pool.h"

namespace vtim {

// Reads a surface tile and the NURBS patches over it from the engine's source (with
// its checks and quarantine): what a backend's own surface cache pages in through.
using SurfaceLoader =
    std::function<Status(const TerrainGrid& grid, const TileKey& key, SurfaceTile* tile, std::vector<NurbsPatch>* patches)>;

class TerrainEngine : public Engine {
 public:
  // REQUIRES: options.Validate().ok(); source outlives the engine. Reads the
  // source's durable step, from which steps are numbered on. Steps on the CPU
  // backend until UseBackend gives another.
  TerrainEngine(TileSource* source, const EngineOptions& options);
  ~TerrainEngine() override;

  // REQUIRES: before any other call. The backend's surface cache may page in
  // through surface_loader().
  void UseBackend(std::unique_ptr<StepBackend> backend);
  SurfaceLoader surface_loader();
  // Counts the tile caches at their full size (the surface slots, and the soil cache
  // at the largest soil tile of the source's terrains) in the memory budget;
  // ResourceExhausted naming both when they alone pass it. REQUIRES: once, at start.
  Status ReserveCaches();
  MemoryBudget& memory_budget() override { return budget_; }

  std::string backend_name() const override { return backend_->name(); }
  Status ListTerrains(std::vector<TerrainInfo>* out) override;
  StatusOr<TerrainInfo> FindTerrain(const std::string& name) override;
  Status Query(const QueryBatch& batch, QueryResult* result) override;
  CacheStats stats() const override;
  Status ApplyLoads(uint32_t terrain, const std::vector<SurfaceLoad>& loads, float dt, ApplyResult* out,
                    const StepTag* tag = nullptr) override;
  StatusOr<StepTag> LastStepTag(const std::string& session) override;
  Status StepWheels(uint32_t terrain, std::vector<WheelInput>& wheels, float dt, std::vector<WheelResult>* out,
                    ApplyResult* soil, const StepTag* tag = nullptr) override;
  Status Checkpoint(CheckpointResult* result = nullptr) override;
  Status CreateSnapshot(uint32_t terrain, const std::string& name) override;
  Status ListSnapshots(uint32_t terrain, std::vector<SnapshotInfo>* out) override;
  Status ResetToSnapshot(uint32_t terrain, const std::string& name) override;
  Status ReadRegion(uint32_t terrain, const LocalBox& box, std::vector<RegionTile>* out) override;
  Status ReleaseIdleTiles(double idle_seconds, size_t* released = nullptr) override;

 private:
  // A surface tile and the NURBS patches over it, read from the source.
  struct Loaded {
    size_t unique_index = 0;
    SurfaceTile tile;
    std::vector<NurbsPatch> patches;
  };
  Status LoadTile(const TerrainGrid& grid, const TileKey& key, Loaded* out);
  // The undisturbed surface at local points: the backend's, else the host cache's.
  Status EvaluateSurface(const TerrainGrid& grid, const SurfacePoints& points);
  Status EvaluateOnHost(const TerrainGrid& grid, const SurfacePoints& points);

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
  // Per point (local, in the nodes' rectangle), 1 where its nearest node was filled.
  Status GroundFilled(const TerrainInfo& terrain, const double* lx, const double* ly, size_t n,
                      std::vector<uint8_t>* out);
  // Evaluates points given in local coordinates (REQUIRES: inside the extent); with
  // with_soil, adds the soil state's change in height (takes soil_mu_).
  Status QueryLocal(const TerrainInfo& terrain, const double* lx, const double* ly, size_t n, uint32_t fields,
                    bool with_soil, QueryResult* result);
  // --- soil state (soil_cache.cc); REQUIRES: soil_mu_ held ---
  StatusOr<SoilEntry*> SoilEntryFor(const TerrainInfo& terrain, const TileKey& key, bool create);
  // The soil's change in height at n local points into change[i], its slopes added
  // to slope_x[i] and slope_y[i]: bilinear between the four column centres around
  // each point (edge columns held). The tiles the points read are looked up once,
  // then large queries sample on the query pool (the lock held keeps the tiles still).
  Status SampleHeightChanges(const TerrainInfo& terrain, const double* lx, const double* ly, size_t n, float* change,
                             float* slope_x, float* slope_y);
  StatusOr<const SoilModel*> ModelFor(uint32_t terrain);
  // One write of soil state to the source: which tiles at which generation, the
  // step they are the state after, and the sessions' numbered steps that state holds.
  struct SoilWrite {
    uint64_t ticket = 0;  // the order the state was taken in (write_ticket_)
    uint64_t durable_step = 0;
    bool checkpoint = false;  // every changed tile: the durable step moves
    std::vector<const SoilTile*> tiles;
    std::vector<std::pair<uint64_t, uint64_t>> written;  // (PackTileKey, generation)
    std::vector<StepTag> tags;
  };
  // Takes the entries' state into *w (their nodes fetched from the backend first).
  // REQUIRES: soil_mu_ held.
  Status TakeWrite(const std::vector<SoilEntry*>& entries, uint64_t durable_step, bool checkpoint, SoilWrite* w);
  // After the write `w` ended with `written`: clears `dirty` where a tile is still at
  // the generation written, forgets the tags written where they are still the
  // session's last, and records a failure in write_error_ (or clears it) unless a
  // later write already ended, saying so on stderr when the state changes.
  // REQUIRES: soil_mu_ held.
  void FinishWrite(const SoilWrite& w, const Status& written);
  // Writes the entries with the durable step, holding the soil lock throughout.
  // REQUIRES: soil_mu_ held (write_mu_ is taken here: a checkpoint's write in
  // flight ends first).
  Status WriteBack(std::vector<SoilEntry*>& entries, uint64_t durable_step, bool checkpoint = false);
  // Every changed tile, with the present step: a checkpoint. REQUIRES: soil_mu_ held.
  Status WriteAllDirty(size_t* written = nullptr);
  // Soil tiles' buffers kept for reuse (a checkpoint's copies after their write, the
  // tiles an eviction dropped): a fresh 1.5 MB tile faults in 380 pages, so a first
  // touch or a checkpoint's copy under the locks takes one of these where it can.
  // Both REQUIRE soil_mu_ held. At most kKeptSpareBytes, counted in the budget.
  SoilTile TakeSpareTile();
  void KeepSpareTile(SoilTile&& tile);
  // Brings the tiles with state back to half the soil cache when it is over: the
  // least recently used tiles the source already holds go without a write; only
  // where those are too few is every changed tile written first. REQUIRES: soil_mu_.
  Status EvictSoil();
  // Ok when a step may be applied now; else why not (see Engine::ApplyLoads). May
  // retry the failed write. REQUIRES: step_mu_ held, soil_mu_ not held.
  Status StepsAllowed();
  static std::vector<std::vector<size_t>> GroupLoads(const std::vector<SurfaceLoad>& loads, double margin);
  static StatusOr<StepPlan> PlanRegion(const TerrainInfo& t, const std::vector<SurfaceLoad>& loads,
                                       const std::vector<size_t>& group, double margin);
  // --- the soil step (soil_step_pipeline.cc) ---
  // REQUIRES: soil_mu_ held.
  // A region's tiles (created on the first load) and sizes; then its columns and
  // classes copied out of them (CopyRegionColumns: no lock needed beyond the one
  // that keeps the tiles still, so regions may copy in parallel).
  Status GatherRegion(const TerrainInfo& t, const StepPlan& plan, RegionBuffers* out);
  static void CopyRegionColumns(RegionBuffers* b);
  // The region's columns and each column's kept sinkage into its tiles (the caller
  // marks them dirty; regions that share no column may scatter in parallel).
  // REQUIRES: soil_mu_ held.
  static void ScatterRegion(RegionBuffers& buffers, const RegionStep& step);
  // One whole soil step of the loads (validated here); nothing changes when it
  // fails. Adds its phases' wall time to *phases. REQUIRES: step_mu_ held, soil_mu_ not.
  Status StepSoil(const TerrainInfo& terrain, const std::vector<SurfaceLoad>& loads, float dt, ApplyResult* out,
                  StepPhaseTimes* phases, const StepTag* tag = nullptr);
  // Checks one step's loads and plans its regions (no tile is touched).
  Status PlanSoil(const TerrainInfo& terrain, const std::vector<SurfaceLoad>& loads, float dt,
                  std::vector<StepPlan>* plans, StepPhaseTimes* phases) const;
  // One step of a soil pass: its loads, its planned regions, and where its answer goes.
  struct SoilPassStep {
    const std::vector<SurfaceLoad>* loads = nullptr;
    std::vector<StepPlan> plans;
    ApplyResult* out = nullptr;
    const StepTag* tag = nullptr;  // kept in step_tags_ when the step is applied
  };
  // The soil steps of `pass` (one terrain, one dt) in one pass of the backend, whole:
  // when it fails before its commit nothing changes (*committing false); when it
  // succeeds the steps are numbered in order.
  // REQUIRES: step_mu_ held, soil_mu_ not; no step's regions touch columns that an
  // earlier step of the pass reads or writes (then the result is that of the steps
  // applied one at a time in order).
  Status RunSoilPass(const TerrainInfo& terrain, float dt, std::vector<SoilPassStep>& pass, StepPhaseTimes* phases,
                     bool* committing = nullptr);
  // Pins the slots of keys[first, last) into slot_of[first, last), paging in what is
  // missing. On failure nothing stays pinned.
  Status Acquire(const TerrainGrid& grid, const std::vector<TileKey>& keys, size_t first, size_t last,
                 std::vector<uint32_t>* slot_of);
  void Release(const std::vector<uint32_t>& slot_of, size_t first, size_t last);
  // A free slot, or the least recently used unpinned one (evicted). REQUIRES: mu_ held.
  StatusOr<uint32_t> TakeSlot();

  TileSource* source_;
  const EngineOptions options_;
  MemoryBudget budget_;
  MemoryReservation caches_memory_;  // ReserveCaches
  // A pass's region buffers are kept for the next one up to this estimate (bytes).
  static constexpr uint64_t kKeptRegionBytes = uint64_t(64) << 20;
  mutable std::mutex mu_;
  std::condition_variable released_;   // signalled when a query unpins slots
  std::vector<TerrainInfo> terrains_;  // GUARDED_BY(mu_)
  TileHashTable resident_;             // GUARDED_BY(mu_)
  std::vector<Slot> slots_;            // metadata GUARDED_BY(mu_)
  uint64_t clock_ = 0;                 // GUARDED_BY(mu_)
  CacheStats stats_;                   // GUARDED_BY(mu_)

  // Filled-node masks of surface tiles (ReadFilledNodes; empty = all measured), read
  // once: an import never runs beside a server. At most kMaxFilledMasks, then cleared.
  static constexpr size_t kMaxFilledMasks = 4096;  // about 2 MiB at 64 cells a tile
  std::mutex filled_mu_;
  std::map<TileKey, std::shared_ptr<const std::vector<uint8_t>>> filled_masks_;  // GUARDED_BY(filled_mu_)

  // Checkpoints, snapshots, resets and releases of idle tiles one at a time, taken
  // before step_mu_: a second waits here, holding nothing, while a checkpoint writes.
  std::mutex checkpoint_mu_;
  std::mutex step_mu_;                 // one soil step at a time, each whole
  mutable std::mutex soil_mu_;         // guards the soil state below
  // Serialises the soil state's writes to the source, in the order their state was
  // taken: taken with soil_mu_ held (the order is step, soil, write) and held through
  // the write. A checkpoint writes holding it alone; an eviction's write, inside a
  // step, waits for it.
  std::mutex write_mu_;
  uint64_t soil_generation_ = 0;  // GUARDED_BY(soil_mu_): tile changes so far (SoilEntry::generation)
  uint64_t write_ticket_ = 0;     // GUARDED_BY(soil_mu_): soil writes taken so far
  uint64_t ended_ticket_ = 0;     // GUARDED_BY(soil_mu_): the latest write that ended (FinishWrite)
  static constexpr uint64_t kKeptSpareBytes = uint64_t(256) << 20;
  std::vector<SoilTile> spare_tiles_;  // GUARDED_BY(soil_mu_)
  uint64_t spare_bytes_ = 0;           // GUARDED_BY(soil_mu_): their capacity, reserved in budget_
  uint64_t created_at_checkpoint_ = 0; // GUARDED_BY(soil_mu_): soil_tiles_created at the last checkpoint
  // GUARDED_BY(soil_mu_): the soil clock at the end of each of the last
  // kWorkingSetPasses passes (a tile used since the oldest is in the steps' working
  // set), and when the cache-size warning was last given.
  static constexpr size_t kWorkingSetPasses = 16;
  std::array<uint64_t, kWorkingSetPasses> pass_clock_{};
  bool small_cache_warned_ = false;
  std::chrono::steady_clock::time_point small_cache_warned_at_;
  std::unordered_map<uint64_t, SoilEntry> soil_;   // by PackTileKey
  std::map<uint32_t, SoilModel> models_;
  // Per terrain and soil tile: 0 not known yet, 1 no soil state, 2 soil state exists.
  // Lets a query skip the tile table where no load has been.
  std::map<uint32_t, std::vector<uint8_t>> presence_;
  uint8_t* Presence(const TerrainInfo& terrain, const TileKey& key);  // REQUIRES: soil_mu_ held
  uint64_t soil_clock_ = 0;
  // SampleHeightChanges' per-point corners and tiles, kept between queries (a step
  // makes two; at most max_query_points each). GUARDED_BY(soil_mu_).
  struct SoilSampleScratch {
    std::vector<int32_t> ci, cj, ta, tb;
    std::vector<float> cu, cv;
    std::vector<uint8_t> across;
  } sample_scratch_;
  // What a step works in, kept for the next one (GUARDED_BY(step_mu_)): a step of
  // the paper's 8 wheels would otherwise fault in 85 MB of fresh pages.
  // One StepWheels request's tire stage: per wheel, the activity array, the surface
  // under it, its contacts, its loads, and its element state after the step
  // (swapped into the caller's once the soil step succeeded); all wheels' loads,
  // their planned regions, and the columns the stage read.
  struct ColumnBox {
    int64_t I0 = 0, I1 = -1, J0 = 0, J1 = -1;  // inclusive; empty where I1 < I0
    bool Touches(const ColumnBox& b) const { return !(I1 < b.I0 || b.I1 < I0 || J1 < b.J0 || b.J1 < J0); }
  };
  struct WheelStage {
    std::vector<std::vector<int32_t>> candidates;
    std::vector<std::vector<double>> cand_x, cand_y;
    std::vector<std::vector<TerrainSample>> samples;
    std::vector<std::vector<ElementContact>> contacts;
    std::vector<std::vector<SurfaceLoad>> wheel_loads;
    std::vector<std::vector<int32_t>> load_element;
    std::vector<std::vector<TireElementState>> elements;
    std::vector<TireContactJob> jobs;  // per wheel, for the backend's contact stage
    std::vector<SurfaceLoad> loads;  // every wheel's, in wheel order
    std::vector<size_t> owner;       // the wheel of each load
    std::vector<double> query_x, query_y;  // every wheel's candidates, the surface stage's one query
    QueryResult centre, under;             // its answers (kept: their vectors keep their room)
    // The soil columns it reads (around its queries) or writes (its loads' regions
    // can reach): its wheels' and candidates' box widened by two columns and the
    // region margin. Requests whose reach is apart share a pass.
    ColumnBox reach;
  };
  struct StepScratch {
    std::vector<RegionBuffers> regions;
    std::vector<RegionStep> steps;
    std::vector<StepTotals> totals;  // by region, before they are summed
    std::vector<SoilRegionView> views;
    std::vector<std::vector<SurfaceLoad>> parts;
    std::vector<WheelStage> wheels;  // by the requests of a batch
    // A pass's tire contacts from the backend, per wheel job; swapped with the
    // stages' (both keep their room, so a step allocates none of them).
    std::vector<std::vector<ElementContact>> contacts;
    std::vector<TireContactJob> jobs;
  };
  StepScratch step_;
  // StepWheels requests that arrived together run in one pass of the backend
  // (batch_mu_ guards the queue; one caller at a time leads a batch, the others wait
  // for it to answer theirs).
  struct WheelStep {
    const TerrainInfo* terrain = nullptr;
    std::vector<WheelInput>* wheels = nullptr;
    float dt = 0;
    std::vector<WheelResult>* out = nullptr;
    ApplyResult* soil = nullptr;
    const StepTag* tag = nullptr;
    // Every path of RunWheelSteps sets it; this is what a request gets when its
    // batch ended in an exception before it did.
    Status status = Status::Internal("the step was not run: the server failed while running its batch");
    bool done = false;  // GUARDED_BY(batch_mu_)
  };
  std::mutex batch_mu_;
  std::condition_variable batch_cv_;
  std::vector<WheelStep*> pending_;  // GUARDED_BY(batch_mu_), in arrival order
  bool leading_ = false;             // GUARDED_BY(batch_mu_): a caller is running a batch
  // Runs a batch of requests in arrival order, in as few passes as their ground
  // allows, each request's answer and status into it. REQUIRES: step_mu_ not held.
  void RunWheelSteps(const std::vector<WheelStep*>& batch);
  // The tire stage of one request against the committed state (wheel_step.cc), in
  // two halves around the backend's contact stage (one call for a whole pass): the
  // activity arrays, the surface under the candidates and the contact jobs; then
  // the forces, the loads and the element state after the step.
  Status SurfaceStage(WheelStep& step, WheelStage* stage, StepPhaseTimes* phases);
  void ForceStage(WheelStep& step, WheelStage* stage);
  // The request's answer from its soil step's, and its element state swapped in.
  void FinishWheels(WheelStep& step, WheelStage& stage);
  uint64_t step_attempt_ = 0;          // GUARDED_BY(step_mu_): steps begun, applied or not
  std::unique_ptr<ThreadPool> pool_;   // the step's host loops (EngineOptions::step_threads)
  // Large queries' surface evaluation on the host (EngineOptions::query_threads): a
  // pool of its own, so that a query never waits for a step's loop.
  std::unique_ptr<ThreadPool> query_pool_;
  std::unique_ptr<StepBackend> backend_;
  CacheStats soil_stats_;              // steps, soil tiles created and written
  // The soil-state writes (GUARDED_BY(soil_mu_)): the last failure, when it happened,
  // and the durable step of the last write that succeeded.
  Status write_error_;
  std::chrono::steady_clock::time_point write_failed_at_;
  uint64_t written_step_ = 0;
  // Sessions' numbered steps applied since the write that holds them: each goes to
  // the source with the first write whose durable step reaches its step.
  std::map<std::string, StepTag> unwritten_tags_;
  // --- A source shared with other servers (tile_ownership.cc) ----------------------
  // REQUIRES for all: soil_mu_ held. None of it is used where !shared_.
  // Claims the tiles the regions write that this engine does not own (each read from
  // the source afterwards, not from an older copy here) and reserves step numbers
  // for `steps` steps: Aborted naming the tile, the terrain and its owner where
  // another server owns one (nothing was applied).
  Status ClaimPassTiles(const TerrainInfo& t, const std::vector<const StepPlan*>& plans, size_t steps);
  // The next step's number: up by one, or from the reserved block where shared.
  uint64_t TakeStepNumber();
  // True where `e` is a copy of a tile owned elsewhere older than shared_refresh_s
  // (it is then read again).
  bool StaleCopy(uint64_t packed, const SoilEntry& e) const;
  // Forgets where no soil state was, every shared_refresh_s (another server may have made some).
  void RefreshPresence();
  using SteadyClock = std::chrono::steady_clock;
  bool shared_ = false;                                        // source_->SharesSoilTiles()
  struct OwnedTile {
    TileKey key;
    SteadyClock::time_point last_step;  // of the last step that wrote it
  };
  std::unordered_map<uint64_t, OwnedTile> owned_;              // by PackTileKey
  uint64_t block_next_ = 1, block_last_ = 0;                   // step numbers left to use
  SteadyClock::time_point presence_read_at_;
  uint64_t tiles_claimed_ = 0, tiles_released_ = 0;
  Status start_error_;                 // reading the source's durable step failed
  TileQuarantine quarantine_;
  // The soil counters as stats() last read them, for a call while a step runs.
  mutable std::mutex last_soil_mu_;
  mutable CacheStats last_soil_;       // GUARDED_BY(last_soil_mu_)
};

}  // namespace vtim
