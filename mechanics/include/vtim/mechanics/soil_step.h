// One soil step over a region: the superposed subsoil stress of every load on every
// node (direct summation, the exact reference), compaction of every node, Janosi
// shear and bulldozing at every contact, the energy and power of it all, per load
// and in total. Loads may come from several vehicles. The CPU reference of the
// device code: the per-node and per-pair functions are the host/device ones of
// subsoil_stress.h, compaction.h and shear.h.
//
// Thread safety: a step writes the region's nodes and columns; one step per region
// at a time. It runs its node loops on the options' pool, or on `threads` threads
// of its own.
#pragma once

#include <cmath>
#include <cstdint>
#include <utility>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/mechanics/soil_state.h"
#include "vtim/mechanics/stress_batch.h"
#include "vtim/mechanics/subsoil_stress.h"
#include "vtim/tile/uscs.h"

namespace vtim {

class ThreadPool;

// The longest step, s: every dt of the API, the engine and the soil step is in
// (0, kMaxStepDt]. No contact moves a kilometre in one (the load bounds rely on it).
constexpr float kMaxStepDt = 1.0f;
// InvalidArgument naming `field` and the bound unless dt is in (0, kMaxStepDt] s.
Status ValidateDt(double dt, const char* field = "dt");

// A rectangular block of soil columns. Column (i, j) has its centre at local
// (origin_x + i spacing, origin_y + j spacing); its nodes are
// nodes[((j * nx) + i) * layers + k], layer k = 0 at the top.
struct SoilRegionView {
  int32_t nx = 0, ny = 0, layers = 0;
  float spacing = 0;                     // m between column centres; column area spacing^2
  float origin_x = 0, origin_y = 0;      // local coordinates of column (0, 0), m
  const float* layer_thickness = nullptr;  // [layers] initial thickness H0, m
  SoilNode* nodes = nullptr;             // [nx * ny * layers]
  SoilColumn* columns = nullptr;         // [nx * ny]
  const uint8_t* soil_class = nullptr;   // [nx * ny] Uscs codes
  const SoilConstants* constants = nullptr;  // [kUscsCount], indexed by the code
  // Where the nodes are elsewhere (on the device): each column's compaction sinkage
  // (m), which HeightChange then uses; nodes may be null. nullptr: from the nodes.
  const float* column_sinkage = nullptr;    // [nx * ny]

