// Engine: the terrain engine behind the server, a tile cache over a TileSource and the
// per-step pipeline on one backend (CPU now; CUDA implements the same interface).
//
// A query goes through the paper's map-reduce pipeline: points -> tile keys (spatial
// hash) -> de-duplicated -> looked up in the resident table -> missing tiles paged in
// from the source -> each point answered from its tile.
//
// Thread safety: every method may be called concurrently from any thread.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/cache/memory_budget.h"
#include "vtim/cache/tile_quarantine.h"
#include "vtim/mechanics/soil_step.h"
#include "vtim/mechanics/tire.h"
#include "vtim/tile/terrain_info.h"
#include "vtim/tile/tile_source.h"

namespace vtim {

// What a query asks for; a bit mask. kAll when the caller gives none.
enum QueryField : uint32_t {
  kQueryHeight = 1u << 0,            // deformed height, world z, m
  kQueryUndisturbedHeight = 1u << 1, // base grid + NURBS detail, world z, m
  kQueryHeightChange = 1u << 2,      // deformed - undisturbed, m (negative in a rut)
  kQueryNormal = 1u << 3,            // unit upward normal of the deformed surface
  kQueryRci = 1u << 4,               // Rating Cone Index
  kQueryUscs = 1u << 5,              // USCS class code (vtim::Uscs)
  kQueryGroundFilled = 1u << 6,      // 1 where the point's ground was filled, not measured
  kQueryAll = (1u << 7) - 1,
};

struct QueryBatch {
  uint32_t terrain = 0;       // terrain id
  const double* x = nullptr;  // world coordinates, m, [count]
  const double* y = nullptr;
  size_t count = 0;
  uint32_t fields = kQueryAll;
};

// Only the requested fields are filled; each has `count` entries.
struct QueryResult {
  std::vector<double> height;
  std::vector<double> undisturbed_height;
  std::vector<float> height_change;
  std::vector<float> normal_x, normal_y, normal_z;
  std::vector<float> rci;
  std::vector<uint8_t> uscs;
  // 1 where the base-grid node nearest the point (the pixel holding it, for a DEM)
  // was filled at import rather than measured, else 0.
  std::vector<uint8_t> ground_filled;
};

struct EngineOptions {
  // Tile slots in the cache. Each surface tile of 64 x 64 cells takes about 38 KiB;
  // the default holds 1024 tiles (about 40 MiB, 4 km^2 at 1 m spacing). A larger
  // pool pages less; a query touching more tiles than half the pool is answered in
  // several passes.
  uint32_t cache_tiles = 1024;
  // Largest number of points in one query (the server's documented limit).
  uint32_t max_query_points = 131072;
  // Soil state tiles kept in memory; beyond it the least recently used are written
  // back (if changed) and dropped. A tile of 64 x 64 columns and 24 layers is 3.2 MB.
  uint32_t soil_cache_tiles = 256;
  // The CUDA backend: soil tiles whose nodes stay on the device between steps; beyond
  // it the least recently used go back to the host (0: twice soil_cache_tiles).
  uint32_t device_soil_tiles = 0;
  // The CUDA backend: keep the soil's nodes on the device between steps (else each
  // region is copied to the device and back around its vertical step).
  bool device_resident_soil = true;
  // The CUDA backend: each block finds its clusters by walking the cluster tree from
  // the top instead of testing every cluster (the same clusters, fewer tests).
  bool device_walk_cluster_tree = false;
  // Threads for the soil step's node loops (0: all hardware threads).
  int step_threads = 0;
  // Threads that evaluate a large query's surface on the host (0: all hardware
  // threads); concurrent large queries take turns on them.
  int query_threads = 0;
  // StepWheels requests that arrive while a pass runs are batched into the next
  // one. A leader may also wait this long (us) for more to arrive before its pass;
  // 0: no wait (a lone simulator's latency is unchanged).
  uint32_t batch_window_us = 0;
  // Requests in one batch at most.
  uint32_t max_batch_steps = 64;
  // Soil columns a step updates around its loads: the loads' box widened by this
  // much (m; at most the soil's depth). Load groups farther apart than twice it are
  // stepped in separate regions and the stress of one on the other is neglected:
  // beyond 0.5 m a load's stress is under 5 % of its value below it at 0.3 m depth
  // for v >= 3, and less in shallower layers.
  double region_margin = 0.5;
  // Superposition of the soil steps (SoilStepOptions::cluster_ratio): 0 is the exact
  // direct sum; 0.5 (the default) clusters loads by depth: under the paper tire's
  // contact at most 0.375 % of the peak stress from the direct sum on 2 cm, 10 cm and
  // 0.2 in grids, for 3 to 4 times fewer pairs than 0.25 (0.054 %) and 30 to 140 times
  // fewer than the direct sum. 0.75 exceeds the 1 % bound (2.38 %)
  // (SoilStep.ClusteredSuperpositionStaysWithinOnePercentOfThePeakStress).
  float cluster_ratio = 0.5f;
  // Tiles shared with other servers (a source that SharesSoilTiles): a soil tile
  // this engine does not own is read from the source again once its copy is this
  // old, s, so that ruts another server checkpointed are seen here within it (the
  // server sets its checkpoint interval). Unused with a source of one writer.
  double shared_refresh_s = 1.0;
  // Memory budget, bytes (--memory-budget-mb): the tile caches at full size, open
  // sessions' tires and each step's soil regions (memory_budget.h's estimates) must
  // fit, or the server does not start, OpenSession and steps are refused
  // (RESOURCE_EXHAUSTED, before any work). 0: half the machine's physical memory.
  uint64_t memory_budget_bytes = 0;

