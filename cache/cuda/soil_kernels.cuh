// The soil step's kernels and their launches, shared by its two drivers: the copy
// mode's StepSoilRegionVerticalCuda (soil_step_cuda.cu: one region copied in and out
// around the kernels) and the resident soil's DeviceSoilState (device_soil_state.cu:
// regions gathered from tiles that live on the device). The kernels are compiled
// once, in soil_kernels.cu; the drivers launch them through the functions here on a
// stream of their own. For CUDA sources only.
#pragma once

#include <cuda_runtime.h>

#include <cstddef>
#include <cstdint>

#include "cuda_support.h"
#include "vtim/base/status.h"
#include "vtim/mechanics/contact_step.h"
#include "vtim/mechanics/soil_step.h"
#include "vtim/mechanics/subsoil_stress.h"

namespace vtim {
namespace soil_kernels {

constexpr int kThreads = kSoilPatch * kSoilPatch;  // stress kernel: one patch of one layer a block ...
constexpr int kDefaultStressSlices = 4;             // ... with this many threads a node
constexpr int kDepthThreads = 256;                 // a thread a node or a column
constexpr int kContactThreads = 128;               // a thread a contact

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
inline __host__ __device__ SoilRegionView GridOf(const DeviceRegion& r) {
  SoilRegionView view;
  view.nx = r.nx;
  view.ny = r.ny;
  view.layers = r.layers;
  view.spacing = r.spacing;
  view.origin_x = r.origin_x;
  view.origin_y = r.origin_y;
  return view;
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

// The sums over a step's nodes (FinishSoilStep's totals), by atomics per warp.
struct NodeSums {
  double compacted_volume;   // m^3
  double vertical_energy;    // J
  unsigned int max_stress;   // bits of the largest stress, clamped at 0 (ordered as unsigned)
  unsigned int pad;
};

// Threads a node of the stress kernel: kDefaultStressSlices, or VTIM_STRESS_SLICES
// (1, 2, 4 or 8) where set (to measure). The stresses differ between them only by
// the order of the float sums.
int StressSlices();
// Overrides it for this process (0: the default or the environment's again). For
// tests and benchmarks (StressSlicesForTests in soil_step_cuda.h).
void SetStressSlices(int slices);

// Entries of the patches' cluster ranges (PatchClusterRanges: patches x clusters), or
// 0 where they would take more than 64 MiB (8 MiB for a paper wheel's region; every
// block then tests every cluster, the same set).
size_t RangeEntries(const SoilRegionView& r, size_t clusters);

// The ranges' buffers (slots `slot` and `slot + 1` of w) where the scan uses them
// (cap 0) and they fit; else null, and every block tests every cluster (the same set:
// a failed allocation costs time, not the step).
void RangeBuffers(Workspace& w, int slot, const SoilRegionView& r, size_t clusters, int cap, int2** ranges,
                  int** count);

// The clusters' frontier capacity for the walk (0: scan every cluster), and the
// dynamic shared memory it needs.
int WalkCapacity(const SoilRegionView& r, const ClusterHierarchy& h, float ratio, bool walk);

// The vertical step's kernels for one region on `stream`: the nodes' depths, then
// stress, compaction and energy. stress, compression and energy may be null;
// block_cycles, where given, gets 3 values a block (VTIM_STRESS_PROFILE: its cycles,
// clusters, and the energy pass's cycles).
Status LaunchVertical(cudaStream_t stream, const DeviceRegion& dr, float* d_depth, const SurfaceLoad* d_loads,
                      const ClusterTree& tree, int total, float ratio, const float* d_layer_z, float dt,
                      float* d_stress, float* d_compression, float* d_energy, double* d_share, int* d_error,
                      unsigned long long* d_pairs, NodeSums* d_sums, long long* d_block_cycles = nullptr);

// A region's nodes from their tiles' slots into `nodes`, and back (the commit).
void LaunchGather(cudaStream_t stream, const RegionTiles& tiles, SoilNode* nodes);
void LaunchScatter(cudaStream_t stream, const RegionTiles& tiles, const SoilNode* nodes);
// Each column's compaction sinkage after the step, as the host sums it.
void LaunchSinkage(cudaStream_t stream, const DeviceRegion& r, float* sinkage);
// Shear and bulldozing, a thread per contact: each one's move from the columns as the
// compaction left them, then the moves into the columns (atomics); the volume moved
// into berms added to *bulldozed.
void LaunchContacts(cudaStream_t stream, const SoilRegionView& r, const SurfaceLoad* loads, int n, ContactMove* moves,
                    LoadResponse* out, double* bulldozed);

}  // namespace soil_kernels
}  // namespace vtim
