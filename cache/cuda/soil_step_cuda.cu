#include "soil_step_cuda.h"

#include <cuda_runtime.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <thread>

#include "cuda_support.h"
#include "vtim/cache/step_trace.h"
#include "vtim/mechanics/compaction.h"
#include "vtim/mechanics/contact_step.h"
#include "vtim/mechanics/subsoil_stress.h"
#include "vtim/mechanics/thread_pool.h"

namespace vtim {
namespace {

constexpr int kThreads = kSoilPatch * kSoilPatch;  // per block: one patch of one layer
constexpr int kDepthThreads = 256;
constexpr size_t kMaxFrontierBytes = 96 * 1024;  // dynamic shared memory of the walk

struct DeviceRegion {
  int32_t nx, ny, layers;
  float spacing, origin_x, origin_y;
  const float* layer_thickness;
  SoilNode* nodes;
  const uint8_t* soil_class;
  const SoilConstants* constants;
};

// The region's grid as a SoilRegionView (sizes, spacing, origin; no arrays): what
// its patches' boxes are computed from.
__host__ __device__ SoilRegionView GridOf(const DeviceRegion& r) {
  SoilRegionView view;
  view.nx = r.nx;
  view.ny = r.ny;
  view.layers = r.layers;
  view.spacing = r.spacing;
  view.origin_x = r.origin_x;
  view.origin_y = r.origin_y;
  return view;
}

// Each node's depth from its column's layers at the step's start (a pass of its own:
// the next kernel moves the layers).
__global__ void NodeDepths(DeviceRegion r, float* depth) {
  const size_t node = size_t(blockIdx.x) * blockDim.x + threadIdx.x;
  if (node >= size_t(r.nx) * r.ny * r.layers) return;
  const size_t column = node / size_t(r.layers);
  const int k = int(node % size_t(r.layers));
  const SoilNode* col = r.nodes + column * size_t(r.layers);
  float d = 0;
  for (int m = 0; m < k; ++m) d += LayerThickness(col[m], r.layer_thickness[m]);
  depth[node] = d + 0.5f * LayerThickness(col[k], r.layer_thickness[k]);
}

// Where a region's nodes lie in the resident tiles: column (i, j) of the region is
// column (I0 + i, J0 + j) of the terrain, in tile (I / C, J / C).
struct RegionTiles {
  int32_t nx, ny, layers, I0, J0, C, tile_x0, tile_y0, tiles_x;
  SoilNode* const* tiles;  // [tiles_y * tiles_x] slot pointers
  __device__ SoilNode* At(size_t node) const {
    const size_t column = node / size_t(layers);
    const int32_t k = int32_t(node % size_t(layers));
    const int32_t I = I0 + int32_t(column % size_t(nx)), J = J0 + int32_t(column / size_t(nx));
    SoilNode* tile = tiles[(J / C - tile_y0) * tiles_x + (I / C - tile_x0)];
    return tile + (size_t(J % C) * size_t(C) + size_t(I % C)) * size_t(layers) + size_t(k);
  }
};

__global__ void GatherRegionNodes(RegionTiles t, SoilNode* out) {
  const size_t node = size_t(blockIdx.x) * blockDim.x + threadIdx.x;
  if (node < size_t(t.nx) * t.ny * t.layers) out[node] = *t.At(node);
}

__global__ void ScatterRegionNodes(RegionTiles t, const SoilNode* in) {
  const size_t node = size_t(blockIdx.x) * blockDim.x + threadIdx.x;
  if (node < size_t(t.nx) * t.ny * t.layers) *t.At(node) = in[node];
}

// Each column's compaction sinkage after the step, as the host sums it.
__global__ void RegionSinkage(DeviceRegion r, float* sinkage) {
  const size_t column = size_t(blockIdx.x) * blockDim.x + threadIdx.x;
  if (column >= size_t(r.nx) * r.ny) return;
  sinkage[column] = ColumnSinkage(r.nodes + column * size_t(r.layers), r.layer_thickness, r.layers);
}

// Shear and bulldozing, a thread per contact: each one's move from the columns as the
// compaction left them (ContactKernel), then the moves into the columns (atomics).
__global__ void ContactKernel(SoilRegionView r, const SurfaceLoad* loads, int n, ContactMove* moves,
                              LoadResponse* out) {
  const int i = int(blockIdx.x * blockDim.x + threadIdx.x);
  if (i < n) moves[i] = ContactStep(r, loads[i], &out[i]);
}

__global__ void ApplyContactMoves(SoilRegionView r, const ContactMove* moves, int n, double* bulldozed) {
  const int i = int(blockIdx.x * blockDim.x + threadIdx.x);
  if (i >= n) return;
  ApplyContactMove(r, moves[i]);
  if (moves[i].volume > 0) atomicAdd(bulldozed, double(moves[i].volume));
}

// The clusters a patch's nodes in one layer sum, handed to `consume` in chunks of at
// most kList indices (in increasing flat order, as on the CPU). Every thread of the
// block calls it; consume(list, count) runs in all of them.
constexpr int kList = 512;
// pick(m) for m in [0, total): the cluster entry m stands for where it is used, else
// -1 (in increasing cluster order as m grows).
template <typename Pick, typename Consume>
__device__ void ForPickedClusters(int total, Pick pick, int* list, int* count, int* warp_counts, Consume consume) {
  const int lane = int(threadIdx.x) & 31, warp = int(threadIdx.x) >> 5;
  if (threadIdx.x == 0) *count = 0;
  __syncthreads();
  for (int base = 0; base < total; base += kThreads) {
    const int m = base + int(threadIdx.x);
    const int c = m < total ? pick(m) : -1;
    const bool used = c >= 0;
    const unsigned mask = __ballot_sync(0xffffffffu, used);
    if (lane == 0) warp_counts[warp] = __popc(mask);
    __syncthreads();
    int before = *count;
    for (int w = 0; w < warp; ++w) before += warp_counts[w];
    if (used) list[before + __popc(mask & ((1u << lane) - 1u))] = c;
    __syncthreads();
    if (threadIdx.x == 0) {
      for (int w = 0; w < kThreads / 32; ++w) *count += warp_counts[w];
    }
    __syncthreads();
    const int n = *count;
    if (n > kList - kThreads || (base + kThreads >= total && n > 0)) {
      consume(list, n);
      __syncthreads();
      if (threadIdx.x == 0) *count = 0;
      __syncthreads();
    }
  }
  // The last reads of *count before the caller's next use of it: a plain barrier
  // (the kernel's next ones are __syncthreads_count and _or), as at the walk's end.
  __syncthreads();
}

// Every cluster tested (ClusterUsed over all of them, as the CPU's scan).
template <typename Consume>
__device__ void ForUsedClusters(const ClusterCell* cells, int total, const PatchBox& box, float z, float ratio,
                                int* list, int* count, int* warp_counts, Consume consume) {
  ForPickedClusters(
      total, [&](int i) { return ClusterUsed(cells, i, box, z, ratio) ? i : -1; }, list, count, warp_counts, consume);
}

// The first layer at which cluster c is far enough for the patch (layers: none of
// them): ClusterFar only grows with depth (z_k increases), so a bisection finds it.
__device__ int FirstFarLayer(const ClusterCell& c, const PatchBox& box, const float* layer_z, int layers, float ratio) {
  int lo = 0, hi = layers;
  while (lo < hi) {
    const int mid = (lo + hi) >> 1;
    if (ClusterFar(c, box, layer_z[mid], ratio)) {
      hi = mid;
    } else {
      lo = mid + 1;
    }
  }
  return lo;
}

// Per patch (one block each): the clusters its nodes use in some layer, and in which.
// ClusterUsed at layer k is far(c) and not far(parent), so c is used exactly in the
// layers [FirstFarLayer(c), FirstFarLayer(parent)) (to the last layer where it has no
// parent). Written in increasing cluster order to ranges[patch * total + m] as
// (cluster, first | end << 16), their number to range_count[patch]; the stress
// kernel's blocks then test these few entries, not every cluster.
__global__ void PatchClusterRanges(SoilRegionView view, const ClusterCell* cells, int total, const float* layer_z,
                                   float ratio, int2* ranges, int* range_count) {
  __shared__ int count;
  __shared__ int warp_counts[kThreads / 32];
  const int patches_x = SoilPatchesX(view);
  const int px = int(blockIdx.x) % patches_x, py = int(blockIdx.x) / patches_x;
  const PatchBox box = SoilPatchBox(view, px, py);
  const int layers = view.layers;
  int2* out = ranges + size_t(blockIdx.x) * size_t(total);
  if (threadIdx.x == 0) count = 0;
  __syncthreads();
  for (int base = 0; base < total; base += kThreads) {
    const int c = base + int(threadIdx.x);
    int first = layers, end = layers;
    if (c < total) {
      first = FirstFarLayer(cells[c], box, layer_z, layers, ratio);
      if (first < layers && cells[c].parent >= 0) end = FirstFarLayer(cells[cells[c].parent], box, layer_z, layers, ratio);
    }
    // Appended in thread order; each thread writes its own entry after the barrier.
    const bool used = first < end;
    const int lane = int(threadIdx.x) & 31, warp = int(threadIdx.x) >> 5;
    const unsigned mask = __ballot_sync(0xffffffffu, used);
    if (lane == 0) warp_counts[warp] = __popc(mask);
    __syncthreads();
    int at = count;
    for (int w = 0; w < warp; ++w) at += warp_counts[w];
    if (used) out[at + __popc(mask & ((1u << lane) - 1u))] = make_int2(c, first | (end << 16));
    __syncthreads();
    if (threadIdx.x == 0) {
      for (int w = 0; w < kThreads / 32; ++w) count += warp_counts[w];
    }
    __syncthreads();
  }
  if (threadIdx.x == 0) range_count[blockIdx.x] = count;
}

// The cluster tree on the device: each level's clusters in their parents' order, so
// a cluster's children are one run of the level below.
struct ClusterTree {
  const ClusterCell* cells;
  const int* child_first;
  const int* child_count;
  int top_first, top_count;
  int cap;  // frontier capacity (FrontierBound); 0: walk by scanning every cluster
  // Where cap is 0: each patch's clusters with their layers (PatchClusterRanges
  // writes them, the stress kernel reads them), or null to test every cluster in
  // every block.
  int2* ranges;
  int* range_count;
};

// Appends the threads' flagged values to out[*size] in thread order (deterministic).
// Past `capacity` nothing is written and *error is set.
__device__ void AppendInOrder(bool flag, int value, int* out, int* size, int capacity, int* warp_counts, int* error) {
  const int lane = int(threadIdx.x) & 31, warp = int(threadIdx.x) >> 5;
  const unsigned mask = __ballot_sync(0xffffffffu, flag);
  if (lane == 0) warp_counts[warp] = __popc(mask);
  __syncthreads();
  int before = *size;
  for (int w = 0; w < warp; ++w) before += warp_counts[w];
  if (flag) {
    const int at = before + __popc(mask & ((1u << lane) - 1u));
    if (at < capacity) {
      out[at] = value;
    } else {
      atomicExch(error, 1);
    }
  }
  __syncthreads();
  if (threadIdx.x == 0) {
    for (int w = 0; w < kThreads / 32; ++w) *size += warp_counts[w];
    if (*size > capacity) *size = capacity;
  }
  __syncthreads();
}

// The clusters a patch's nodes sum, walking the tree from the top: a cluster far
// enough for the patch is used (its parent, having been walked into, was not); one
// that is not hands its children to the next round. The same set as ClusterUsed over
// every cluster (the CPU's scan), found by testing about as many clusters as are
// used. consume(list, n) runs in every thread for each chunk of used clusters.
// Shared: list[kList], and in `frontier` 3 x cap ints.
template <typename Consume>
__device__ void WalkClusters(const ClusterTree& t, const PatchBox& box, float z, float ratio, int* list, int* count,
                             int* frontier_shared, int* warp_counts, int* sizes, int* error, Consume consume) {
  int* frontier = frontier_shared;
  int* next = frontier_shared + t.cap;
  int* offsets = frontier_shared + 2 * t.cap;
  if (threadIdx.x == 0) {
    *count = 0;
    sizes[0] = -1;  // round 0 walks the top level's run
  }
  __syncthreads();
  while (true) {
    // This round's clusters: the top run, or the children of the frontier.
    const int f = sizes[0];
    int total;
    if (f < 0) {
      total = t.top_count;
    } else {
      // Exclusive prefix of the frontier's child counts: each thread a stretch, then
      // the stretches' sums in order.
      const int per = (f + kThreads - 1) / kThreads, first = int(threadIdx.x) * per;
      const int last = min(f, first + per);
      int sum = 0;
      for (int k = first; k < last; ++k) sum += t.child_count[frontier[k]];
      __shared__ int partial[kThreads];
      partial[threadIdx.x] = sum;
      __syncthreads();
      if (threadIdx.x == 0) {
        int run = 0;
        for (int k = 0; k < kThreads; ++k) {
          const int v = partial[k];
          partial[k] = run;
          run += v;
        }
        sizes[2] = run;
      }
      __syncthreads();
      int run = partial[threadIdx.x];
      for (int k = first; k < last; ++k) {
        offsets[k] = run;
        run += t.child_count[frontier[k]];
      }
      __syncthreads();
      total = sizes[2];
    }
    if (total == 0) break;
    if (threadIdx.x == 0) sizes[1] = 0;
    __syncthreads();
    for (int base = 0; base < total; base += kThreads) {
      const int e = base + int(threadIdx.x);
      int c = -1;
      if (e < total) {
        if (f < 0) {
          c = t.top_first + e;
        } else {
          int lo = 0, hi = f - 1;  // the last frontier entry whose offset is <= e
          while (lo < hi) {
            const int mid = (lo + hi + 1) >> 1;
            if (offsets[mid] <= e) lo = mid; else hi = mid - 1;
          }
          c = t.child_first[frontier[lo]] + (e - offsets[lo]);
        }
      }
      const bool far = c >= 0 && ClusterFar(t.cells[c], box, z, ratio);
      AppendInOrder(far, c, list, count, kList, warp_counts, error);
      // The next frontier; its bound holds by construction (FrontierBound), an
      // overflow is reported rather than written past the end.
      AppendInOrder(c >= 0 && !far, c, next, &sizes[1], t.cap, warp_counts, error);
      const int n = *count;
      if (n > kList - kThreads) {
        consume(list, n);
        __syncthreads();
        if (threadIdx.x == 0) *count = 0;
        __syncthreads();
      }
    }
    // The next round walks the children of the clusters that were not far enough.
    const int nf = sizes[1];
    for (int k = int(threadIdx.x); k < nf; k += kThreads) frontier[k] = next[k];
    __syncthreads();
    if (threadIdx.x == 0) sizes[0] = nf;
    __syncthreads();
    if (nf == 0) break;
  }
  const int n = *count;
  if (n > 0) consume(list, n);
  __syncthreads();
}

// The sums over a step's nodes (FinishSoilStep's totals), by atomics per warp.
struct NodeSums {
  double compacted_volume;   // m^3
  double vertical_energy;    // J
  unsigned int max_stress;   // bits of the largest stress, clamped at 0 (ordered as unsigned)
  unsigned int pad;
};

// One block per patch of kSoilPatch x kSoilPatch columns and layer (blockIdx.y), one
// thread per node: the patch's clusters (ClusterUsed, as on the CPU) staged as lists
// of indices in shared memory; stress, compaction, and the energy shared among the
// clusters (reduced over the warp before the atomics);
// the sums over the nodes, and where given, each node's stress, compression and energy.
__global__ void StressAndCompaction(DeviceRegion r, const float* depths, const SurfaceLoad* loads, ClusterTree tree,
                                    int total, float ratio, const float* layer_z, float dt, float* stress,
                                    float* compression, float* energy_out, double* share, int* error,
                                    unsigned long long* pairs, NodeSums* sums) {
  __shared__ int list[kList];
  __shared__ int count;
  __shared__ int warp_counts[kThreads / 32];
  __shared__ int sizes[3];
  extern __shared__ int frontier[];  // 3 x tree.cap ints
  const ClusterCell* cells = tree.cells;
  const int k = int(blockIdx.y);
  const SoilRegionView grid = GridOf(r);
  const int patches_x = SoilPatchesX(grid);
  const int px = int(blockIdx.x) % patches_x, py = int(blockIdx.x) / patches_x;
  const int i = px * kSoilPatch + int(threadIdx.x) % kSoilPatch, j = py * kSoilPatch + int(threadIdx.x) / kSoilPatch;
  const bool live = i < r.nx && j < r.ny;
  const size_t column = live ? size_t(j) * size_t(r.nx) + size_t(i) : 0;
  const size_t node = column * size_t(r.layers) + size_t(k);
  const PatchBox box = SoilPatchBox(grid, px, py);
  const float z_choice = layer_z[k];
  const float depth = live ? depths[node] : 1.0f;
  const float cx = AddRn(r.origin_x, MulRn(float(i), r.spacing));  // as the CPU's ColumnX, unfused
  const float cy = AddRn(r.origin_y, MulRn(float(j), r.spacing));
  const SoilConstants s = r.constants[live ? r.soil_class[column] : 0];
  // The clusters this block summed (for the pair count): every thread sees the same
  // chunks, so each counts them in a register (no shared write inside the walk).
  int used_here = 0;
  const float v = live ? ConcentrationFactor(s, r.nodes[node].density) : 3.0f;
  const float vt = TangentialConcentrationFactor(s, v);
  float sigma = 0, positive = 0;
  auto walk = [&](auto consume) {
    if (tree.cap > 0) {
      WalkClusters(tree, box, z_choice, ratio, list, &count, frontier, warp_counts, sizes, error, consume);
    } else if (tree.ranges) {
      const int2* mine = tree.ranges + size_t(blockIdx.x) * size_t(total);
      ForPickedClusters(
          tree.range_count[blockIdx.x],
          [&](int m) {
            const int2 e = mine[m];
            return k >= (e.y & 0xffff) && k < (e.y >> 16) ? e.x : -1;
          },
          list, &count, warp_counts, consume);
    } else {
      ForUsedClusters(cells, total, box, z_choice, ratio, list, &count, warp_counts, consume);
    }
  };
  walk([&](const int* l, int n) {
    used_here += n;
    if (!live) return;
    for (int m = 0; m < n; ++m) {
      const SurfaceLoad& L = loads[l[m]];
      const float p = LoadStress(L, v, vt, cx - L.x, cy - L.y, depth);
      sigma += p;
      positive += fmaxf(p, 0.0f);
    }
  });
  float energy = 0;
  double compacted = 0;
  const float area = r.spacing * r.spacing;
  if (live) {
    if (stress) stress[node] = sigma;
    const NodeStep step = UpdateSoilNode(s, r.layer_thickness[k], area, sigma, dt, &r.nodes[node]);
    energy = step.energy;
    compacted = double(step.compression) * double(area);
    if (compression) compression[node] = step.compression;
    if (energy_out) energy_out[node] = step.energy;
  }
  double energy_sum = energy;
  float peak = live ? fmaxf(sigma, 0.0f) : 0.0f;
  for (int offset = 16; offset > 0; offset >>= 1) {
    compacted += __shfl_down_sync(0xffffffffu, compacted, offset);
    energy_sum += __shfl_down_sync(0xffffffffu, energy_sum, offset);
    peak = fmaxf(peak, __shfl_down_sync(0xffffffffu, peak, offset));
  }
  if ((threadIdx.x & 31) == 0) {
    if (compacted != 0) atomicAdd(&sums->compacted_volume, compacted);
    if (energy_sum != 0) atomicAdd(&sums->vertical_energy, energy_sum);
    if (peak > 0.0f) atomicMax(&sums->max_stress, __float_as_uint(peak));
  }
  const int live_columns = __syncthreads_count(live);
  if (threadIdx.x == 0) atomicAdd(pairs, (unsigned long long)used_here * (unsigned long long)live_columns);
  // The energy's shares: a second pass over the clusters, only in blocks with energy.
  if (!__syncthreads_or(energy > 0.0f)) return;
  const float scale = (energy > 0.0f && positive > 0.0f) ? energy / positive : 0.0f;
  walk([&](const int* l, int n) {
    for (int m = 0; m < n; ++m) {
      const SurfaceLoad& L = loads[l[m]];
      float part = 0;
      if (scale > 0.0f) part = scale * fmaxf(LoadStress(L, v, vt, cx - L.x, cy - L.y, depth), 0.0f);
      for (int offset = 16; offset > 0; offset >>= 1) part += __shfl_down_sync(0xffffffffu, part, offset);
      if ((threadIdx.x & 31) == 0 && part > 0.0f) atomicAdd(&share[l[m]], double(part));
    }
  });
}

// Entries of the patches' cluster ranges (PatchClusterRanges: patches x clusters), or
// 0 where they would take more than 64 MiB (8 MiB for a paper wheel's region; every
// block then tests every cluster, the same set).
size_t RangeEntries(const SoilRegionView& r, size_t clusters) {
  const size_t entries = size_t(SoilPatchesX(r)) * size_t(SoilPatchesY(r)) * clusters;
  if (r.layers > 32767 || entries * sizeof(int2) > (size_t(64) << 20)) return 0;
  return entries;
}

// The ranges' buffers (slots `slot` and `slot + 1` of w) where the scan uses them
// (cap 0) and they fit; else null, and every block tests every cluster (the same set:
// a failed allocation costs time, not the step).
void RangeBuffers(Workspace& w, int slot, const SoilRegionView& r, size_t clusters, int cap, int2** ranges,
                  int** count) {
  *ranges = nullptr;
  *count = nullptr;
  const size_t entries = cap == 0 ? RangeEntries(r, clusters) : 0;
  if (entries == 0) return;
  if (!w.Get(slot, ranges, entries).ok() ||
      !w.Get(slot + 1, count, size_t(SoilPatchesX(r)) * size_t(SoilPatchesY(r))).ok()) {
    *ranges = nullptr;
    *count = nullptr;
  }
}

// The clusters' frontier capacity for the walk (0: scan every cluster), and the
// dynamic shared memory it needs.
int WalkCapacity(const SoilRegionView& r, const ClusterHierarchy& h, float ratio, bool walk) {
  int cap = walk ? FrontierBound(r, h, ratio) : 0;
  if (size_t(cap) * 3 * sizeof(int) > kMaxFrontierBytes) cap = 0;  // falls back to the scan: the same set
  return cap;
}

// The vertical step's kernels for one region on `stream`: the nodes' depths, then
// stress, compaction and energy. stress, compression and energy may be null.
Status LaunchVertical(cudaStream_t stream, const DeviceRegion& dr, float* d_depth, const SurfaceLoad* d_loads,
                      const ClusterTree& tree, int total, float ratio, const float* d_layer_z, float dt,
                      float* d_stress, float* d_compression, float* d_energy, double* d_share, int* d_error,
                      unsigned long long* d_pairs, NodeSums* d_sums) {
  const size_t nodes = size_t(dr.nx) * dr.ny * dr.layers;
  NodeDepths<<<unsigned((nodes + kDepthThreads - 1) / kDepthThreads), kDepthThreads, 0, stream>>>(dr, d_depth);
  const SoilRegionView grid_view = GridOf(dr);
  const unsigned patches = unsigned(SoilPatchesX(grid_view) * SoilPatchesY(grid_view));
  if (tree.cap == 0 && tree.ranges && total > 0) {
    PatchClusterRanges<<<patches, kThreads, 0, stream>>>(grid_view, tree.cells, total, d_layer_z, ratio, tree.ranges,
                                                         tree.range_count);
  }
  const dim3 grid(patches, unsigned(dr.layers));
  const size_t dynamic = size_t(tree.cap) * 3 * sizeof(int);
  if (dynamic > 48 * 1024) {  // beyond the default, on the current device, per launch
    VTIM_CUDA_OK(cudaFuncSetAttribute(StressAndCompaction, cudaFuncAttributeMaxDynamicSharedMemorySize, int(dynamic)),
                 "shared memory attribute");
  }
  StressAndCompaction<<<grid, kThreads, dynamic, stream>>>(dr, d_depth, d_loads, tree, total, ratio, d_layer_z, dt,
                                                           d_stress, d_compression, d_energy, d_share, d_error,
                                                           d_pairs, d_sums);
  VTIM_CUDA_OK(cudaGetLastError(), "kernel launch");
  return Status::Ok();
}

Workspace& ThreadWorkspace() {
  thread_local Workspace w;
  return w;
}

}  // namespace

bool CudaDeviceAvailable(std::string* name) {
  int count = 0;
  if (cudaGetDeviceCount(&count) != cudaSuccess || count == 0) {
    cudaGetLastError();
    return false;
  }
  cudaDeviceProp prop;
  if (cudaGetDeviceProperties(&prop, 0) != cudaSuccess) return false;
  if (name) *name = prop.name;
  return true;
}

Status StepSoilRegionVerticalCuda(const SoilRegionView& r, const std::vector<SurfaceLoad>& loads, float dt,
                                  std::vector<float>* stress, std::vector<double>* per_load_energy,
                                  CudaStepTiming* timing, std::vector<float>* compression, std::vector<float>* energy,
                                  float cluster_ratio, bool walk_cluster_tree, bool cluster_ranges) {
  VTIM_RETURN_IF_ERROR(ValidateLoads(loads, dt));
  const size_t nodes = r.node_count(), columns = r.column_count();
  // The clusters of the superposition (host, the CPU's function), flat.
  const ClusterHierarchy h = BuildClusterHierarchy(loads, cluster_ratio);
  const std::vector<SurfaceLoad>& all = h.loads;
  const std::vector<float> layer_z = LayerMidDepths(r);
  Workspace& w = ThreadWorkspace();
  VTIM_RETURN_IF_ERROR(w.Init());
  cudaStream_t stream = w.stream;
  cudaEvent_t e0 = w.ev[0], e1 = w.ev[1], e2 = w.ev[2], e3 = w.ev[3];
  std::vector<double> shares(all.size(), 0.0);
  Status status = [&]() -> Status {
    SoilNode* d_nodes;
    float* d_thickness;
    uint8_t* d_class;
    SoilConstants* d_constants;
    SurfaceLoad* d_loads;
    ClusterCell* d_cells;
    float* d_layer_z;
    float *d_stress, *d_depth, *d_compression, *d_energy;
    double* d_share;
    VTIM_RETURN_IF_ERROR(w.Get(0, &d_nodes, nodes));
    VTIM_RETURN_IF_ERROR(w.Get(1, &d_thickness, size_t(r.layers)));
    VTIM_RETURN_IF_ERROR(w.Get(2, &d_class, columns));
    VTIM_RETURN_IF_ERROR(w.Get(3, &d_constants, size_t(kUscsCount)));
    VTIM_RETURN_IF_ERROR(w.Get(4, &d_loads, all.size()));
    VTIM_RETURN_IF_ERROR(w.Get(5, &d_cells, all.size()));
    VTIM_RETURN_IF_ERROR(w.Get(6, &d_layer_z, size_t(r.layers)));
    VTIM_RETURN_IF_ERROR(w.Get(7, &d_stress, nodes));
    VTIM_RETURN_IF_ERROR(w.Get(8, &d_depth, nodes));
    VTIM_RETURN_IF_ERROR(w.Get(9, &d_compression, nodes));
    VTIM_RETURN_IF_ERROR(w.Get(10, &d_energy, nodes));
    VTIM_RETURN_IF_ERROR(w.Get(11, &d_share, all.size()));
    int *d_child_first, *d_child_count, *d_error;
    VTIM_RETURN_IF_ERROR(w.Get(12, &d_child_first, all.size()));
    VTIM_RETURN_IF_ERROR(w.Get(13, &d_child_count, all.size()));
    VTIM_RETURN_IF_ERROR(w.Get(14, &d_error, 1));
    unsigned long long* d_pairs;
    VTIM_RETURN_IF_ERROR(w.Get(15, &d_pairs, 1));
    NodeSums* d_sums;
    VTIM_RETURN_IF_ERROR(w.Get(16, &d_sums, 1));
    // The walk's frontier in dynamic shared memory; a bound too large for it falls
    // back to scanning every cluster (the same set, more tests).
    const int cap = WalkCapacity(r, h, cluster_ratio, walk_cluster_tree);
    if (!all.empty()) {
      VTIM_CUDA_OK(cudaMemcpyAsync(d_child_first, h.child_first.data(), all.size() * sizeof(int), cudaMemcpyHostToDevice,
                                   stream), "copy children");
      VTIM_CUDA_OK(cudaMemcpyAsync(d_child_count, h.child_count.data(), all.size() * sizeof(int), cudaMemcpyHostToDevice,
                                   stream), "copy children");
    }
    VTIM_CUDA_OK(cudaMemsetAsync(d_sums, 0, sizeof(NodeSums), stream), "memset");
    VTIM_CUDA_OK(cudaMemsetAsync(d_error, 0, sizeof(int), stream), "memset");
    VTIM_CUDA_OK(cudaMemsetAsync(d_pairs, 0, sizeof(unsigned long long), stream), "memset");
    cudaEventRecord(e0, stream);
    VTIM_CUDA_OK(cudaMemcpyAsync(d_nodes, r.nodes, nodes * sizeof(SoilNode), cudaMemcpyHostToDevice, stream), "copy nodes");
    VTIM_CUDA_OK(cudaMemcpyAsync(d_thickness, r.layer_thickness, size_t(r.layers) * sizeof(float), cudaMemcpyHostToDevice,
                                 stream), "copy layers");
    VTIM_CUDA_OK(cudaMemcpyAsync(d_class, r.soil_class, columns, cudaMemcpyHostToDevice, stream), "copy classes");
    VTIM_CUDA_OK(cudaMemcpyAsync(d_constants, r.constants, size_t(kUscsCount) * sizeof(SoilConstants),
                                 cudaMemcpyHostToDevice, stream), "copy constants");
    if (!all.empty()) {
      VTIM_CUDA_OK(cudaMemcpyAsync(d_loads, all.data(), all.size() * sizeof(SurfaceLoad), cudaMemcpyHostToDevice, stream),
                   "copy loads");
    }
    if (!all.empty()) {
      VTIM_CUDA_OK(cudaMemcpyAsync(d_cells, h.cells.data(), all.size() * sizeof(ClusterCell), cudaMemcpyHostToDevice,
                                   stream), "copy cells");
    }
    VTIM_CUDA_OK(cudaMemcpyAsync(d_layer_z, layer_z.data(), layer_z.size() * sizeof(float), cudaMemcpyHostToDevice,
                                 stream), "copy depths");
    VTIM_CUDA_OK(cudaMemsetAsync(d_share, 0, std::max<size_t>(1, all.size()) * sizeof(double), stream), "memset");
    cudaEventRecord(e1, stream);
    DeviceRegion dr{r.nx, r.ny, r.layers, r.spacing, r.origin_x, r.origin_y, d_thickness, d_nodes, d_class, d_constants};
    int2* d_ranges = nullptr;
    int* d_range_count = nullptr;
    if (cluster_ranges) RangeBuffers(w, 17, r, all.size(), cap, &d_ranges, &d_range_count);
    const ClusterTree tree{d_cells, d_child_first, d_child_count, h.top_first, h.top_count, cap, d_ranges,
                           d_range_count};
    VTIM_RETURN_IF_ERROR(LaunchVertical(stream, dr, d_depth, d_loads, tree, int(all.size()), cluster_ratio, d_layer_z, dt,
                                        d_stress, d_compression, d_energy, d_share, d_error, d_pairs, d_sums));
    cudaEventRecord(e2, stream);
    // The walk's flag before anything comes back: a failed step leaves the region as it was.
    int error = 0;
    unsigned long long summed = 0;
    VTIM_CUDA_OK(cudaMemcpyAsync(&error, d_error, sizeof(int), cudaMemcpyDeviceToHost, stream), "copy flag");
    VTIM_CUDA_OK(cudaMemcpyAsync(&summed, d_pairs, sizeof(summed), cudaMemcpyDeviceToHost, stream), "copy pairs");
    VTIM_CUDA_OK(cudaStreamSynchronize(stream), "synchronize");
    if (error != 0) return Status::Internal("the cluster walk's frontier passed its bound (FrontierBound)");
    stress->resize(nodes);
    if (compression) compression->resize(nodes);
    if (energy) energy->resize(nodes);
    VTIM_CUDA_OK(cudaMemcpyAsync(r.nodes, d_nodes, nodes * sizeof(SoilNode), cudaMemcpyDeviceToHost, stream), "copy back");
    VTIM_CUDA_OK(cudaMemcpyAsync(stress->data(), d_stress, nodes * sizeof(float), cudaMemcpyDeviceToHost, stream),
                 "copy stress");
    if (compression) {
      VTIM_CUDA_OK(cudaMemcpyAsync(compression->data(), d_compression, nodes * sizeof(float), cudaMemcpyDeviceToHost,
                                   stream), "copy compression");
    }
    if (energy) {
      VTIM_CUDA_OK(cudaMemcpyAsync(energy->data(), d_energy, nodes * sizeof(float), cudaMemcpyDeviceToHost, stream),
                   "copy energy");
    }
    if (!all.empty()) {
      VTIM_CUDA_OK(cudaMemcpyAsync(shares.data(), d_share, all.size() * sizeof(double), cudaMemcpyDeviceToHost, stream),
                   "copy shares");
    }
    cudaEventRecord(e3, stream);
    VTIM_CUDA_OK(cudaStreamSynchronize(stream), "synchronize");
    float k_ms = 0, t_ms = 0;
    cudaEventElapsedTime(&k_ms, e1, e2);
    cudaEventElapsedTime(&t_ms, e0, e3);
    if (timing) {
      timing->pairs = int64_t(summed);
      timing->kernel_ms = k_ms;
      timing->total_ms = t_ms;
    }
    return Status::Ok();
  }();
  VTIM_RETURN_IF_ERROR(status);
  // The clusters' shares go to their members by normal force, as on the CPU.
  per_load_energy->assign(loads.size(), 0.0);
  ShareClusterEnergy(h, shares.data(), loads, per_load_energy);
  return Status::Ok();
}


// --- DeviceSoilState ---

namespace {

// What comes back of one region, ahead of its sinkage and shares in pinned memory.
struct RegionHead {
  int error;
  int pad;
  unsigned long long pairs;
  NodeSums sums;
  double bulldozed_volume;
};

constexpr int kContactThreads = 128;

}  // namespace

struct DeviceSoilState::Impl {
  std::vector<SoilNode*> slot_ptr;
  std::vector<size_t> slot_nodes;
  std::vector<int32_t> free_slots;  // released slots, kept allocated for reuse
  cudaStream_t copy_stream = nullptr;
  // Per region of a step: a stream, device buffers, pinned staging.
  struct Work {
    Workspace w;          // stream, events, buffers
    PinnedBuffer in, out;
    RegionTiles tiles{};
    SoilNode* d_nodes = nullptr;
    ClusterHierarchy h;
    size_t columns = 0;
    size_t at_share = 0;  // where the clusters' energy lies in `out`, after the head and sinkage
    size_t at_contacts = 0, at_columns = 0;  // then the contacts' responses, then the columns
  };
  std::vector<std::unique_ptr<Work>> work;
  size_t pending = 0;  // regions stepped and not yet committed
  std::unique_ptr<ThreadPool> pool;  // the regions' cluster trees, a region a task
  ~Impl() {
    work.clear();
    for (SoilNode* p : slot_ptr) cudaFree(p);
    if (copy_stream) cudaStreamDestroy(copy_stream);
  }
};

StatusOr<std::unique_ptr<DeviceSoilState>> DeviceSoilState::Create() {
  if (!CudaDeviceAvailable(nullptr)) return Status::FailedPrecondition("no CUDA device is present");
  std::unique_ptr<DeviceSoilState> s(new DeviceSoilState());
  s->impl_ = std::make_unique<Impl>();
  VTIM_CUDA_OK(cudaStreamCreateWithFlags(&s->impl_->copy_stream, cudaStreamNonBlocking), "cudaStreamCreate");
  return std::move(s);
}

DeviceSoilState::~DeviceSoilState() = default;

StatusOr<int32_t> DeviceSoilState::Allocate(size_t nodes) {
  Impl& m = *impl_;
  for (size_t k = 0; k < m.free_slots.size(); ++k) {
    const int32_t slot = m.free_slots[k];
    if (m.slot_nodes[size_t(slot)] != nodes) continue;
    m.free_slots.erase(m.free_slots.begin() + std::ptrdiff_t(k));
    return slot;
  }
  void* p = nullptr;
  cudaError_t e = cudaMalloc(&p, std::max<size_t>(1, nodes) * sizeof(SoilNode));
  if (e == cudaErrorMemoryAllocation && !m.free_slots.empty()) {
    cudaGetLastError();
    for (int32_t slot : m.free_slots) {  // released slots of other sizes make room
      cudaFree(m.slot_ptr[size_t(slot)]);
      resident_bytes_ -= m.slot_nodes[size_t(slot)] * sizeof(SoilNode);
      m.slot_ptr[size_t(slot)] = nullptr;
      m.slot_nodes[size_t(slot)] = size_t(-1);  // never matches again
    }
    m.free_slots.clear();
    e = cudaMalloc(&p, std::max<size_t>(1, nodes) * sizeof(SoilNode));
  }
  if (e == cudaErrorMemoryAllocation) {
    cudaGetLastError();
    return Status::ResourceExhausted("the device has no room for another soil tile (" +
                                     std::to_string(nodes * sizeof(SoilNode)) + " bytes)");
  }
  VTIM_CUDA_OK(e, "cudaMalloc");
  resident_bytes_ += nodes * sizeof(SoilNode);
  m.slot_ptr.push_back(static_cast<SoilNode*>(p));
  m.slot_nodes.push_back(nodes);
  return int32_t(m.slot_ptr.size() - 1);
}

void DeviceSoilState::Release(int32_t slot) { impl_->free_slots.push_back(slot); }

Status DeviceSoilState::Upload(int32_t slot, const SoilNode* nodes, size_t count) {
  Impl& m = *impl_;
  if (count != m.slot_nodes[size_t(slot)]) return Status::Internal("soil slot size mismatch");
  VTIM_CUDA_OK(cudaMemcpyAsync(m.slot_ptr[size_t(slot)], nodes, count * sizeof(SoilNode), cudaMemcpyHostToDevice,
                               m.copy_stream), "copy a soil tile in");
  VTIM_CUDA_OK(cudaStreamSynchronize(m.copy_stream), "synchronize");
  return Status::Ok();
}

Status DeviceSoilState::Download(int32_t slot, SoilNode* nodes, size_t count) {
  Impl& m = *impl_;
  if (count != m.slot_nodes[size_t(slot)]) return Status::Internal("soil slot size mismatch");
  VTIM_CUDA_OK(cudaMemcpyAsync(nodes, m.slot_ptr[size_t(slot)], count * sizeof(SoilNode), cudaMemcpyDeviceToHost,
                               m.copy_stream), "copy a soil tile out");
  VTIM_CUDA_OK(cudaStreamSynchronize(m.copy_stream), "synchronize");
  return Status::Ok();
}

Status DeviceSoilState::StepRegions(const std::vector<Region>& regions,
                                    const std::vector<std::vector<SurfaceLoad>>& loads, float dt, float cluster_ratio,
                                    bool walk_cluster_tree, std::vector<RegionResult>* out) {
  Impl& m = *impl_;
  m.pending = 0;
  while (m.work.size() < regions.size()) {
    m.work.push_back(std::make_unique<Impl::Work>());
    VTIM_RETURN_IF_ERROR(m.work.back()->w.Init());
  }
  out->assign(regions.size(), RegionResult());
  // The regions' cluster trees on the host, on a pool (a region a task).
  StepTraceSpan trees_span("vertical.trees");
  if (regions.size() > 1) {
    if (!m.pool) m.pool = std::make_unique<ThreadPool>(int(std::min<unsigned>(16, std::thread::hardware_concurrency())));
    m.pool->ParallelFor(regions.size(), [&](size_t r, int) { m.work[r]->h = BuildClusterHierarchy(loads[r], cluster_ratio); });
  } else if (!regions.empty()) {
    m.work[0]->h = BuildClusterHierarchy(loads[0], cluster_ratio);
  }
  trees_span.End();
  // Every region's inputs in one copy, its kernels, and its results back, each on
  // its own stream; one wait for all of them at the end (also when a launch failed:
  // nothing may still run on the buffers when this returns).
  const bool trace = StepTraceOn();  // the kernels' times too, by events on each stream
  StepTraceSpan launch_span("vertical.launch");
  Status launched = [&]() -> Status {
    for (size_t r = 0; r < regions.size(); ++r) {
      const Region& g = regions[r];
      const SoilRegionView& v = g.view;
      Impl::Work& k = *m.work[r];
      Workspace& w = k.w;
      const size_t nodes = v.node_count(), columns = v.column_count();
      k.columns = columns;
      const ClusterHierarchy& h = k.h;
      const size_t contacts = loads[r].size();
      auto align = [](size_t at) { return (at + 15) & ~size_t(15); };
      k.at_share = align(sizeof(RegionHead) + columns * sizeof(float));
      k.at_contacts = align(k.at_share + h.loads.size() * sizeof(double));
      k.at_columns = align(k.at_contacts + contacts * sizeof(LoadResponse));
      const std::vector<float> layer_z = LayerMidDepths(v);
      std::vector<SoilNode*> tile_ptr(g.slots.size());
      for (size_t t = 0; t < g.slots.size(); ++t) tile_ptr[t] = m.slot_ptr[size_t(g.slots[t])];
      Packer pack;
      const size_t at_loads = pack.Add(h.loads.data(), h.loads.size());
      const size_t at_cells = pack.Add(h.cells.data(), h.cells.size());
      const size_t at_first = pack.Add(h.child_first.data(), h.child_first.size());
      const size_t at_count = pack.Add(h.child_count.data(), h.child_count.size());
      const size_t at_z = pack.Add(layer_z.data(), layer_z.size());
      const size_t at_thick = pack.Add(v.layer_thickness, size_t(v.layers));
      const size_t at_class = pack.Add(v.soil_class, columns);
      const size_t at_const = pack.Add(v.constants, size_t(kUscsCount));
      const size_t at_tiles = pack.Add(tile_ptr.data(), tile_ptr.size());
      const size_t at_contact_loads = pack.Add(loads[r].data(), contacts);
      const size_t at_columns = pack.Add(v.columns, columns);  // stepped in place there
      VTIM_RETURN_IF_ERROR(k.in.Reserve(pack.size()));
      pack.CopyTo(static_cast<char*>(k.in.p));
      char* d_in;
      float *d_depth, *d_sinkage;
      double* d_share;
      RegionHead* d_head;
      VTIM_RETURN_IF_ERROR(w.Get(0, &k.d_nodes, nodes));
      VTIM_RETURN_IF_ERROR(w.Get(1, &d_in, pack.size()));
      VTIM_RETURN_IF_ERROR(w.Get(2, &d_depth, nodes));
      VTIM_RETURN_IF_ERROR(w.Get(3, &d_sinkage, columns));
      VTIM_RETURN_IF_ERROR(w.Get(4, &d_share, h.loads.size()));
      VTIM_RETURN_IF_ERROR(w.Get(5, &d_head, 1));
      ContactMove* d_moves;
      LoadResponse* d_contacts;
      VTIM_RETURN_IF_ERROR(w.Get(6, &d_moves, contacts));
      VTIM_RETURN_IF_ERROR(w.Get(7, &d_contacts, contacts));
      VTIM_RETURN_IF_ERROR(k.out.Reserve(k.at_columns + columns * sizeof(SoilColumn)));
      cudaStream_t stream = w.stream;
      if (trace) cudaEventRecord(w.ev[0], stream);
      VTIM_CUDA_OK(cudaMemcpyAsync(d_in, k.in.p, pack.size(), cudaMemcpyHostToDevice, stream), "copy a region's inputs");
      VTIM_CUDA_OK(cudaMemsetAsync(d_head, 0, sizeof(RegionHead), stream), "memset");
      // ContactStep writes the contacts' forces and energy; the rest of each response
      // is zero (the host fills in the vertical energy, sinkage and power).
      VTIM_CUDA_OK(cudaMemsetAsync(d_contacts, 0, std::max<size_t>(1, contacts) * sizeof(LoadResponse), stream),
                   "memset");
      VTIM_CUDA_OK(cudaMemsetAsync(d_share, 0, std::max<size_t>(1, h.loads.size()) * sizeof(double), stream), "memset");
      auto in = [&](size_t at) { return static_cast<void*>(d_in + at); };
      k.tiles = RegionTiles{v.nx, v.ny, v.layers, g.I0, g.J0, g.C, g.tile_x0, g.tile_y0, g.tiles_x,
                            static_cast<SoilNode* const*>(in(at_tiles))};
      const unsigned node_blocks = unsigned((nodes + kDepthThreads - 1) / kDepthThreads);
      GatherRegionNodes<<<node_blocks, kDepthThreads, 0, stream>>>(k.tiles, k.d_nodes);
      if (trace) cudaEventRecord(w.ev[1], stream);
      const DeviceRegion dr{v.nx, v.ny, v.layers, v.spacing, v.origin_x, v.origin_y, static_cast<const float*>(in(at_thick)),
                            k.d_nodes, static_cast<const uint8_t*>(in(at_class)),
                            static_cast<const SoilConstants*>(in(at_const))};
      const int cap = WalkCapacity(v, h, cluster_ratio, walk_cluster_tree);
      int2* d_ranges;
      int* d_range_count;
      RangeBuffers(w, 8, v, h.loads.size(), cap, &d_ranges, &d_range_count);
      const ClusterTree tree{static_cast<const ClusterCell*>(in(at_cells)), static_cast<const int*>(in(at_first)),
                             static_cast<const int*>(in(at_count)), h.top_first, h.top_count, cap, d_ranges,
                             d_range_count};
      VTIM_RETURN_IF_ERROR(LaunchVertical(stream, dr, d_depth, static_cast<const SurfaceLoad*>(in(at_loads)), tree,
                                          int(h.loads.size()), cluster_ratio, static_cast<const float*>(in(at_z)), dt,
                                          nullptr, nullptr, nullptr, d_share, &d_head->error, &d_head->pairs,
                                          &d_head->sums));
      if (trace) cudaEventRecord(w.ev[2], stream);
      RegionSinkage<<<unsigned((columns + kDepthThreads - 1) / kDepthThreads), kDepthThreads, 0, stream>>>(dr, d_sinkage);
      // Shear and bulldozing on the columns, with the sinkage the compaction left.
      SoilRegionView cv = v;
      cv.layer_thickness = dr.layer_thickness;
      cv.nodes = k.d_nodes;  // the top layers' densities, for the mass of bulldozed soil
      cv.columns = static_cast<SoilColumn*>(in(at_columns));
      cv.soil_class = dr.soil_class;
      cv.constants = dr.constants;
      cv.column_sinkage = d_sinkage;
      const SurfaceLoad* d_contact_loads = static_cast<const SurfaceLoad*>(in(at_contact_loads));
      if (contacts > 0) {
        const unsigned blocks = unsigned((contacts + kContactThreads - 1) / kContactThreads);
        ContactKernel<<<blocks, kContactThreads, 0, stream>>>(cv, d_contact_loads, int(contacts), d_moves, d_contacts);
        ApplyContactMoves<<<blocks, kContactThreads, 0, stream>>>(cv, d_moves, int(contacts), &d_head->bulldozed_volume);
      }
      VTIM_CUDA_OK(cudaGetLastError(), "kernel launch");
      if (trace) cudaEventRecord(w.ev[3], stream);
      char* host = static_cast<char*>(k.out.p);
      VTIM_CUDA_OK(cudaMemcpyAsync(host, d_head, sizeof(RegionHead), cudaMemcpyDeviceToHost, stream), "copy results");
      VTIM_CUDA_OK(cudaMemcpyAsync(host + sizeof(RegionHead), d_sinkage, columns * sizeof(float), cudaMemcpyDeviceToHost,
                                   stream), "copy sinkage");
      if (!h.loads.empty()) {
        VTIM_CUDA_OK(cudaMemcpyAsync(host + k.at_share, d_share, h.loads.size() * sizeof(double), cudaMemcpyDeviceToHost,
                                     stream), "copy shares");
      }
      if (contacts > 0) {
        VTIM_CUDA_OK(cudaMemcpyAsync(host + k.at_contacts, d_contacts, contacts * sizeof(LoadResponse),
                                     cudaMemcpyDeviceToHost, stream), "copy contacts");
      }
      VTIM_CUDA_OK(cudaMemcpyAsync(host + k.at_columns, in(at_columns), columns * sizeof(SoilColumn),
                                   cudaMemcpyDeviceToHost, stream), "copy columns");
    }
    return Status::Ok();
  }();
  launch_span.End();
  StepTraceSpan wait_span("vertical.wait");
  Status failed = launched;
  for (size_t r = 0; r < regions.size(); ++r) {
    const cudaError_t e = cudaStreamSynchronize(m.work[r]->w.stream);
    if (e != cudaSuccess && failed.ok()) failed = CudaError(e, "synchronize");
  }
  wait_span.End();
  VTIM_RETURN_IF_ERROR(failed);
  if (trace) {
    for (size_t r = 0; r < regions.size(); ++r) {
      const cudaEvent_t* ev = m.work[r]->w.ev;
      float in_ms = 0, stress_ms = 0, contacts_ms = 0, first_ms = 0;
      cudaEventElapsedTime(&in_ms, ev[0], ev[1]);
      cudaEventElapsedTime(&stress_ms, ev[1], ev[2]);
      cudaEventElapsedTime(&contacts_ms, ev[2], ev[3]);
      AddStepTrace("device.region_in_and_gather", 1e-3 * in_ms);
      AddStepTrace("device.region_stress", 1e-3 * stress_ms);
      AddStepTrace("device.region_contacts", 1e-3 * contacts_ms);
      if (r > 0) cudaEventElapsedTime(&first_ms, m.work[0]->w.ev[0], ev[0]);
      AddStepTrace("device.region_start_after_first", 1e-3 * first_ms);
    }
  }
  StepTraceSpan results_span("vertical.results");
  for (size_t r = 0; r < regions.size(); ++r) {
    Impl::Work& k = *m.work[r];
    const char* host = static_cast<const char*>(k.out.p);
    RegionHead head;
    std::memcpy(&head, host, sizeof head);
    if (head.error != 0) return Status::Internal("the cluster walk's frontier passed its bound (FrontierBound)");
    RegionResult& res = (*out)[r];
    res.sinkage.resize(k.columns);
    std::memcpy(res.sinkage.data(), host + sizeof(RegionHead), k.columns * sizeof(float));
    std::vector<double> shares(k.h.loads.size());
    if (!shares.empty()) std::memcpy(shares.data(), host + k.at_share, shares.size() * sizeof(double));
    res.per_load_energy.assign(loads[r].size(), 0.0);
    ShareClusterEnergy(k.h, shares.data(), loads[r], &res.per_load_energy);
    res.compacted_volume = head.sums.compacted_volume;
    res.vertical_energy = head.sums.vertical_energy;
    unsigned bits = head.sums.max_stress;
    std::memcpy(&res.max_stress, &bits, sizeof bits);
    res.pairs = int64_t(head.pairs);
    res.contacts.resize(loads[r].size());
    if (!res.contacts.empty()) {
      std::memcpy(res.contacts.data(), host + k.at_contacts, res.contacts.size() * sizeof(LoadResponse));
    }
    res.bulldozed_volume = head.bulldozed_volume;
  }
  // Every region succeeded: the stepped columns into the host's region buffers.
  for (size_t r = 0; r < regions.size(); ++r) {
    const Impl::Work& k = *m.work[r];
    std::memcpy(regions[r].view.columns, static_cast<const char*>(k.out.p) + k.at_columns,
                k.columns * sizeof(SoilColumn));
  }
  m.pending = regions.size();
  return Status::Ok();
}

Status DeviceSoilState::Commit() {
  Impl& m = *impl_;
  for (size_t r = 0; r < m.pending; ++r) {
    Impl::Work& k = *m.work[r];
    const size_t nodes = size_t(k.tiles.nx) * k.tiles.ny * k.tiles.layers;
    ScatterRegionNodes<<<unsigned((nodes + kDepthThreads - 1) / kDepthThreads), kDepthThreads, 0, k.w.stream>>>(
        k.tiles, k.d_nodes);
    VTIM_CUDA_OK(cudaGetLastError(), "kernel launch");
  }
  Status failed = Status::Ok();
  for (size_t r = 0; r < m.pending; ++r) {
    const cudaError_t e = cudaStreamSynchronize(m.work[r]->w.stream);
    if (e != cudaSuccess && failed.ok()) failed = CudaError(e, "synchronize");
  }
  m.pending = 0;
  return failed;
}

}  // namespace vtim
