// A soil step on the GPU: the superposed stress of every load on every node (the CPU's
// tree code of clusters, or the exact direct sum) and each node's compaction, energy
// and power, with the energy shared among the loads; in the engine's resident step
// also each contact's shear and bulldozing; from the same host/device functions as
// StepSoilRegion. Host API without CUDA types, so that the
// engine and the tests include it from plain C++.
//
// StepSoilRegionVerticalCuda copies a region in and out around the kernels (tests
// and benchmarks); DeviceSoilState keeps the nodes of the engine's soil tiles on the
// device and steps regions gathered from them there.
// Thread safety: StepSoilRegionVerticalCuda: one call at a time per thread; calls on
// different threads are independent (each uses its own stream and buffers).
// DeviceSoilState: one call at a time (the engine's step and soil locks), except that
// Download (ReadRegion's fetch, under the soil lock) may run while StepRegions runs
// (without it): both only read the slots, which change only at Commit (under the
// soil lock), and Download uses a stream of its own.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/mechanics/soil_step.h"

namespace vtim {

// True where a CUDA device can be used; its name into *name.
bool CudaDeviceAvailable(std::string* name);

struct CudaStepTiming {
  double kernel_ms = 0;    // the stress-and-compaction kernel alone (CUDA events)
  double total_ms = 0;     // with the copies in and out
  int64_t pairs = 0;       // load-node pairs summed (as SoilStepScratch::pairs)
};

// The stress kernel's threads a node (1, 2, 4 or 8; 0: the default, 4, or
// VTIM_STRESS_SLICES) for this process, from the next launch on. Only the order of the
// float sums depends on it. For tests and benchmarks.
void StressSlicesForTests(int slices);

// cluster_ratio: as SoilStepOptions::cluster_ratio (0: the exact direct sum); the
// clusters and their cells are built on the host by the CPU's function, and each
// block chooses its clusters with the same ClusterUsed: by testing every cluster
// (the default, verified on the device), or with walk_cluster_tree by walking the
// tree from the top (the same set with about as many tests as clusters used; written
// after the last device run, so not yet verified there: gpu_test and gpu_soil_bench
// run both).
// Without the walk, a first kernel finds for each patch the clusters its nodes use
// in some layer and the layers in which (ClusterFar only grows with depth), so that
// each block of the stress kernel tests those few; cluster_ranges false: every block
// tests every cluster (the benchmark's comparison). The same set either way.
// Advances the region's nodes by dt under the loads (compaction only: on this path,
// for tests and the engine's copy mode, shear and bulldozing stay on the host). Writes the per-node stress
// (Pa), per-load vertical energy (J), and where given the per-node compression (m)
// and energy (J). REQUIRES ValidateLoads(loads, dt).ok().
Status StepSoilRegionVerticalCuda(const SoilRegionView& region, const std::vector<SurfaceLoad>& loads, float dt,
                                  std::vector<float>* stress, std::vector<double>* per_load_energy,
                                  CudaStepTiming* timing, std::vector<float>* compression = nullptr,
                                  std::vector<float>* energy = nullptr, float cluster_ratio = 0.0f,
                                  bool walk_cluster_tree = false, bool cluster_ranges = true);

// The nodes of soil tiles resident on the device, and the step of regions gathered
// from them (compaction, then shear and bulldozing). A tile's nodes live in a slot (one allocation of its node
// count, reused for tiles of the same size); a step gathers each region's nodes from
// its tiles' slots into a buffer of the region's own, steps every region (one stream
// each, no host round trip between kernels), and brings back only what the host
// needs: each column's compaction sinkage and state, the loads' energy and contact
// forces, and the sums over the nodes. Commit then scatters the stepped regions into the slots: a step that fails
// before it leaves every slot as it was.
class DeviceSoilState {
 public:
  static StatusOr<std::unique_ptr<DeviceSoilState>> Create();
  ~DeviceSoilState();
  DeviceSoilState(const DeviceSoilState&) = delete;
  DeviceSoilState& operator=(const DeviceSoilState&) = delete;

  // A slot for `nodes` nodes (ResourceExhausted when the device has no room).
  StatusOr<int32_t> Allocate(size_t nodes);
  void Release(int32_t slot);
  Status Upload(int32_t slot, const SoilNode* nodes, size_t count);
  Status Download(int32_t slot, SoilNode* nodes, size_t count);
  size_t resident_bytes() const { return resident_bytes_; }

  // A region of one step, columns [I0, I0 + view.nx) x [J0, J0 + view.ny) of the
  // terrain, over the tiles of C x C columns from (tile_x0, tile_y0), tiles_x wide:
  // slots[row * tiles_x + col] holds tile (tile_x0 + col, tile_y0 + row). The view's
  // columns, classes, constants and layers are the host's; its nodes are not used.
  struct Region {
    SoilRegionView view;
    int32_t I0 = 0, J0 = 0, C = 1;
    int32_t tile_x0 = 0, tile_y0 = 0, tiles_x = 0, tiles_y = 0;
    std::vector<int32_t> slots;
  };
  struct RegionResult {
    std::vector<float> sinkage;           // per column of the region after the step, m
    std::vector<double> per_load_energy;  // J, by the region's loads
    double compacted_volume = 0;          // m^3
    double vertical_energy = 0;           // J
    float max_stress = 0;                 // Pa (>= 0)
    int64_t pairs = 0;
    // The contacts' shear and bulldozing (contact_step.h), by the region's loads:
    // shear_force, bulldozing_force and horizontal_energy; and the volume moved.
    std::vector<LoadResponse> contacts;
    double bulldozed_volume = 0;  // m^3
  };
  // Steps every region by dt under its loads (REQUIRES: ValidateLoads ok), on
  // buffers of its own: the compaction of its nodes, then the shear and bulldozing of
  // its contacts on its columns, which come back into view.columns (the host's
  // copies) when every region succeeded. The slots are unchanged until Commit.
  Status StepRegions(const std::vector<Region>& regions, const std::vector<std::vector<SurfaceLoad>>& loads, float dt,
                     float cluster_ratio, bool walk_cluster_tree, std::vector<RegionResult>* out);
  // Writes the regions of the last StepRegions into their slots.
  Status Commit();

 private:
  DeviceSoilState() = default;
  struct Impl;
  std::unique_ptr<Impl> impl_;
  size_t resident_bytes_ = 0;
};

}  // namespace vtim
