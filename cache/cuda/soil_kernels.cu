#include "soil_kernels.cuh"

#include <atomic>
#include <cstdlib>

#include "vtim/mechanics/compaction.h"

namespace vtim {
namespace soil_kernels {
namespace {

constexpr int kNearCache = 16;  // near pairs a node keeps for its energy pass
constexpr size_t kMaxFrontierBytes = 96 * 1024;  // dynamic shared memory of the walk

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
template <int BT, typename Pick, typename Consume>
__device__ void ForPickedClusters(int total, Pick pick, int* list, int* count, int* warp_counts, Consume consume) {
  const int lane = int(threadIdx.x) & 31, warp = int(threadIdx.x) >> 5;
  if (threadIdx.x == 0) *count = 0;
  __syncthreads();
  for (int base = 0; base < total; base += BT) {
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
      for (int w = 0; w < BT / 32; ++w) *count += warp_counts[w];
    }
    __syncthreads();
    const int n = *count;
    if (n > kList - BT || (base + BT >= total && n > 0)) {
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
template <int BT, typename Consume>
__device__ void ForUsedClusters(const ClusterCell* cells, int total, const PatchBox& box, float z, float ratio,
                                int* list, int* count, int* warp_counts, Consume consume) {
  ForPickedClusters<BT>(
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

// Appends the threads' flagged values to out[*size] in thread order (deterministic).
// Past `capacity` nothing is written and *error is set.
template <int BT>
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
    for (int w = 0; w < BT / 32; ++w) *size += warp_counts[w];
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
template <int BT, typename Consume>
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
      const int per = (f + BT - 1) / BT, first = int(threadIdx.x) * per;
      const int last = min(f, first + per);
      int sum = 0;
      for (int k = first; k < last; ++k) sum += t.child_count[frontier[k]];
      __shared__ int partial[BT];
      partial[threadIdx.x] = sum;
      __syncthreads();
      if (threadIdx.x == 0) {
        int run = 0;
        for (int k = 0; k < BT; ++k) {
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
    for (int base = 0; base < total; base += BT) {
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
      AppendInOrder<BT>(far, c, list, count, kList, warp_counts, error);
      // The next frontier; its bound holds by construction (FrontierBound), an
      // overflow is reported rather than written past the end.
      AppendInOrder<BT>(c >= 0 && !far, c, next, &sizes[1], t.cap, warp_counts, error);
      const int n = *count;
      if (n > kList - BT) {
        consume(list, n);
        __syncthreads();
        if (threadIdx.x == 0) *count = 0;
        __syncthreads();
      }
    }
    // The next round walks the children of the clusters that were not far enough.
    const int nf = sizes[1];
    for (int k = int(threadIdx.x); k < nf; k += BT) frontier[k] = next[k];
    __syncthreads();
    if (threadIdx.x == 0) sizes[0] = nf;
    __syncthreads();
    if (nf == 0) break;
  }
  const int n = *count;
  if (n > 0) consume(list, n);
  __syncthreads();
}

// One block per patch of kSoilPatch x kSoilPatch columns and layer (blockIdx.y), and
// S threads per node (S "slices"): the patch's clusters (ClusterUsed, as on the CPU)
// staged as lists of indices in shared memory, the p-th cluster of the patch's list
// summed by slice p % S (whatever the chunks: the same split in every mode); the
// slices' partial stresses added in slice order, then the node's compaction, and the
// energy shared among the clusters (reduced over the warp before the atomics); the
// sums over the nodes, and where given, each node's stress, compression and energy.
// A node under a tire sums some 200 clusters in the top layer, six of them near
// pairs of 48 rays each: S > 1 spreads that over more threads, so that the blocks
// under the tires, which set the kernel's length, end sooner.
template <int S>
__global__ void __launch_bounds__(kThreads * S)
    StressAndCompaction(DeviceRegion r, const float* depths, const SurfaceLoad* loads, ClusterTree tree, int total,
                        float ratio, const float* layer_z, float dt, float* stress, float* compression,
                        float* energy_out, double* share, int* error, unsigned long long* pairs, NodeSums* sums,
                        long long* block_cycles) {
  constexpr int BT = kThreads * S;
  const long long started = clock64();
  __shared__ int list[kList];
  __shared__ int count;
  __shared__ int warp_counts[BT / 32];
  __shared__ int sizes[3];
  __shared__ float partial_sigma[S > 1 ? BT : 1], partial_positive[S > 1 ? BT : 1];
  __shared__ float node_scale[S > 1 ? kThreads : 1];
  extern __shared__ int frontier[];  // 3 x tree.cap ints
  const ClusterCell* cells = tree.cells;
  const int k = int(blockIdx.y);
  const SoilRegionView grid = GridOf(r);
  const int patches_x = SoilPatchesX(grid);
  const int px = int(blockIdx.x) % patches_x, py = int(blockIdx.x) / patches_x;
  const int at = int(threadIdx.x) % kThreads;  // the node in the patch
  const int slice = int(threadIdx.x) / kThreads;  // uniform over a warp (kThreads is 64)
  const int i = px * kSoilPatch + at % kSoilPatch, j = py * kSoilPatch + at / kSoilPatch;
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
      WalkClusters<BT>(tree, box, z_choice, ratio, list, &count, frontier, warp_counts, sizes, error, consume);
    } else if (tree.ranges) {
      const int2* mine = tree.ranges + size_t(blockIdx.x) * size_t(total);
      ForPickedClusters<BT>(
          tree.range_count[blockIdx.x],
          [&](int m) {
            const int2 e = mine[m];
            return k >= (e.y & 0xffff) && k < (e.y >> 16) ? e.x : -1;
          },
          list, &count, warp_counts, consume);
    } else {
      ForUsedClusters<BT>(cells, total, box, z_choice, ratio, list, &count, warp_counts, consume);
    }
  };
  // This slice's first entry of a chunk that follows `seen` entries of the list.
  auto first_of = [&](int seen) { return S == 1 ? 0 : (slice - seen % S + S) % S; };
  // The first near pairs' stresses, for the energy pass (a near pair integrates the
  // square over 48 rays: the top layer's nodes spend most of their time there). Both
  // passes walk the same clusters in the same order, so the k-th near pair of the
  // second is the k-th of the first.
  float near_stress[kNearCache];
  int near_count = 0;
  int seen = 0;
  walk([&](const int* l, int n) {
    const int from = first_of(seen);
    seen += n;
    used_here += n;
    if (!live) return;
    for (int m = from; m < n; m += S) {
      const SurfaceLoad& L = loads[l[m]];
      const float p = LoadStress(L, v, vt, cx - L.x, cy - L.y, depth);
      if (near_count < kNearCache && NearFieldPair(L.area, cx - L.x, cy - L.y, depth)) near_stress[near_count++] = p;
      sigma += p;
      positive += fmaxf(p, 0.0f);
    }
  });
  if constexpr (S > 1) {
    partial_sigma[threadIdx.x] = sigma;
    partial_positive[threadIdx.x] = positive;
    __syncthreads();
    if (slice == 0) {
      for (int q = 1; q < S; ++q) {
        sigma += partial_sigma[q * kThreads + at];
        positive += partial_positive[q * kThreads + at];
      }
    }
  }
  float energy = 0;
  double compacted = 0;
  const float area = r.spacing * r.spacing;
  const bool owner = live && slice == 0;  // the thread that steps the node
  if (owner) {
    if (stress) stress[node] = sigma;
    const NodeStep step = UpdateSoilNode(s, r.layer_thickness[k], area, sigma, dt, &r.nodes[node]);
    energy = step.energy;
    compacted = double(step.compression) * double(area);
    if (compression) compression[node] = step.compression;
    if (energy_out) energy_out[node] = step.energy;
  }
  double energy_sum = energy;
  float peak = owner ? fmaxf(sigma, 0.0f) : 0.0f;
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
  const int live_columns = __syncthreads_count(owner);
  if (threadIdx.x == 0) atomicAdd(pairs, (unsigned long long)used_here * (unsigned long long)live_columns);
  // Where profiled: each block's cycles and clusters (VTIM_STRESS_PROFILE).
  const size_t block = size_t(blockIdx.y) * gridDim.x + blockIdx.x;
  if (block_cycles && threadIdx.x == 0) {
    block_cycles[3 * block] = clock64() - started;
    block_cycles[3 * block + 1] = used_here;
    block_cycles[3 * block + 2] = 0;
  }
  // The energy's shares: a second pass over the clusters, only in blocks with energy.
  if (!__syncthreads_or(energy > 0.0f)) return;
  float scale = (energy > 0.0f && positive > 0.0f) ? energy / positive : 0.0f;
  if constexpr (S > 1) {
    if (slice == 0) node_scale[at] = scale;
    __syncthreads();
    scale = node_scale[at];
  }
  int near_seen = 0;
  seen = 0;
  walk([&](const int* l, int n) {
    const int from = first_of(seen);
    seen += n;
    for (int m = from; m < n; m += S) {
      const SurfaceLoad& L = loads[l[m]];
      float part = 0;
      if (scale > 0.0f) {
        const float dx = cx - L.x, dy = cy - L.y;
        const bool cached = near_seen < near_count && NearFieldPair(L.area, dx, dy, depth);
        part = scale * fmaxf(cached ? near_stress[near_seen++] : LoadStress(L, v, vt, dx, dy, depth), 0.0f);
      }
      for (int offset = 16; offset > 0; offset >>= 1) part += __shfl_down_sync(0xffffffffu, part, offset);
      if ((threadIdx.x & 31) == 0 && part > 0.0f) atomicAdd(&share[l[m]], double(part));
    }
  });
  if (block_cycles && threadIdx.x == 0) block_cycles[3 * block + 2] = clock64() - started - block_cycles[3 * block];
}

}  // namespace

namespace {
std::atomic<int> slices_set{0};  // SetStressSlices's, where set
}  // namespace

int StressSlices() {
  static const int from_env = [] {
    const char* e = std::getenv("VTIM_STRESS_SLICES");
    const int n = e ? std::atoi(e) : kDefaultStressSlices;
    return n == 1 || n == 2 || n == 4 || n == 8 ? n : kDefaultStressSlices;
  }();
  const int set = slices_set.load();
  return set > 0 ? set : from_env;
}

void SetStressSlices(int slices) {
  slices_set.store(slices == 1 || slices == 2 || slices == 4 || slices == 8 ? slices : 0);
}

size_t RangeEntries(const SoilRegionView& r, size_t clusters) {
  const size_t entries = size_t(SoilPatchesX(r)) * size_t(SoilPatchesY(r)) * clusters;
  if (r.layers > 32767 || entries * sizeof(int2) > (size_t(64) << 20)) return 0;
  return entries;
}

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

int WalkCapacity(const SoilRegionView& r, const ClusterHierarchy& h, float ratio, bool walk) {
  int cap = walk ? FrontierBound(r, h, ratio) : 0;
  if (size_t(cap) * 3 * sizeof(int) > kMaxFrontierBytes) cap = 0;  // falls back to the scan: the same set
  return cap;
}

Status LaunchVertical(cudaStream_t stream, const DeviceRegion& dr, float* d_depth, const SurfaceLoad* d_loads,
                      const ClusterTree& tree, int total, float ratio, const float* d_layer_z, float dt,
                      float* d_stress, float* d_compression, float* d_energy, double* d_share, int* d_error,
                      unsigned long long* d_pairs, NodeSums* d_sums, long long* d_block_cycles) {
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
  auto launch = [&](auto kernel, int slices) -> Status {
    if (dynamic > 48 * 1024) {  // beyond the default, on the current device, per launch
      VTIM_CUDA_OK(cudaFuncSetAttribute(kernel, cudaFuncAttributeMaxDynamicSharedMemorySize, int(dynamic)),
                   "shared memory attribute");
    }
    kernel<<<grid, unsigned(kThreads * slices), dynamic, stream>>>(dr, d_depth, d_loads, tree, total, ratio, d_layer_z,
                                                                  dt, d_stress, d_compression, d_energy, d_share,
                                                                  d_error, d_pairs, d_sums, d_block_cycles);
    return Status::Ok();
  };
  switch (StressSlices()) {
    case 1: VTIM_RETURN_IF_ERROR(launch(StressAndCompaction<1>, 1)); break;
    case 2: VTIM_RETURN_IF_ERROR(launch(StressAndCompaction<2>, 2)); break;
    case 8: VTIM_RETURN_IF_ERROR(launch(StressAndCompaction<8>, 8)); break;
    default: VTIM_RETURN_IF_ERROR(launch(StressAndCompaction<4>, 4)); break;
  }
  VTIM_CUDA_OK(cudaGetLastError(), "kernel launch");
  return Status::Ok();
}

void LaunchGather(cudaStream_t stream, const RegionTiles& t, SoilNode* nodes) {
  const size_t n = size_t(t.nx) * t.ny * t.layers;
  GatherRegionNodes<<<unsigned((n + kDepthThreads - 1) / kDepthThreads), kDepthThreads, 0, stream>>>(t, nodes);
}

void LaunchScatter(cudaStream_t stream, const RegionTiles& t, const SoilNode* nodes) {
  const size_t n = size_t(t.nx) * t.ny * t.layers;
  ScatterRegionNodes<<<unsigned((n + kDepthThreads - 1) / kDepthThreads), kDepthThreads, 0, stream>>>(t, nodes);
}

void LaunchSinkage(cudaStream_t stream, const DeviceRegion& r, float* sinkage) {
  const size_t columns = size_t(r.nx) * r.ny;
  RegionSinkage<<<unsigned((columns + kDepthThreads - 1) / kDepthThreads), kDepthThreads, 0, stream>>>(r, sinkage);
}

void LaunchContacts(cudaStream_t stream, const SoilRegionView& r, const SurfaceLoad* loads, int n, ContactMove* moves,
                    LoadResponse* out, double* bulldozed) {
  if (n <= 0) return;
  const unsigned blocks = unsigned((n + kContactThreads - 1) / kContactThreads);
  ContactKernel<<<blocks, kContactThreads, 0, stream>>>(r, loads, n, moves, out);
  ApplyContactMoves<<<blocks, kContactThreads, 0, stream>>>(r, moves, n, bulldozed);
}

}  // namespace soil_kernels
}  // namespace vtim