  Status Validate() const {
    if (cache_tiles < 4 || cache_tiles > (1u << 22)) return Status::InvalidArgument("cache_tiles must be in [4, 4194304]");
    if (max_query_points < 1) return Status::InvalidArgument("max_query_points must be >= 1");
    if (soil_cache_tiles < 4) return Status::InvalidArgument("soil_cache_tiles must be >= 4");
    if (device_soil_tiles != 0 && device_soil_tiles < 4) {
      return Status::InvalidArgument("device_soil_tiles must be 0 (twice soil_cache_tiles) or >= 4");
    }
    if (!(region_margin >= 0.05 && region_margin <= 2.0)) return Status::InvalidArgument("region_margin must be in [0.05, 2] m");
    if (!(cluster_ratio >= 0 && cluster_ratio <= 1)) return Status::InvalidArgument("cluster_ratio must be in [0, 1]");
    if (max_batch_steps < 1) return Status::InvalidArgument("max_batch_steps must be >= 1");
    if (batch_window_us > 1000000) return Status::InvalidArgument("batch_window_us must be at most 1e6 us");
    if (!(shared_refresh_s >= 0.001 && shared_refresh_s <= 3600)) {
      return Status::InvalidArgument("shared_refresh_s must be in [0.001, 3600] s");
    }
    return Status::Ok();
  }
};

// Wall time the engine's steps spent in each phase since it started, s (host clock;
// a phase run on the device counts with its copies and waits).
struct StepPhaseTimes {
  double surface = 0;   // StepWheels' activity arrays and queries of the deformed surface
  double tire = 0;      // the tire model of every wheel (contacts, forces, loads)
  double plan = 0;      // grouping the loads into regions
  double gather = 0;    // copying the regions' columns out of their soil tiles
  double vertical = 0;  // stress superposition, compaction and energy (StepVertical)
  double finish = 0;    // shear, bulldozing (the contact stage) and totals (FinishSoilStep)
  double scatter = 0;   // copying the regions back into their tiles

