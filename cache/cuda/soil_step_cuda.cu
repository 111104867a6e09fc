#include "soil_step_cuda.h"

#include <cuda_runtime.h>

#include <algorithm>
#include <cstring>

#include "cuda_support.h"
#include "soil_kernels.cuh"

namespace vtim {
namespace {

using namespace soil_kernels;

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

void StressSlicesForTests(int slices) { soil_kernels::SetStressSlices(slices); }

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


}  // namespace vtim
