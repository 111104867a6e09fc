// DeviceSurfaceCache: surface tiles resident in device memory, and the paper's query
// pipeline run on the device. Host API without CUDA types.
//
// Layout (structure of arrays, one pool per tile size, `slots` slots each):
//   height[slot][(N+3)^2]  float, base heights with the halo (as SurfaceTile)
//   rci[slot][N^2]         float
//   uscs[slot][N^2]        uint8
//   meta[slot]             first patch entry, patch count, road block offset
// NURBS patches of all pools live in one arena: entries (header, pointer to the
// header, pointer to its data) and the data floats, allocated per tile. A tile's
// OpenCRG road block (road_block.h) lives in the same floats, found by its offset.
// The resident table maps TileKey -> slot: a TileHashTable kept on the host (the
// pipeline's page-in decisions are the host's) and mirrored to the device after
// every page-in, where kernels probe it (TileHashView).
//
// One query: points (local coordinates) are copied to the device; a kernel maps each
// to its tile key and inserts it into the batch's own open-addressing set (atomicCAS);
// a second compacts the set into the unique keys and looks each up in the resident
// table, listing the misses. Only the counts (and the misses, if any) come back to
// the host, which pages the missing tiles in: tiles are packed into pinned staging,
// sent in one asynchronous copy, and scattered into their slots by a kernel; the
// least recently used slots not needed by the batch are reused. A last kernel
// evaluates every point with the same EvaluateUndisturbed as the CPU.
//
// Surface tiles never change once imported, so nothing is written back; soil state
// (the mutable part) is the engine's.
//
// Thread safety: all methods are thread-safe; queries run one at a time.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/tile/nurbs_patch.h"
#include "vtim/tile/surface_tile.h"
#include "vtim/tile/terrain_grid.h"

namespace vtim {

struct DeviceCacheStats {
  uint64_t queries = 0;
  uint64_t points = 0;
  uint64_t hits = 0;           // unique tiles of a query found resident
  uint64_t misses = 0;         // unique tiles paged in
  uint64_t evictions = 0;
  uint64_t bytes_paged_in = 0; // bytes sent to the device for paged-in tiles
  uint32_t resident_tiles = 0;
  uint32_t capacity_tiles = 0; // per tile size
};

// Where the time of one query went (CUDA events, ms) and what it touched.
struct DeviceQueryTiming {
  double upload_ms = 0;    // points to the device
  double keys_ms = 0;      // hash, de-duplicate, look up (the two pipeline kernels)
  double page_in_ms = 0;   // the misses: read from the source, packed, copied, scattered
  double evaluate_ms = 0;  // the per-point evaluation kernel
  double download_ms = 0;  // results back
  double total_ms = 0;     // wall time of the whole call (host clock)
  uint32_t unique_tiles = 0;
  uint32_t missed_tiles = 0;
  uint64_t paged_bytes = 0;
};

class DeviceSurfaceCache {
 public:
  // Reads a tile and the patches over it (from the engine's source).
  using Loader = std::function<Status(const TerrainGrid&, const TileKey&, SurfaceTile*, std::vector<NurbsPatch>*)>;

  // A pool of `slots` tiles per tile size, for queries of up to max_points points.
  static StatusOr<std::unique_ptr<DeviceSurfaceCache>> Create(uint32_t slots, uint32_t max_points, Loader loader);
  ~DeviceSurfaceCache();

  // As TerrainEngine::EvaluateSurface: outputs given as non-null are filled, n entries
  // each. REQUIRES: every point inside the grid's extent, n <= max_points.
  // ResourceExhausted (and nothing filled) when the batch touches more than half the
  // pool's slots: the caller answers it another way.
  Status Evaluate(const TerrainGrid& grid, const double* lx, const double* ly, size_t n, double* base, float* slope_x,
                  float* slope_y, float* rci, uint8_t* uscs, DeviceQueryTiming* timing = nullptr);

  DeviceCacheStats stats() const;

  // Measured host-to-device bandwidth from pinned memory (GB/s), for the benchmark's floor.
  static double MeasureUploadBandwidth(size_t bytes);

 private:
  struct Impl;
  explicit DeviceSurfaceCache(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace vtim