  StepPhaseTimes& operator+=(const StepPhaseTimes& o) {
    surface += o.surface;
    tire += o.tire;
    plan += o.plan;
    gather += o.gather;
    vertical += o.vertical;
    finish += o.finish;
    scatter += o.scatter;
    return *this;
  }
};

// Counters since the engine started.
struct CacheStats {
  uint64_t queries = 0;
  uint64_t points = 0;
  uint64_t hits = 0;        // unique tiles of a query found resident
  uint64_t misses = 0;      // unique tiles paged in from the source
  uint64_t evictions = 0;
  uint64_t bytes_paged_in = 0;
  uint32_t resident_tiles = 0;
  uint32_t capacity_tiles = 0;
  uint64_t steps = 0;            // soil steps applied (ApplyLoads and StepWheels)
  uint64_t soil_passes = 0;      // backend passes that applied them (steps batched across sessions share one)
  uint32_t soil_tiles = 0;       // soil tiles in memory
  uint32_t dirty_soil_tiles = 0; // of them, changed since the last checkpoint
  uint64_t soil_tiles_created = 0;
  uint64_t soil_tiles_written = 0;
  uint64_t evictions_soil = 0;
  // The CUDA backend's soil tiles resident on the device: how many, their bytes, and
  // how often their nodes came back to the host (checkpoints, reads) or went back for room.
  uint32_t device_soil_tiles = 0;
  uint64_t device_soil_bytes = 0;
  uint64_t device_soil_fetches = 0;
  uint64_t device_soil_evictions = 0;
  uint64_t checkpoints = 0;      // completed checkpoints (explicit, periodic, by eviction)
  uint64_t durable_step = 0;     // the last step a checkpoint made durable
  uint64_t write_failures = 0;   // soil-state writes that failed
  // A source shared with other servers (docs/ARCHITECTURE.md): the soil tiles this
  // engine owns now, and how many it claimed and gave back since it started.
  uint32_t owned_tiles = 0;
  uint64_t tiles_claimed = 0;
  uint64_t tiles_released = 0;
  // Why steps are refused now (the last write failed, or the source cannot be
  // written); empty while they are accepted.
  std::string write_error;
  std::vector<TileQuarantine::Entry> quarantined;  // tiles that failed their checks
  StepPhaseTimes phases;
};

// The soil's answer to one step of loads.
struct ApplyResult {
  uint64_t step = 0;                 // the engine's step number (1, 2, ...): the order steps were applied
  std::vector<LoadResponse> loads;   // per load, in request order
  StepTotals totals;
};

struct CheckpointResult {
  uint64_t durable_step = 0;   // every step up to this one is in the source
  uint64_t tiles_written = 0;
};

// One wheel for StepWheels: its tire, its state this step (local frame), and the
// per-element memory the caller keeps between steps (tire.element_count() entries).
struct WheelInput {
  const TireParameters* tire = nullptr;
  WheelState state;
  std::vector<TireElementState>* elements = nullptr;
};

struct WheelResult {
  WheelForces forces;         // spindle force and moment (bulldozing resistance included)
  double sinkage = 0;         // m, deepest rut under the wheel's contacts after the step
  double energy = 0;          // J spent on the soil by this wheel this step
  double power = 0;           // W
  int32_t queried = 0;        // tire elements queried (the activity array)
};

// The soil state of the part of one soil tile inside a box (ReadRegion).
struct RegionTile {
  int32_t tx = 0, ty = 0;
  double x0 = 0, y0 = 0;      // local centre of the part's column (0, 0)
  int32_t columns_x = 0, columns_y = 0, layers = 0;
  std::vector<float> height_change, berm, energy, density;
};

enum class Backend { kAuto, kCpu, kCuda };

class Engine {
 public:
  virtual ~Engine() = default;
  virtual std::string backend_name() const = 0;
  // What the server's memory may hold (EngineOptions::memory_budget_bytes): the
  // engine counts its caches and each step's regions; the server its sessions.
  virtual MemoryBudget& memory_budget() = 0;

  // The terrains of the source (re-read from it; new terrains appear).
  virtual Status ListTerrains(std::vector<TerrainInfo>* out) = 0;
  virtual StatusOr<TerrainInfo> FindTerrain(const std::string& name) = 0;

  // Answers a batch of points. InvalidArgument for a non-finite coordinate, OutOfRange
  // for a point outside the terrain's extent (naming the first such point),
  // ResourceExhausted above max_query_points; the result is then left empty.
  virtual Status Query(const QueryBatch& batch, QueryResult* result) = 0;

  virtual CacheStats stats() const = 0;

