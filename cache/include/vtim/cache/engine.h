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
  kQueryAll = (1u << 6) - 1,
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
};

struct EngineOptions {
  // Tile slots in the cache. Each surface tile of 64 x 64 cells takes about 38 KiB;
  // the default holds 1024 tiles (about 40 MiB, 4 km^2 at 1 m spacing). A larger
  // pool pages less; a query touching more tiles than half the pool is answered in
  // several passes.
  uint32_t cache_tiles = 1024;
  // Largest number of points in one query (the server's documented limit).
  uint32_t max_query_points = 131072;

  Status Validate() const {
    if (cache_tiles < 4 || cache_tiles > (1u << 22)) return Status::InvalidArgument("cache_tiles must be in [4, 4194304]");
    if (max_query_points < 1) return Status::InvalidArgument("max_query_points must be >= 1");
    return Status::Ok();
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
};

enum class Backend { kAuto, kCpu, kCuda };

class Engine {
 public:
  virtual ~Engine() = default;
  virtual std::string backend_name() const = 0;

  // The terrains of the source (re-read from it; new terrains appear).
  virtual Status ListTerrains(std::vector<TerrainInfo>* out) = 0;
  virtual StatusOr<TerrainInfo> FindTerrain(const std::string& name) = 0;

  // Answers a batch of points. InvalidArgument for a non-finite coordinate, OutOfRange
  // for a point outside the terrain's extent (naming the first such point),
  // ResourceExhausted above max_query_points; the result is then left empty.
  virtual Status Query(const QueryBatch& batch, QueryResult* result) = 0;

  virtual CacheStats stats() const = 0;
};

// The engine for `backend` over `source` (not owned; it must outlive the engine).
// kAuto picks CUDA where it is built and a device is present, else the CPU.
StatusOr<std::unique_ptr<Engine>> MakeEngine(Backend backend, TileSource* source, const EngineOptions& options);

}  // namespace vtim
