// One soil step over a region: the superposed subsoil stress of every load on every
// node (direct summation, the exact reference), compaction of every node, Janosi
// shear and bulldozing at every contact, the energy and power of it all, per load
// and in total. Loads may come from several vehicles. The CPU reference of the
// device code: the per-node and per-pair functions are the host/device ones of
// subsoil_stress.h, compaction.h and shear.h.
//
// Thread safety: a step writes the region's nodes and columns; one step per region
// at a time. It runs its node loops on `threads` threads of its own.
#pragma once

#include <cstdint>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/mechanics/soil_state.h"
#include "vtim/mechanics/subsoil_stress.h"
#include "vtim/tile/uscs.h"

namespace vtim {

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
  // Threads for the node loops; 0 = all hardware threads.
  int threads = 0;
  // Keep the per-node stress of the step in SoilStepScratch::stress (tests, lab).
  bool keep_stress = false;
  // Superposition. 0: exact direct summation of every load on every node (the
  // reference). r > 0: loads clustered by depth: a node of a layer whose initial
  // mid-depth is z sums the loads merged on the coarsest grid whose cell is at most r z (cells of 2^l times the
  // loads' own side; each cluster is its members' total force at their force-weighted
  // centroid, its area their total area). The stress kernel varies on the scale of z,
  // so the error falls with r; docs/PERFORMANCE.md gives it against the direct sum.
  float cluster_ratio = 0.0f;
};

// Loads merged on grids of growing cell, level 0 being the loads themselves.
struct LoadLevel {
  float cell = 0;                        // m
  std::vector<SurfaceLoad> loads;        // the clusters of this level
  std::vector<std::vector<uint32_t>> members;  // indices of the original loads in each
};
std::vector<LoadLevel> BuildLoadLevels(const std::vector<SurfaceLoad>& loads, int max_levels = 8);
// The level each layer of the region sums: the coarsest whose cell is at most ratio
// times the layer's initial mid-depth (the same for every column, so that a device
// block of one layer reads one load set).
std::vector<int32_t> LayerLevels(const SoilRegionView& region, const std::vector<LoadLevel>& levels, float ratio);
// Adds a cluster's share of node energy (J) to its member loads, by their normal
// force (equally where they have none); for the direct sum (no members) to the load.
void ShareClusterEnergy(const LoadLevel& level, size_t cluster, double energy, const std::vector<SurfaceLoad>& loads,
                        std::vector<double>* per_load);

// Buffers a step needs, kept by the caller so that a loop of steps allocates nothing.
struct SoilStepScratch {
  std::vector<float> stress;       // per node, Pa
  std::vector<float> compression;  // per node, m
  std::vector<float> energy;       // per node, J
  int64_t pairs = -1;              // load-node pairs the superposition summed (-1: not counted)
};

// Checks the loads (finite, area in (0, 1] m^2, fz >= 0, forces below 1e7 N) and
// dt in (0, 10] s; InvalidArgument naming the load and field.
Status ValidateLoads(const std::vector<SurfaceLoad>& loads, float dt);

// Checks the region and the loads (finite, positive area, non-negative normal
// force, dt in (0, 10] s) and advances the region by dt. InvalidArgument, naming the
// load and field, and nothing changed, when an input is bad.
Status StepSoilRegion(const SoilRegionView& region, const std::vector<SurfaceLoad>& loads, float dt,
                      const SoilStepOptions& options, SoilStepScratch* scratch, std::vector<LoadResponse>* per_load,
                      StepTotals* totals);

// The two halves of StepSoilRegion, for backends that do the first elsewhere (the
// GPU). REQUIRES: the loads and the region passed ValidateLoads and CheckRegion.
// StepSoilVertical: stress, compaction and energy of every node into `scratch`
// (stress, compression, energy per node) and each load's vertical_energy.
// FinishSoilStep: shear and bulldozing per contact, per-load sinkage and power, and
// the totals, from `scratch` and `per_load` as StepSoilVertical leaves them.
Status CheckRegion(const SoilRegionView& region);
void StepSoilVertical(const SoilRegionView& region, const std::vector<SurfaceLoad>& loads, float dt,
                      const SoilStepOptions& options, SoilStepScratch* scratch, std::vector<LoadResponse>* per_load);
void FinishSoilStep(const SoilRegionView& region, const std::vector<SurfaceLoad>& loads, float dt,
                    const SoilStepOptions& options, SoilStepScratch* scratch, std::vector<LoadResponse>* per_load,
                    StepTotals* totals);

// The depth of each node of column c (m, from the column's present surface down to
// the node's mid-depth), into depth[0..layers).
void NodeDepths(const SoilRegionView& region, size_t column, float* depth);

// Compaction sinkage of a column, sum over layers of H0 - H (Eq. 8), m.
float CompactionSinkage(const SoilRegionView& region, size_t column);

// Change in height of the column's surface: berm - removed - compaction sinkage, m.
float HeightChange(const SoilRegionView& region, size_t column);

}  // namespace vtim