  // One soil step: loads (local frame of the terrain, any number of vehicles) act for
  // dt. Soil tiles are created on the first load from the class and RCI of the place.
  // Steps are applied one after the other, each whole, and numbered in that order.
  // A refused step (bad input, a region too large) changes nothing and takes no
  // number. Numbers go on from the source's durable step, so they name the same step
  // across restarts. Steps are refused (with the write's status) while the soil
  // state cannot be written: after a failed checkpoint until a write succeeds (one is
  // tried at most every kWriteRetrySeconds by the steps themselves), and while the
  // source says it cannot be written. A tile that fails its checks is quarantined
  // (TileQuarantine): steps and queries that need it fail with Corruption.
  // `tag` (session and sequence; may be null): the client's numbered step this is;
  // it is kept with the step's state (LastStepTag) and written with it.
  virtual Status ApplyLoads(uint32_t terrain, const std::vector<SurfaceLoad>& loads, float dt, ApplyResult* out,
                            const StepTag* tag = nullptr) = 0;

  // One step of wheels: tire contact against the deformed surface, the soil's
  // response to all wheels' loads in one soil step, and the spindle forces. The
  // wheels' element state is written only when the step succeeded (a refused step
  // leaves it, and every soil tile, as it was).
  virtual Status StepWheels(uint32_t terrain, std::vector<WheelInput>& wheels, float dt,
                            std::vector<WheelResult>* out, ApplyResult* soil, const StepTag* tag = nullptr) = 0;

  // The last numbered step of `session` that was applied (in memory, or durable in
  // the source from an earlier run); NotFound when it has none.
  virtual StatusOr<StepTag> LastStepTag(const std::string& session) = 0;

  // Writes every changed soil tile to the source in one transaction; when it
  // returns OK, every step applied before the call is durable (result: the last such
  // step and the tiles written). Evicting soil tiles is a checkpoint too, so after a
  // crash the source holds the state after the last checkpoint's step, whole.
  virtual Status Checkpoint(CheckpointResult* result = nullptr) = 0;
  static constexpr double kWriteRetrySeconds = 1.0;

  // Snapshots of the soil state. CreateSnapshot checkpoints first, so it names every
  // step applied before it; ResetToSnapshot drops the engine's soil state of the
  // terrain (changes not checkpointed are discarded) and makes the snapshot's the
  // present one. The snapshot "pristine" is every terrain as imported.
  virtual Status CreateSnapshot(uint32_t terrain, const std::string& name) = 0;
  virtual Status ListSnapshots(uint32_t terrain, std::vector<SnapshotInfo>* out) = 0;
  virtual Status ResetToSnapshot(uint32_t terrain, const std::string& name) = 0;

  // A source shared with other servers: gives back the soil tiles no step has
  // written for idle_seconds (every owned tile with 0), each written first (a
  // checkpoint), so that the next owner reads what this one wrote; the number given
  // back into *released. A failed checkpoint gives nothing back. Ok with nothing to
  // do where the source is not shared.
  virtual Status ReleaseIdleTiles(double idle_seconds, size_t* released = nullptr) {
    (void)idle_seconds;
    if (released) *released = 0;
    return Status::Ok();
  }

  // The soil tiles with state that overlap the local box, cut to it. ResourceExhausted
  // for a box of more than 4096 soil tiles.
  virtual Status ReadRegion(uint32_t terrain, const LocalBox& box, std::vector<RegionTile>* out) = 0;
};

// The engine for `backend` over `source` (not owned; it must outlive the engine):
// one TerrainEngine whose stages run on the CPU backend or the CUDA one. kAuto picks
// CUDA where this build has it and a device is present, else the CPU, and says why
// in *note where given. kCuda fails (FailedPrecondition or Unimplemented, saying
// which) where it cannot run. Defined in the vtim_engine library.
StatusOr<std::unique_ptr<Engine>> MakeEngine(Backend backend, TileSource* source, const EngineOptions& options,
                                             std::string* note = nullptr);

// Whether this build has the CUDA backend and a device is present (its name into
// *device where given).
bool CudaBackendAvailable(std::string* device = nullptr);

}  // namespace vtim
