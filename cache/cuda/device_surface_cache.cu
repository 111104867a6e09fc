#include "device_surface_cache.h"

#include <cuda_runtime.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <map>
#include <mutex>

#include "vtim/cache/range_allocator.h"
#include "vtim/cache/tile_hash.h"
#include "vtim/mechanics/surface.h"

namespace vtim {
namespace {

constexpr int kThreads = 256;
constexpr unsigned long long kEmptyKey = ~0ull;

Status CudaError(cudaError_t e, const char* what) {
  return Status::Internal(std::string("device surface cache: ") + what + ": " + cudaGetErrorString(e));
}

#define VTIM_CUDA_OK(expr, what)                                  \
  do {                                                            \
    cudaError_t vtim_e_ = (expr);                                 \
    if (vtim_e_ != cudaSuccess) return CudaError(vtim_e_, what);  \
  } while (0)

// The batch's key of a tile: tx and ty in 32 bits each (the terrain is the batch's).
VTIM_HOSTDEV VTIM_INLINE unsigned long long BatchKey(const TileKey& k) {
  return (static_cast<unsigned long long>(uint32_t(k.ty)) << 32) | uint32_t(k.tx);
}

struct SlotMeta {
  int32_t patch_first = 0;
  int32_t patch_count = 0;
  int64_t road_first = -1;  // the slot's road block in the float arena (words); -1: no road
};

// Pipeline kernel 1: each point's tile key into the batch's set (linear probing,
// atomicCAS); pos[i] is the set slot that holds the point's key.
__global__ void KeysKernel(TerrainGrid grid, const double* lx, const double* ly, uint32_t n,
                           unsigned long long* set_keys, uint32_t mask, uint32_t* pos) {
  const uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= n) return;
  const TileKey k = grid.TileOfLocal(lx[i], ly[i]);
  const unsigned long long key = BatchKey(k);
  uint32_t h = uint32_t(HashTileKey(k)) & mask;
  while (true) {
    const unsigned long long seen = set_keys[h];
    if (seen == key) break;
    if (seen == kEmptyKey) {
      const unsigned long long prev = atomicCAS(&set_keys[h], kEmptyKey, key);
      if (prev == kEmptyKey || prev == key) break;
    }
    h = (h + 1) & mask;
  }
  pos[i] = h;
}

// Pipeline kernel 2: the set's keys compacted into the unique list; each looked up in
// the resident table (slot, or a miss listed for the host).
__global__ void UniqueKernel(uint32_t terrain, const unsigned long long* set_keys, uint32_t capacity,
                             uint32_t* set_value, unsigned long long* unique_key, uint32_t* unique_slot,
                             uint32_t* missed, uint32_t* counters, TileHashView resident,
                             unsigned long long* last_use, unsigned long long epoch) {
  const uint32_t s = blockIdx.x * blockDim.x + threadIdx.x;
  if (s >= capacity) return;
  const unsigned long long key = set_keys[s];
  if (key == kEmptyKey) return;
  const uint32_t u = atomicAdd(&counters[0], 1u);
  set_value[s] = u;
  unique_key[u] = key;
  const TileKey k{terrain, int32_t(uint32_t(key & 0xffffffffull)), int32_t(uint32_t(key >> 32))};
  const uint32_t slot = resident.Find(k);
  unique_slot[u] = slot;
  if (slot == kTileHashMiss) {
    missed[atomicAdd(&counters[1], 1u)] = u;
  } else {
    last_use[slot] = epoch;  // recency for the host's eviction choice
  }
}

// After a page-in: the slots of the unique keys again (the misses now resident).
__global__ void RelookupKernel(uint32_t terrain, const unsigned long long* unique_key, uint32_t count,
                               uint32_t* unique_slot, TileHashView resident) {
  const uint32_t u = blockIdx.x * blockDim.x + threadIdx.x;
  if (u >= count) return;
  const unsigned long long key = unique_key[u];
  unique_slot[u] = resident.Find(TileKey{terrain, int32_t(uint32_t(key & 0xffffffffull)), int32_t(uint32_t(key >> 32))});
}

// A piece of the staging buffer and where it goes.
struct Segment {
  uint64_t src;        // byte offset in the staging buffer
  uint64_t dst;        // device address
  uint64_t bytes;
};

// Page-in: one block per segment copies it from the staging buffer to its place
// (4-byte words where aligned, else bytes).
__global__ void ScatterKernel(const uint8_t* staging, const Segment* segments) {
  const Segment sg = segments[blockIdx.x];
  const uint8_t* src = staging + sg.src;
  uint8_t* dst = reinterpret_cast<uint8_t*>(sg.dst);
  if ((sg.src % 4 == 0) && (sg.dst % 4 == 0) && (sg.bytes % 4 == 0)) {
    const uint32_t* s4 = reinterpret_cast<const uint32_t*>(src);
    uint32_t* d4 = reinterpret_cast<uint32_t*>(dst);
    for (uint64_t w = threadIdx.x; w < sg.bytes / 4; w += blockDim.x) d4[w] = s4[w];
  } else {
    for (uint64_t b = threadIdx.x; b < sg.bytes; b += blockDim.x) dst[b] = src[b];
  }
}

struct EvalArgs {
  TerrainGrid grid;
  const double *lx, *ly;
  uint32_t n;
  const uint32_t* pos;
  const uint32_t* set_value;
  const unsigned long long* unique_key;
  const uint32_t* unique_slot;
  const float* height;
  const float* rci;
  const uint8_t* uscs;
  const SlotMeta* meta;
  const NurbsPatchHeader* const* header_ptr;
  const float* const* data_ptr;
  const float* floats;  // the arena's floats, where road blocks live (SlotMeta::road_first)
  float *out_height, *out_sx, *out_sy, *out_rci;
  uint8_t* out_uscs;
  uint32_t* error;  // set when a point's tile has no slot (a bug: the host then fails the query)
};

// The last kernel: every point from its tile, as the CPU's EvaluateSurface.
__global__ void EvaluateKernel(EvalArgs a) {
  const uint32_t i = blockIdx.x * blockDim.x + threadIdx.x;
  if (i >= a.n) return;
  const uint32_t u = a.set_value[a.pos[i]];
  const uint32_t slot = a.unique_slot[u];
  if (slot == kTileHashMiss) {
    atomicExch(a.error, 1u);
    return;
  }
  const unsigned long long key = a.unique_key[u];
  const int32_t tx = int32_t(uint32_t(key & 0xffffffffull)), ty = int32_t(uint32_t(key >> 32));
  const int cells = a.grid.tile_cells, stride = HeightStride(cells);
  SurfaceTileView view;
  view.base = HaloGridView{a.height + size_t(slot) * size_t(stride) * size_t(stride), stride, kHaloLow, cells,
                           float(a.grid.spacing), a.grid.interpolation};
  view.origin_x = float(tx * a.grid.tile_size());
  view.origin_y = float(ty * a.grid.tile_size());
  const SlotMeta m = a.meta[slot];
  view.patch_count = m.patch_count;
  view.patch_headers = a.header_ptr + m.patch_first;
  view.patch_data = a.data_ptr + m.patch_first;
  view.road = m.road_first >= 0 ? a.floats + m.road_first : nullptr;
  const double x = a.lx[i], y = a.ly[i];
  if (a.out_height) {
    const SurfaceSample s = EvaluateUndisturbed(view, float(x), float(y));
    a.out_height[i] = s.height;
    a.out_sx[i] = s.dhdx;
    a.out_sy[i] = s.dhdy;
  }
  if (a.out_rci || a.out_uscs) {
    int ci = int(floor((x - double(view.origin_x)) / a.grid.spacing));
    int cj = int(floor((y - double(view.origin_y)) / a.grid.spacing));
    ci = ci < 0 ? 0 : (ci > cells - 1 ? cells - 1 : ci);
    cj = cj < 0 ? 0 : (cj > cells - 1 ? cells - 1 : cj);
    const size_t c = size_t(slot) * size_t(cells) * size_t(cells) + size_t(cj) * size_t(cells) + size_t(ci);
    if (a.out_rci) a.out_rci[i] = a.rci[c];
    if (a.out_uscs) a.out_uscs[i] = a.uscs[c];
  }
}

template <typename T>
Status DeviceAlloc(T** p, size_t count) {
  VTIM_CUDA_OK(cudaMalloc(reinterpret_cast<void**>(p), std::max<size_t>(1, count) * sizeof(T)), "cudaMalloc");
  return Status::Ok();
}
template <typename T>
Status HostAlloc(T** p, size_t count) {
  VTIM_CUDA_OK(cudaHostAlloc(reinterpret_cast<void**>(p), std::max<size_t>(1, count) * sizeof(T), cudaHostAllocDefault),
               "cudaHostAlloc");
  return Status::Ok();
}

uint32_t PowerOfTwoAtLeast(uint64_t v) {
  uint32_t c = 16;
  while (c < v) c *= 2;
  return c;
}

size_t Align16(size_t b) { return (b + 15) & ~size_t(15); }

}  // namespace