  size_t column_count() const { return size_t(nx) * size_t(ny); }
  size_t node_count() const { return column_count() * size_t(layers); }
};

// What the soil did under one load during the step.
struct LoadResponse {
  float sinkage = 0;            // m, rut depth under the contact after the step (>= 0)
  float vertical_energy = 0;    // J of compaction attributed to this load
  float horizontal_energy = 0;  // J of shear and bulldozing at this contact
  float power = 0;              // W, (vertical + horizontal energy) / dt
  float shear_force = 0;        // N, Janosi shear resistance, tau A (Eq. 13)
  float bulldozing_force = 0;   // N, Eq. 14 with its displacement factor
};

struct StepTotals {
  double vertical_energy = 0;    // J
  double horizontal_energy = 0;  // J
  double power = 0;              // W
  double compacted_volume = 0;   // m^3 the layers lost by compaction this step (< 0 in rebound)
  double bulldozed_volume = 0;   // m^3 moved from ruts into berms this step
  float max_sinkage = 0;         // m, deepest column of the region after the step
  float max_stress = 0;          // Pa, largest node stress of the step
  int64_t stress_pairs = 0;      // load-node pairs summed (near-field splits count once)
};

struct SoilStepOptions {
  // Threads for the node loops; 0 = all hardware threads. Unused where pool is given.
  int threads = 0;
  // The pool that runs the node loops (not owned); nullptr: threads started per step.
  ThreadPool* pool = nullptr;
  // Keep the per-node stress of the step in SoilStepScratch::stress (tests, lab).
  bool keep_stress = false;
  // Superposition. 0: exact direct summation of every load on every node (the
  // reference). r > 0: a tree code over the clusters of BuildLoadLevels (loads merged
  // on grids of cell 2^l times the loads' own side; a cluster is its members' total
  // force at their force-weighted centroid, its area their total area). The nodes of
  // a patch of kSoilPatch x kSoilPatch columns in one layer sum, for every load, the
  // coarsest cluster holding it whose cell is at most r times its distance from the
  // patch, D = sqrt(horizontal distance^2 + z^2), z the layer's initial mid-depth. The
  // stress kernel varies on the scale of D, so the error falls with r;
  // docs/PERFORMANCE.md gives it against the direct sum.
  float cluster_ratio = 0.0f;
};

// Loads merged on grids of growing cell, level 0 being the loads themselves. The
// grids are nested (cells of 2^l times the loads' side, from the local origin).
struct LoadLevel {
  float cell = 0;                        // m
  std::vector<SurfaceLoad> loads;        // the clusters of this level
  std::vector<std::vector<uint32_t>> members;  // indices of the original loads in each
};
std::vector<LoadLevel> BuildLoadLevels(const std::vector<SurfaceLoad>& loads, int max_levels = 8);

// A cluster's grid cell and its parent, for the choice of clusters (host and device).
struct ClusterCell {
  float x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // the cell its members lie in (level 0: the load's point)
  int32_t parent = -1;                   // flat index of the next level's cluster holding it; -1 at the top
  int32_t level = 0;
};

// The builder's working room (cluster_hierarchy.cc), kept with a hierarchy so that
// building it again allocates nothing once the sizes settle.
struct ClusterBuildBuffers {
  std::vector<std::pair<long, long>> cell_keys;  // open addressing: a cell's key, per slot
  std::vector<uint32_t> cell_cluster;            // its cluster, per slot
  std::vector<int32_t> cluster_of;               // per load: its cluster at the level being built
  std::vector<std::vector<int32_t>> parent;      // [level][cluster]: its cluster in the level above
  std::vector<double> sums;                      // per cluster: its loads' sums (8 each)
  std::vector<int32_t> order, start, new_position_up, sorted_parent;  // the reordering by parents
  std::vector<SurfaceLoad> sorted_loads;
  std::vector<std::vector<uint32_t>> sorted_members;
};

// Every level's clusters in flat arrays, level 0 (the loads) first.
// Each level is ordered by its clusters' parents, so that the children of a cluster
// are one run of the level below (child_first, child_count): the device walks the
// tree from the top instead of testing every cluster.
struct ClusterHierarchy {
  std::vector<LoadLevel> levels;
  std::vector<int32_t> level_offset;  // flat index of each level's first cluster
  std::vector<SurfaceLoad> loads;     // [flat]
  std::vector<ClusterCell> cells;     // [flat]
  std::vector<int32_t> child_first;   // [flat] flat index of the first child (level 0: none)
  std::vector<int32_t> child_count;   // [flat]
  int32_t top_first = 0, top_count = 0;  // the top level's clusters
  ClusterBuildBuffers buffers;            // the builder's room, not part of the tree
};
// ratio 0: the loads alone, each used by every node (the direct sum).
ClusterHierarchy BuildClusterHierarchy(const std::vector<SurfaceLoad>& loads, float ratio);
// The same into *h, reusing its room (a loop of steps allocates nothing once the sizes
// settle): the same clusters in the same order, the same sums, whatever h held before.
void BuildClusterHierarchy(const std::vector<SurfaceLoad>& loads, float ratio, ClusterHierarchy* h);
// An upper bound of the clusters of one level that are not far enough for a patch of
// the region (ClusterFar false), over the levels above 0: the device's frontier size.
int32_t FrontierBound(const SoilRegionView& region, const ClusterHierarchy& h, float ratio);

// Columns per side of a patch: the nodes of a patch in one layer share one choice of
// clusters (on the device, one thread block).
constexpr int kSoilPatch = 8;

struct PatchBox {
  float x0 = 0, y0 = 0, x1 = 0, y1 = 0;  // the patch's column centres, local m
};

VTIM_HOSTDEV VTIM_INLINE int32_t SoilPatchesX(const SoilRegionView& r) { return (r.nx + kSoilPatch - 1) / kSoilPatch; }
VTIM_HOSTDEV VTIM_INLINE int32_t SoilPatchesY(const SoilRegionView& r) { return (r.ny + kSoilPatch - 1) / kSoilPatch; }
VTIM_HOSTDEV VTIM_INLINE PatchBox SoilPatchBox(const SoilRegionView& r, int32_t px, int32_t py) {
  const int32_t i1 = (px + 1) * kSoilPatch - 1 < r.nx - 1 ? (px + 1) * kSoilPatch - 1 : r.nx - 1;
  const int32_t j1 = (py + 1) * kSoilPatch - 1 < r.ny - 1 ? (py + 1) * kSoilPatch - 1 : r.ny - 1;
  return PatchBox{AddRn(r.origin_x, MulRn(float(px * kSoilPatch), r.spacing)),
                  AddRn(r.origin_y, MulRn(float(py * kSoilPatch), r.spacing)),
                  AddRn(r.origin_x, MulRn(float(i1), r.spacing)), AddRn(r.origin_y, MulRn(float(j1), r.spacing))};
}

// Whether a cluster's cell is small enough for the patch at depth z: cell size at
// most ratio times its distance. Level 0 (a point) always is.
VTIM_HOSTDEV VTIM_INLINE bool ClusterFar(const ClusterCell& c, const PatchBox& p, float z, float ratio) {
  const float size = c.x1 - c.x0;
  float dx = c.x0 - p.x1 > p.x0 - c.x1 ? c.x0 - p.x1 : p.x0 - c.x1;
  float dy = c.y0 - p.y1 > p.y0 - c.y1 ? c.y0 - p.y1 : p.y0 - c.y1;
  dx = dx > 0.0f ? dx : 0.0f;
  dy = dy > 0.0f ? dy : 0.0f;
  // Rounded one operation at a time, so that both backends choose alike.
  const float d2 = AddRn(AddRn(MulRn(dx, dx), MulRn(dy, dy)), MulRn(z, z));
  return MulRn(size, size) <= MulRn(MulRn(ratio, ratio), d2);
}

// Whether the patch sums cluster i: it is far enough and its parent is not (a cell
// inside a far one is far too, so every load is counted by exactly one cluster).
VTIM_HOSTDEV VTIM_INLINE bool ClusterUsed(const ClusterCell* cells, int32_t i, const PatchBox& p, float z, float ratio) {
  if (!ClusterFar(cells[i], p, z, ratio)) return false;
  return cells[i].parent < 0 || !ClusterFar(cells[cells[i].parent], p, z, ratio);
}

// The clusters a patch sums at depth z, in ascending flat index: every i with
// ClusterUsed(h.cells, i, p, z, ratio), found by walking the tree from the top (a
// cluster is tested only where its parent is not far), not by testing all of them.
// A level's children of an ascending run of parents are ascending (each level is
// ordered by its parents), so each level's clusters come out in order; the levels
// are then joined from level 0 up. `walk` and `walk_used` are buffers kept by the
// caller. Host only.
void UsedClusters(const ClusterHierarchy& h, const PatchBox& p, float z, float ratio,
                  std::vector<std::vector<int32_t>>* walk, std::vector<std::vector<int32_t>>* walk_used,
                  std::vector<int32_t>* used);

// Each layer's initial mid-depth, m (the depth the choice of clusters uses).
std::vector<float> LayerMidDepths(const SoilRegionView& region);

// Adds every cluster's share of node energy (J; shares[flat index]) to its member
// loads, by their normal force (equally where they have none); for the direct sum
// (no members) to the load itself.
void ShareClusterEnergy(const ClusterHierarchy& h, const double* shares, const std::vector<SurfaceLoad>& loads,
                        std::vector<double>* per_load);

// The buffers of ShareClusterEnergyByLoad, kept by its caller.
struct ShareByLoadBuffers {
  std::vector<double> cluster_fz;  // per flat cluster above the subtrees' roots: its members' normal force, N
};

// What ShareClusterEnergy gives, called once for each of `sets` share arrays
// (shares[s], each over the flat clusters) in that order, into per_load: to the bit.
// The subtrees of one level hold disjoint loads; a task takes a subtree and gives
// its loads their clusters' shares set by set, level by level, the order in which
// the cluster-by-cluster loop adds them. The subtrees run side by side on `pool` (or
// `threads` threads; ParallelFor).
void ShareClusterEnergyByLoad(const ClusterHierarchy& h, const double* const* shares, size_t sets,
                              const std::vector<SurfaceLoad>& loads, ThreadPool* pool, int threads,
                              ShareByLoadBuffers* buffers, std::vector<double>* per_load);

// Buffers a step needs, kept by the caller so that a loop of steps allocates nothing.
struct SoilStepScratch {
  std::vector<float> stress;       // per node, Pa
  std::vector<float> compression;  // per node, m
  std::vector<float> energy;       // per node, J
  ClusterHierarchy hierarchy;      // the step's clusters (StepSoilVertical), rebuilt in place each step
  // Set by BuildStepClusters: the hierarchy holds the clusters of these loads, for the
  // next StepSoilVertical of them (which clears it).
  bool clusters_ready = false;
  const SurfaceLoad* clusters_for = nullptr;
  size_t clusters_count = 0;
  // Per thread of the node loops: a patch's columns and node depths, the clusters it
  // sums and their stresses, the clusters' shares of node energy, the pairs summed.
  struct Thread {
    std::vector<size_t> columns;
    std::vector<float> depth;
    std::vector<int32_t> used;
    std::vector<float> part;
    std::vector<double> share;
    StressBatch batch;  // the clusters of the patch's layer, for SumLoadStresses
    // The walk of the cluster tree (UsedClusters): the clusters to test at each level
    // and the ones used there, flat indices.
    std::vector<std::vector<int32_t>> walk, walk_used;
    // A patch's nodes of one layer: position, depth, concentration factor, stress,
    // energy, and the sum of their positive stress parts (part is [cluster][node]).
    std::vector<float> node_x, node_y, node_z, node_v, node_vt, sigma, node_energy;
    std::vector<double> share_sum, share_acc;
    int64_t pairs = 0;
  };
  std::vector<Thread> threads;
  ShareByLoadBuffers share_by_load;  // the energy shares to the loads (ShareClusterEnergyByLoad)
  std::vector<double> load_energy;   // per load, J
  std::vector<const double*> share_sets;
};

// What the vertical stage (stress, compaction, energy of every node) computed, on
// whichever backend ran it: the sums over the region's nodes and each column's
// compaction sinkage after it. The contact and finish stages take these and never
// read the nodes.
struct VerticalResult {
  int64_t pairs = -1;              // load-node pairs the superposition summed (-1: not counted)
  double compacted_volume = 0;     // m^3, sum of compression x column area
  double vertical_energy = 0;      // J, sum of node energy
  float max_stress = 0;            // Pa, largest node stress (>= 0)
  std::vector<float> column_sinkage;  // [columns] compaction sinkage after the stage, m
};

// The sums of VerticalResult from per-node stress, compression and energy (in node
// order, in double), for a backend that returns the nodes' values.
void SumVertical(const SoilRegionView& region, const SoilStepScratch& nodes, VerticalResult* out);
// Each column's compaction sinkage from the region's nodes into out->column_sinkage.
void ColumnSinkages(const SoilRegionView& region, VerticalResult* out);

// Checks the loads (finite, area in [1e-12, 1] m^2, fz >= 0, forces below 1e7 N) and
// dt (ValidateDt); InvalidArgument naming the load and field.
Status ValidateLoads(const std::vector<SurfaceLoad>& loads, float dt);

// Checks the region and the loads (as ValidateLoads) and advances the region by
// dt: the three stages below in order. InvalidArgument, naming the load and field,
// and nothing changed, when an input is bad.
Status StepSoilRegion(const SoilRegionView& region, const std::vector<SurfaceLoad>& loads, float dt,
                      const SoilStepOptions& options, SoilStepScratch* scratch, std::vector<LoadResponse>* per_load,
                      StepTotals* totals);

// The stages of StepSoilRegion, for backends that run some of them elsewhere (the
// GPU). REQUIRES: the loads and the region passed ValidateLoads and CheckRegion.
// 1. StepSoilVertical: stress, compaction and energy of every node (per node into
//    `scratch`), each load's vertical_energy, and the stage's sums and column
//    sinkage into `out`.
// 2. StepSoilContacts: Janosi shear and bulldozing at every contact
//    (contact_step.h: every contact from the columns as the compaction left them,
//    then the moves in load order): the loads' shear_force, bulldozing_force and
//    horizontal_energy, the columns' berms and ruts; returns the volume moved, m^3.
// 3. FinishSoilStep: per-load sinkage and power and the totals, from the vertical
//    stage's result and the volume the contacts moved.
// The contact and finish stages read each column's sinkage from
// region.column_sinkage (set it to the vertical result's) or, where null, from the
// nodes. CheckRegion accepts a region without nodes where it has column_sinkage.
Status CheckRegion(const SoilRegionView& region);
// Optional, before StepSoilVertical: the clusters of `loads` (options.cluster_ratio)
// into scratch->hierarchy, which the next StepSoilVertical of the same loads (the same
// vector, unchanged) then uses instead of building them, so that a backend can build
// several regions' clusters at once, a region a thread.
void BuildStepClusters(const std::vector<SurfaceLoad>& loads, const SoilStepOptions& options, SoilStepScratch* scratch);
void StepSoilVertical(const SoilRegionView& region, const std::vector<SurfaceLoad>& loads, float dt,
                      const SoilStepOptions& options, SoilStepScratch* scratch, std::vector<LoadResponse>* per_load,
                      VerticalResult* out);
double StepSoilContacts(const SoilRegionView& region, const std::vector<SurfaceLoad>& loads,
                        std::vector<LoadResponse>* per_load);
void FinishSoilStep(const SoilRegionView& region, const std::vector<SurfaceLoad>& loads, float dt,
                    const VerticalResult& vertical, double bulldozed_volume, std::vector<LoadResponse>* per_load,
                    StepTotals* totals);

// The depth of each node of column c (m, from the column's present surface down to
// the node's mid-depth), into depth[0..layers).
void NodeDepths(const SoilRegionView& region, size_t column, float* depth);

// Compaction sinkage of a column, sum over layers of H0 - H (Eq. 8), m; the region's
// column_sinkage where it has one.
VTIM_HOSTDEV VTIM_INLINE float CompactionSinkage(const SoilRegionView& r, size_t column) {
  if (r.column_sinkage) return r.column_sinkage[column];
  return ColumnSinkage(r.nodes + column * size_t(r.layers), r.layer_thickness, r.layers);
}

// Change in height of the column's surface: berm - removed - compaction sinkage, m.
VTIM_HOSTDEV VTIM_INLINE float HeightChange(const SoilRegionView& r, size_t column) {
  const SoilColumn& c = r.columns[column];
  return c.berm - c.removed - CompactionSinkage(r, column);
}

// The column whose cell holds local (x, y) (the nearest centre), or -1 outside the
// region.
VTIM_HOSTDEV VTIM_INLINE int32_t ColumnAt(const SoilRegionView& r, float x, float y) {
  const float i = roundf((x - r.origin_x) / r.spacing), j = roundf((y - r.origin_y) / r.spacing);
  if (!(i >= 0.0f && j >= 0.0f && i < float(r.nx) && j < float(r.ny))) return -1;
  return int32_t(j) * r.nx + int32_t(i);
}

}  // namespace vtim
