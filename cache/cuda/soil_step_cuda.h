// The vertical part of a soil step on the GPU: the superposed stress of every load on
// every node (the CPU's tree code of clusters, or the exact direct sum) and each node's
// compaction, energy and power, with the energy shared among the loads, from the same
// host/device functions as StepSoilRegion. Host API without CUDA types, so that the
// engine and the tests include it from plain C++.
//
// This device path copies the region in and out around the kernels, through device
// buffers kept per thread; keeping the soil resident on the device is the next step.
// Thread safety: one call at a time per thread; calls on different threads are
// independent (each uses its own stream and buffers).
#pragma once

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

// cluster_ratio: as SoilStepOptions::cluster_ratio (0: the exact direct sum); the
// clusters and their cells are built on the host by the CPU's function, and each
// block chooses its clusters with the same ClusterUsed: by testing every cluster
// (the default, verified on the device), or with walk_cluster_tree by walking the
// tree from the top (the same set with about as many tests as clusters used; written
// after the last device run, so not yet verified there: gpu_test and gpu_soil_bench
// run both).
// Advances the region's nodes by dt under the loads (compaction only: shear and
// bulldozing are per contact and stay on the host). Writes the per-node stress
// (Pa), per-load vertical energy (J), and where given the per-node compression (m)
// and energy (J). REQUIRES ValidateLoads(loads, dt).ok().
Status StepSoilRegionVerticalCuda(const SoilRegionView& region, const std::vector<SurfaceLoad>& loads, float dt,
                                  std::vector<float>* stress, std::vector<double>* per_load_energy,
                                  CudaStepTiming* timing, std::vector<float>* compression = nullptr,
                                  std::vector<float>* energy = nullptr, float cluster_ratio = 0.0f,
                                  bool walk_cluster_tree = false);

}  // namespace vtim