struct DeviceSurfaceCache::Impl {
  struct SlotInfo {
    TileKey key;
    bool used = false;
    uint64_t last_use = 0;
    uint64_t entry_first = 0, entry_count = 0;          // patch entries
    std::vector<std::pair<uint64_t, uint64_t>> floats;  // each patch's data range
    std::pair<uint64_t, uint64_t> road{0, 0};           // the road block's range (size 0: none)
  };
  struct Pool {
    int32_t cells = 0, stride = 0;
    float* height = nullptr;
    float* rci = nullptr;
    uint8_t* uscs = nullptr;
    SlotMeta* meta = nullptr;
    TileHashSlot* table = nullptr;   // device mirror of `resident`
    unsigned long long* last_use = nullptr;  // device: the last batch that used each slot
    TileHashTable resident;
    std::vector<SlotInfo> info;
    std::vector<SlotMeta> host_meta;
    std::vector<unsigned long long> host_last_use;
    uint32_t used = 0;
  };

  uint32_t slots = 0, max_points = 0;
  Loader loader;
  mutable std::mutex mu;
  cudaStream_t stream = nullptr;
  cudaEvent_t ev[6] = {};
  std::map<int32_t, Pool> pools;  // by tile cells
  // The patch arena (all pools).
  uint64_t entry_capacity = 0, float_capacity = 0;
  NurbsPatchHeader* headers = nullptr;
  const NurbsPatchHeader** header_ptr = nullptr;
  const float** data_ptr = nullptr;
  float* floats = nullptr;
  RangeAllocator entries, float_ranges;
  // Batch buffers, device.
  double *d_lx = nullptr, *d_ly = nullptr;
  uint32_t *d_pos = nullptr, *d_set_value = nullptr, *d_unique_slot = nullptr, *d_missed = nullptr, *d_counters = nullptr;
  unsigned long long *d_set_keys = nullptr, *d_unique_key = nullptr;
  float *d_height = nullptr, *d_sx = nullptr, *d_sy = nullptr, *d_rci = nullptr;
  uint8_t* d_uscs = nullptr;
  uint32_t set_capacity = 0;
  // Batch buffers, pinned host.
  double *h_lx = nullptr, *h_ly = nullptr;
  uint32_t *h_counters = nullptr, *h_missed = nullptr;
  unsigned long long* h_unique_key = nullptr;
  float *h_height = nullptr, *h_sx = nullptr, *h_sy = nullptr, *h_rci = nullptr;
  uint8_t* h_uscs = nullptr;
  // Page-in staging (grown as needed).
  uint8_t* h_staging = nullptr;
  uint8_t* d_staging = nullptr;
  size_t staging_bytes = 0;
  uint64_t clock = 0;
  DeviceCacheStats stats;

  ~Impl() {
    for (auto& [cells, p] : pools) {
      cudaFree(p.height);
      cudaFree(p.rci);
      cudaFree(p.uscs);
      cudaFree(p.meta);
      cudaFree(p.table);
      cudaFree(p.last_use);
    }
    void* device[] = {headers, header_ptr, data_ptr, floats, d_lx, d_ly, d_pos, d_set_value, d_unique_slot, d_missed,
                      d_counters, d_set_keys, d_unique_key, d_height, d_sx, d_sy, d_rci, d_uscs, d_staging};
    for (void* p : device) cudaFree(p);
    void* host[] = {h_lx, h_ly, h_counters, h_missed, h_unique_key, h_height, h_sx, h_sy, h_rci, h_uscs,
                    h_staging};
    for (void* p : host) cudaFreeHost(p);
    for (cudaEvent_t e : ev) {
      if (e) cudaEventDestroy(e);
    }
    if (stream) cudaStreamDestroy(stream);
  }

  Status Init() {
    VTIM_CUDA_OK(cudaStreamCreateWithFlags(&stream, cudaStreamNonBlocking), "cudaStreamCreate");
    for (cudaEvent_t& e : ev) VTIM_CUDA_OK(cudaEventCreate(&e), "cudaEventCreate");
    const size_t n = max_points;
    set_capacity = PowerOfTwoAtLeast(2 * uint64_t(n));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_lx, n));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_ly, n));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_pos, n));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_set_keys, set_capacity));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_set_value, set_capacity));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_unique_key, n));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_unique_slot, n));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_missed, n));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_counters, 3));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_height, n));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_sx, n));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_sy, n));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_rci, n));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_uscs, n));
    VTIM_RETURN_IF_ERROR(HostAlloc(&h_lx, n));
    VTIM_RETURN_IF_ERROR(HostAlloc(&h_ly, n));
    VTIM_RETURN_IF_ERROR(HostAlloc(&h_counters, 3));
    VTIM_RETURN_IF_ERROR(HostAlloc(&h_missed, n));
    VTIM_RETURN_IF_ERROR(HostAlloc(&h_unique_key, n));
    VTIM_RETURN_IF_ERROR(HostAlloc(&h_height, n));
    VTIM_RETURN_IF_ERROR(HostAlloc(&h_sx, n));
    VTIM_RETURN_IF_ERROR(HostAlloc(&h_sy, n));
    VTIM_RETURN_IF_ERROR(HostAlloc(&h_rci, n));
    VTIM_RETURN_IF_ERROR(HostAlloc(&h_uscs, n));
    return GrowArena(uint64_t(slots) * 4, uint64_t(slots) * 1024);
  }

  // The pool for tiles of `cells` cells (made on first use).
  StatusOr<Pool*> PoolFor(int32_t cells) {
    auto it = pools.find(cells);
    if (it != pools.end()) return &it->second;
    Pool p;
    p.cells = cells;
    p.stride = HeightStride(cells);
    p.resident.Reset(slots);
    p.info.resize(slots);
    p.host_meta.resize(slots);
    const size_t heights = size_t(p.stride) * size_t(p.stride), values = size_t(cells) * size_t(cells);
    Status s = DeviceAlloc(&p.height, size_t(slots) * heights);
    if (s.ok()) s = DeviceAlloc(&p.rci, size_t(slots) * values);
    if (s.ok()) s = DeviceAlloc(&p.uscs, size_t(slots) * values);
    if (s.ok()) s = DeviceAlloc(&p.meta, slots);
    if (s.ok()) s = DeviceAlloc(&p.table, p.resident.capacity());
    if (s.ok()) s = DeviceAlloc(&p.last_use, slots);
    if (s.ok()) s = UploadTable(&p);
    if (!s.ok()) {
      cudaFree(p.height);
      cudaFree(p.rci);
      cudaFree(p.uscs);
      cudaFree(p.meta);
      cudaFree(p.table);
      cudaFree(p.last_use);
      return s;
    }
    stats.capacity_tiles = slots;
    return &pools.emplace(cells, std::move(p)).first->second;
  }

  Status UploadTable(Pool* p) {
    const TileHashView v = p->resident.view();
    VTIM_CUDA_OK(cudaMemcpyAsync(p->table, v.slots, size_t(v.mask + 1) * sizeof(TileHashSlot), cudaMemcpyHostToDevice,
                                 stream), "upload resident table");
    VTIM_CUDA_OK(cudaMemcpyAsync(p->meta, p->host_meta.data(), p->host_meta.size() * sizeof(SlotMeta),
                                 cudaMemcpyHostToDevice, stream), "upload slot metadata");
    p->host_last_use.resize(slots);
    for (uint32_t i = 0; i < slots; ++i) p->host_last_use[i] = p->info[i].last_use;
    VTIM_CUDA_OK(cudaMemcpyAsync(p->last_use, p->host_last_use.data(), slots * sizeof(unsigned long long),
                                 cudaMemcpyHostToDevice, stream), "upload recency");
    // The host vectors are read by the copies: wait before they may change.
    VTIM_CUDA_OK(cudaStreamSynchronize(stream), "synchronize");
    return Status::Ok();
  }

  // Enlarges the patch arena (copying what is in it) and rewrites the pointer arrays.
  Status GrowArena(uint64_t new_entries, uint64_t new_floats) {
    new_entries = std::max(new_entries, entry_capacity);
    new_floats = std::max(new_floats, float_capacity);
    NurbsPatchHeader* h = nullptr;
    const NurbsPatchHeader** hp = nullptr;
    const float** dp = nullptr;
    float* f = nullptr;
    // On any failure the new arrays go and the old arena stays as it was.
    auto release = [&](Status st) {
      cudaFree(h);
      cudaFree(hp);
      cudaFree(dp);
      cudaFree(f);
      return st;
    };
    Status st = DeviceAlloc(&h, new_entries);
    if (st.ok()) st = DeviceAlloc(&hp, new_entries);
    if (st.ok()) st = DeviceAlloc(&dp, new_entries);
    if (st.ok()) st = DeviceAlloc(&f, new_floats);
    if (!st.ok()) return release(st);
    if (entry_capacity > 0) {
      const cudaError_t e = cudaMemcpyAsync(h, headers, entry_capacity * sizeof(NurbsPatchHeader),
                                            cudaMemcpyDeviceToDevice, stream);
      if (e != cudaSuccess) return release(CudaError(e, "copy patch headers"));
    }
    if (float_capacity > 0) {
      const cudaError_t e = cudaMemcpyAsync(f, floats, float_capacity * sizeof(float), cudaMemcpyDeviceToDevice, stream);
      if (e != cudaSuccess) return release(CudaError(e, "copy patch data"));
    }
    // Every entry's pointers into the new arrays.
    std::vector<const NurbsPatchHeader*> hps(new_entries);
    std::vector<const float*> dps(new_entries, nullptr);
    for (uint64_t e = 0; e < new_entries; ++e) hps[e] = h + e;
    for (auto& [cells, p] : pools) {
      for (const SlotInfo& s : p.info) {
        // A slot being filled by this page-in may not have all its ranges yet; its
        // pointers are staged after every range is allocated.
        const uint64_t ready = std::min<uint64_t>(s.entry_count, s.floats.size());
        for (uint64_t k = 0; k < ready; ++k) dps[s.entry_first + k] = f + s.floats[k].first;
      }
    }
    cudaError_t e = cudaMemcpyAsync(hp, hps.data(), new_entries * sizeof(void*), cudaMemcpyHostToDevice, stream);
    if (e == cudaSuccess) e = cudaMemcpyAsync(dp, dps.data(), new_entries * sizeof(void*), cudaMemcpyHostToDevice, stream);
    if (e == cudaSuccess) e = cudaStreamSynchronize(stream);
    if (e != cudaSuccess) return release(CudaError(e, "upload patch pointers"));
    cudaFree(headers);
    cudaFree(header_ptr);
    cudaFree(data_ptr);
    cudaFree(floats);
    headers = h;
    header_ptr = hp;
    data_ptr = dp;
    floats = f;
    if (entry_capacity == 0) {
      entries.Reset(new_entries);
      float_ranges.Reset(new_floats);
    } else {
      entries.Grow(new_entries);
      float_ranges.Grow(new_floats);
    }
    entry_capacity = new_entries;
    float_capacity = new_floats;
    return Status::Ok();
  }

  void FreePatches(SlotInfo* s) {
    entries.Free(s->entry_first, s->entry_count);
    for (const auto& [offset, size] : s->floats) float_ranges.Free(offset, size);
    if (s->road.second > 0) float_ranges.Free(s->road.first, s->road.second);
    s->entry_first = s->entry_count = 0;
    s->floats.clear();
    s->road = {0, 0};
  }

  // A slot for a new tile: a free one, else the least recently used one not needed
  // by this batch (last_use < epoch), evicted.
  uint32_t TakeSlot(Pool* p, uint64_t epoch) {
    uint32_t best = kTileHashMiss;
    for (uint32_t i = 0; i < slots; ++i) {
      const SlotInfo& s = p->info[i];
      if (!s.used) return i;
      if (s.last_use < epoch && (best == kTileHashMiss || s.last_use < p->info[best].last_use)) best = i;
    }
    if (best != kTileHashMiss) {
      SlotInfo& s = p->info[best];
      p->resident.Erase(s.key);
      FreePatches(&s);
      s.used = false;
      s.key = TileKey{TileHashSlot::kEmptyTerrain, 0, 0};
      p->host_meta[best] = SlotMeta{};
      --p->used;
      ++stats.evictions;
    }
    return best;
  }

  Status EnsureStaging(size_t bytes) {
    if (bytes <= staging_bytes) return Status::Ok();
    const size_t want = std::max(bytes, 2 * staging_bytes);  // grown geometrically
    cudaFreeHost(h_staging);
    cudaFree(d_staging);
    h_staging = nullptr;
    d_staging = nullptr;
    staging_bytes = 0;
    VTIM_RETURN_IF_ERROR(HostAlloc(&h_staging, want));
    VTIM_RETURN_IF_ERROR(DeviceAlloc(&d_staging, want));
    staging_bytes = want;
    return Status::Ok();
  }

  // A missing tile on its way in.
  struct Incoming {
    uint32_t u = 0, slot = 0;
    SurfaceTile tile;
    std::vector<NurbsPatch> patches;
  };

  // Reads the missing tiles, places them in slots, and sends them in one copy.
  Status PageIn(const TerrainGrid& grid, Pool* p, uint32_t missed, uint64_t epoch, uint64_t* bytes) {
    std::vector<Incoming> in(missed);
    for (uint32_t m = 0; m < missed; ++m) {
      in[m].u = h_missed[m];
      const unsigned long long key = h_unique_key[in[m].u];
      const TileKey k{grid.terrain, int32_t(uint32_t(key & 0xffffffffull)), int32_t(uint32_t(key >> 32))};
      VTIM_RETURN_IF_ERROR(loader(grid, k, &in[m].tile, &in[m].patches));
      const size_t values = size_t(p->cells) * size_t(p->cells);
      if (in[m].tile.cells != p->cells || in[m].tile.height.size() != size_t(p->stride) * size_t(p->stride) ||
          in[m].tile.rci.size() != values || in[m].tile.uscs.size() != values) {
        return Status::Corruption("tile (" + std::to_string(k.tx) + ", " + std::to_string(k.ty) + ") has " +
                                  std::to_string(in[m].tile.cells) + " cells, its terrain " + std::to_string(p->cells));
      }
      in[m].tile.key = k;
    }
    // Recency of every slot (the pipeline kernel marked this batch's hits).
    VTIM_CUDA_OK(cudaMemcpyAsync(p->host_last_use.data(), p->last_use, slots * sizeof(unsigned long long),
                                 cudaMemcpyDeviceToHost, stream), "recency");
    VTIM_CUDA_OK(cudaStreamSynchronize(stream), "synchronize");
    for (uint32_t i = 0; i < slots; ++i) p->info[i].last_use = std::max<uint64_t>(p->info[i].last_use, p->host_last_use[i]);
    // Slots (evictions free arena space), then every patch's arena offsets; offsets
    // survive a growth of the arena, so pointers are computed only after all fit.
    std::vector<uint32_t> taken;
    for (Incoming& t : in) {
      t.slot = TakeSlot(p, epoch);
      if (t.slot == kTileHashMiss) {
        return Undo(p, taken, Status::Internal("no free device cache slot for a batch within its limit"));
      }
      taken.push_back(t.slot);
      p->info[t.slot].last_use = epoch;  // not taken again by this batch
      p->info[t.slot].used = true;
      ++p->used;
    }
    // From here every failure gives the taken slots back empty (Undo), so that no key
    // is left pointing at a slot whose data did not arrive.
    const Status filled = Fill(p, in, bytes);
    if (!filled.ok()) return Undo(p, taken, filled);
    stats.misses += missed;
    stats.bytes_paged_in += *bytes;
    return Status::Ok();
  }

  // The taken slots' patch ranges, the staging buffer, one copy and the scatter.
  Status Fill(Pool* p, std::vector<Incoming>& in, uint64_t* bytes) {
    for (Incoming& t : in) {
      SlotInfo& s = p->info[t.slot];
      const uint64_t count = t.patches.size();
      uint64_t first = entries.Allocate(count);
      while (first == RangeAllocator::kNone) {
        VTIM_RETURN_IF_ERROR(GrowArena(2 * entry_capacity + count, float_capacity));
        first = entries.Allocate(count);
      }
      s.entry_first = first;
      s.entry_count = count;
      for (const NurbsPatch& np : t.patches) {
        uint64_t fo = float_ranges.Allocate(np.data.size());
        while (fo == RangeAllocator::kNone) {
          VTIM_RETURN_IF_ERROR(GrowArena(entry_capacity, 2 * float_capacity + np.data.size()));
          fo = float_ranges.Allocate(np.data.size());
        }
        s.floats.push_back({fo, np.data.size()});
      }
      // The road block: float words addressed by offset, so an arena growth keeps it.
      const uint64_t words = t.tile.road.size();
      if (words > 0) {
        uint64_t ro = float_ranges.Allocate(words);
        while (ro == RangeAllocator::kNone) {
          VTIM_RETURN_IF_ERROR(GrowArena(entry_capacity, 2 * float_capacity + words));
          ro = float_ranges.Allocate(words);
        }
        s.road = {ro, words};
      }
    }
    // Staging layout: for every tile its heights, rci, uscs, its road block, then its
    // patches' headers, pointers and data; one segment each.
    const size_t hb = size_t(p->stride) * size_t(p->stride) * 4, vb = size_t(p->cells) * size_t(p->cells);
    size_t total = 0, segments = 0;
    for (const Incoming& t : in) {
      total += Align16(hb) + Align16(vb * 4) + Align16(vb) + Align16(t.tile.road.size() * 4);
      segments += 4;
      for (const NurbsPatch& np : t.patches) {
        total += Align16(sizeof(NurbsPatchHeader)) + Align16(2 * sizeof(void*)) + Align16(np.data.size() * 4);
        segments += 4;
      }
    }
    total += Align16(segments * sizeof(Segment));
    VTIM_RETURN_IF_ERROR(EnsureStaging(total));
    std::vector<Segment> seg;
    seg.reserve(segments);
    size_t at = 0;
    auto device = [](const void* ptr) { return uint64_t(reinterpret_cast<uintptr_t>(ptr)); };
    auto put = [&](const void* src, size_t n, uint64_t dst) {
      std::memcpy(h_staging + at, src, n);
      seg.push_back(Segment{at, dst, n});
      at += Align16(n);
    };
    for (Incoming& t : in) {
      SlotInfo& s = p->info[t.slot];
      put(t.tile.height.data(), hb, device(p->height + size_t(t.slot) * (hb / 4)));
      put(t.tile.rci.data(), vb * 4, device(p->rci + size_t(t.slot) * vb));
      put(t.tile.uscs.data(), vb, device(p->uscs + size_t(t.slot) * vb));
      if (s.road.second > 0) put(t.tile.road.data(), s.road.second * 4, device(floats + s.road.first));
      for (size_t k = 0; k < t.patches.size(); ++k) {
        const NurbsPatch& np = t.patches[k];
        const uint64_t e = s.entry_first + k, fo = s.floats[k].first;
        put(&np.header, sizeof(NurbsPatchHeader), device(headers + e));
        // header_ptr[e] and data_ptr[e] live in two arrays: two 8-byte segments.
        const void* pointers[2] = {headers + e, floats + fo};
        std::memcpy(h_staging + at, pointers, 2 * sizeof(void*));
        seg.push_back(Segment{at, device(header_ptr + e), sizeof(void*)});
        seg.push_back(Segment{at + sizeof(void*), device(data_ptr + e), sizeof(void*)});
        at += Align16(2 * sizeof(void*));
        put(np.data.data(), np.data.size() * 4, device(floats + fo));
      }
      s.key = t.tile.key;
      p->host_meta[t.slot] =
          SlotMeta{int32_t(s.entry_first), int32_t(s.entry_count), s.road.second > 0 ? int64_t(s.road.first) : -1};
    }
    const size_t seg_at = at;
    std::memcpy(h_staging + seg_at, seg.data(), seg.size() * sizeof(Segment));
    const size_t bytes_sent = seg_at + seg.size() * sizeof(Segment);
    VTIM_CUDA_OK(cudaMemcpyAsync(d_staging, h_staging, bytes_sent, cudaMemcpyHostToDevice, stream), "page-in copy");
    const Segment* d_seg = reinterpret_cast<const Segment*>(d_staging + seg_at);
    ScatterKernel<<<unsigned(seg.size()), kThreads, 0, stream>>>(d_staging, d_seg);
    VTIM_CUDA_OK(cudaGetLastError(), "scatter kernel");
    for (const Incoming& t : in) p->resident.Insert(t.tile.key, t.slot);  // only now that the data is on its way
    VTIM_RETURN_IF_ERROR(UploadTable(p));  // synchronizes: the staging buffer is free again
    *bytes = bytes_sent;
    return Status::Ok();
  }

  // Gives the slots of a failed page-in back empty and republishes the table.
  Status Undo(Pool* p, const std::vector<uint32_t>& taken, Status failure) {
    for (uint32_t slot : taken) {
      SlotInfo& s = p->info[slot];
      if (s.key.terrain != TileHashSlot::kEmptyTerrain && p->resident.Find(s.key) == slot) p->resident.Erase(s.key);
      FreePatches(&s);
      s.used = false;
      s.key = TileKey{TileHashSlot::kEmptyTerrain, 0, 0};
      p->host_meta[slot] = SlotMeta{};
      --p->used;
    }
    (void)UploadTable(p);
    return failure;
  }

  Status Evaluate(const TerrainGrid& grid, const double* lx, const double* ly, size_t n, double* base, float* slope_x,
                  float* slope_y, float* rci, uint8_t* uscs, DeviceQueryTiming* timing) {
    const auto t0 = std::chrono::steady_clock::now();
    DeviceQueryTiming t;
    if (n == 0) return Status::Ok();
    if (n > max_points) {
      return Status::ResourceExhausted("a device query holds " + std::to_string(n) + " points; the limit is " +
                                       std::to_string(max_points));
    }
    std::lock_guard<std::mutex> lock(mu);
    StatusOr<Pool*> pool = PoolFor(grid.tile_cells);
    if (!pool.ok()) return pool.status();
    Pool* p = *pool;
    std::memcpy(h_lx, lx, n * sizeof(double));
    std::memcpy(h_ly, ly, n * sizeof(double));
    const uint64_t tiles = uint64_t(grid.tiles_x()) * uint64_t(grid.tiles_y());
    const uint32_t cap = std::min(set_capacity, PowerOfTwoAtLeast(2 * std::min<uint64_t>(n, tiles)));
    cudaEventRecord(ev[0], stream);
    VTIM_CUDA_OK(cudaMemcpyAsync(d_lx, h_lx, n * sizeof(double), cudaMemcpyHostToDevice, stream), "upload x");
    VTIM_CUDA_OK(cudaMemcpyAsync(d_ly, h_ly, n * sizeof(double), cudaMemcpyHostToDevice, stream), "upload y");
    cudaEventRecord(ev[1], stream);
    VTIM_CUDA_OK(cudaMemsetAsync(d_set_keys, 0xff, size_t(cap) * sizeof(unsigned long long), stream), "clear set");
    VTIM_CUDA_OK(cudaMemsetAsync(d_counters, 0, 3 * sizeof(uint32_t), stream), "clear counters");
    const unsigned blocks = unsigned((n + kThreads - 1) / kThreads);
    const uint64_t epoch = ++clock;
    KeysKernel<<<blocks, kThreads, 0, stream>>>(grid, d_lx, d_ly, uint32_t(n), d_set_keys, cap - 1, d_pos);
    UniqueKernel<<<(cap + kThreads - 1) / kThreads, kThreads, 0, stream>>>(
        grid.terrain, d_set_keys, cap, d_set_value, d_unique_key, d_unique_slot, d_missed, d_counters,
        TileHashView{p->table, p->resident.capacity() - 1}, p->last_use, epoch);
    VTIM_CUDA_OK(cudaGetLastError(), "pipeline kernels");
    cudaEventRecord(ev[2], stream);
    VTIM_CUDA_OK(cudaMemcpyAsync(h_counters, d_counters, 2 * sizeof(uint32_t), cudaMemcpyDeviceToHost, stream),
                 "counts");
    VTIM_CUDA_OK(cudaStreamSynchronize(stream), "synchronize");
    const uint32_t unique = h_counters[0], missed = h_counters[1];
    if (unique > slots / 2) {
      return Status::ResourceExhausted("a query touches " + std::to_string(unique) + " tiles; the device cache answers " +
                                       "at most half its " + std::to_string(slots) + " slots at once");
    }
    const auto p0 = std::chrono::steady_clock::now();
    if (missed > 0) {
      VTIM_CUDA_OK(cudaMemcpyAsync(h_missed, d_missed, missed * sizeof(uint32_t), cudaMemcpyDeviceToHost, stream), "misses");
      VTIM_CUDA_OK(cudaMemcpyAsync(h_unique_key, d_unique_key, unique * sizeof(unsigned long long), cudaMemcpyDeviceToHost,
                                   stream), "unique keys");
      VTIM_CUDA_OK(cudaStreamSynchronize(stream), "synchronize");
      VTIM_RETURN_IF_ERROR(PageIn(grid, p, missed, epoch, &t.paged_bytes));
      RelookupKernel<<<(unique + kThreads - 1) / kThreads, kThreads, 0, stream>>>(
          grid.terrain, d_unique_key, unique, d_unique_slot, TileHashView{p->table, p->resident.capacity() - 1});
      VTIM_CUDA_OK(cudaGetLastError(), "relookup kernel");
    }
    const auto p1 = std::chrono::steady_clock::now();
    stats.hits += unique - missed;
    cudaEventRecord(ev[3], stream);
    const bool heights = base != nullptr;
    EvalArgs a{grid,
               d_lx,
               d_ly,
               uint32_t(n),
               d_pos,
               d_set_value,
               d_unique_key,
               d_unique_slot,
               p->height,
               p->rci,
               p->uscs,
               p->meta,
               header_ptr,
               data_ptr,
               floats,
               heights ? d_height : nullptr,
               d_sx,
               d_sy,
               rci ? d_rci : nullptr,
               uscs ? d_uscs : nullptr,
               d_counters + 2};
    EvaluateKernel<<<blocks, kThreads, 0, stream>>>(a);
    VTIM_CUDA_OK(cudaGetLastError(), "evaluate kernel");
    cudaEventRecord(ev[4], stream);
    if (heights) {
      VTIM_CUDA_OK(cudaMemcpyAsync(h_height, d_height, n * 4, cudaMemcpyDeviceToHost, stream), "heights");
      VTIM_CUDA_OK(cudaMemcpyAsync(h_sx, d_sx, n * 4, cudaMemcpyDeviceToHost, stream), "slopes");
      VTIM_CUDA_OK(cudaMemcpyAsync(h_sy, d_sy, n * 4, cudaMemcpyDeviceToHost, stream), "slopes");
    }
    if (rci) VTIM_CUDA_OK(cudaMemcpyAsync(h_rci, d_rci, n * 4, cudaMemcpyDeviceToHost, stream), "rci");
    if (uscs) VTIM_CUDA_OK(cudaMemcpyAsync(h_uscs, d_uscs, n, cudaMemcpyDeviceToHost, stream), "uscs");
    VTIM_CUDA_OK(cudaMemcpyAsync(h_counters + 2, d_counters + 2, sizeof(uint32_t), cudaMemcpyDeviceToHost, stream),
                 "error flag");
    cudaEventRecord(ev[5], stream);
    VTIM_CUDA_OK(cudaStreamSynchronize(stream), "synchronize");
    if (h_counters[2] != 0) return Status::Internal("device surface cache: a point's tile was not resident after page-in");
    if (heights) {
      for (size_t i = 0; i < n; ++i) base[i] = grid.z_reference + double(h_height[i]);
      std::memcpy(slope_x, h_sx, n * 4);
      std::memcpy(slope_y, h_sy, n * 4);
    }
    if (rci) std::memcpy(rci, h_rci, n * 4);
    if (uscs) std::memcpy(uscs, h_uscs, n);
    ++stats.queries;
    stats.points += n;
    uint32_t resident = 0;
    for (const auto& [cells, pl] : pools) resident += pl.used;
    stats.resident_tiles = resident;
    if (timing) {
      float ms = 0;
      cudaEventElapsedTime(&ms, ev[0], ev[1]);
      t.upload_ms = ms;
      cudaEventElapsedTime(&ms, ev[1], ev[2]);
      t.keys_ms = ms;
      t.page_in_ms = std::chrono::duration<double, std::milli>(p1 - p0).count();
      cudaEventElapsedTime(&ms, ev[3], ev[4]);
      t.evaluate_ms = ms;
      cudaEventElapsedTime(&ms, ev[4], ev[5]);
      t.download_ms = ms;
      t.unique_tiles = unique;
      t.missed_tiles = missed;
      t.total_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
      *timing = t;
    }
    return Status::Ok();
  }
};

DeviceSurfaceCache::DeviceSurfaceCache(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
DeviceSurfaceCache::~DeviceSurfaceCache() = default;

StatusOr<std::unique_ptr<DeviceSurfaceCache>> DeviceSurfaceCache::Create(uint32_t slots, uint32_t max_points,
                                                                         Loader loader) {
  if (slots < 4) return Status::InvalidArgument("the device cache needs at least 4 slots");
  if (max_points < 1 || max_points > (1u << 28)) return Status::InvalidArgument("max_points must be in [1, 2^28]");
  auto impl = std::make_unique<Impl>();
  impl->slots = slots;
  impl->max_points = max_points;
  impl->loader = std::move(loader);
  impl->stats.capacity_tiles = slots;
  VTIM_RETURN_IF_ERROR(impl->Init());
  return std::unique_ptr<DeviceSurfaceCache>(new DeviceSurfaceCache(std::move(impl)));
}

Status DeviceSurfaceCache::Evaluate(const TerrainGrid& grid, const double* lx, const double* ly, size_t n, double* base,
                                    float* slope_x, float* slope_y, float* rci, uint8_t* uscs,
                                    DeviceQueryTiming* timing) {
  return impl_->Evaluate(grid, lx, ly, n, base, slope_x, slope_y, rci, uscs, timing);
}

DeviceCacheStats DeviceSurfaceCache::stats() const {
  std::lock_guard<std::mutex> lock(impl_->mu);
  return impl_->stats;
}

double DeviceSurfaceCache::MeasureUploadBandwidth(size_t bytes) {
  void* h = nullptr;
  void* d = nullptr;
  if (cudaHostAlloc(&h, bytes, cudaHostAllocDefault) != cudaSuccess) return 0;
  if (cudaMalloc(&d, bytes) != cudaSuccess) {
    cudaFreeHost(h);
    return 0;
  }
  std::memset(h, 1, bytes);
  cudaEvent_t a, b;
  cudaEventCreate(&a);
  cudaEventCreate(&b);
  float best = 1e30f;
  for (int r = 0; r < 5; ++r) {
    cudaEventRecord(a);
    cudaMemcpyAsync(d, h, bytes, cudaMemcpyHostToDevice);
    cudaEventRecord(b);
    cudaEventSynchronize(b);
    float ms = 0;
    cudaEventElapsedTime(&ms, a, b);
    best = std::min(best, ms);
  }
  cudaEventDestroy(a);
  cudaEventDestroy(b);
  cudaFree(d);
  cudaFreeHost(h);
  return double(bytes) / (double(best) * 1e-3) / 1e9;
}

}  // namespace vtim
