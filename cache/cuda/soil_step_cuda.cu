#include "soil_step_cuda.h"

#include <cuda_runtime.h>

#include <cmath>

#include "vtim/mechanics/compaction.h"
#include "vtim/mechanics/subsoil_stress.h"

namespace vtim {
namespace {

constexpr int kThreads = 256;  // per block; also the loads staged in shared memory at a time

struct DeviceRegion {
  int32_t nx, ny, layers;
  float spacing, origin_x, origin_y;
  const float* layer_thickness;
  SoilNode* nodes;
  const uint8_t* soil_class;
  const SoilConstants* constants;
};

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

// One thread per node, a block's nodes in one layer (blockIdx.y) so that they sum one
// load set (the layer's cluster level; all loads for the direct sum), staged through
// shared memory: stress, compaction, and the energy shared among the set's loads
// (reduced over the warp before the atomics).
__global__ void StressAndCompaction(DeviceRegion r, const float* depths, const SurfaceLoad* all_loads,
                                    const int* layer_offset, const int* layer_count, float dt, float* stress,
                                    float* compression, float* energy_out, double* share) {
  __shared__ SurfaceLoad tile[kThreads];
  const int k = int(blockIdx.y);
  const size_t column = size_t(blockIdx.x) * blockDim.x + threadIdx.x;
  const bool live = column < size_t(r.nx) * r.ny;
  const size_t node = column * size_t(r.layers) + size_t(k);
  const SurfaceLoad* loads = all_loads + layer_offset[k];
  const int n_loads = layer_count[k];
  double* shares = share + layer_offset[k];
  const float depth = live ? depths[node] : 1.0f;
  const float cx = r.origin_x + float(column % size_t(r.nx)) * r.spacing;
  const float cy = r.origin_y + float(column / size_t(r.nx)) * r.spacing;
  const SoilConstants s = r.constants[live ? r.soil_class[column] : 0];
  const float v = live ? ConcentrationFactor(s, r.nodes[node].density) : 3.0f;
  float sigma = 0, positive = 0;
  for (int base = 0; base < n_loads; base += kThreads) {
    __syncthreads();
    if (base + int(threadIdx.x) < n_loads) tile[threadIdx.x] = loads[base + threadIdx.x];
    __syncthreads();
    const int count = min(kThreads, n_loads - base);
    if (live) {
      for (int i = 0; i < count; ++i) {
        const float p = LoadStress(tile[i], v, cx - tile[i].x, cy - tile[i].y, depth);
        sigma += p;
        positive += fmaxf(p, 0.0f);
      }
    }
  }
  float energy = 0;
  if (live) {
    stress[node] = sigma;
    const float area = r.spacing * r.spacing;
    const NodeStep step = UpdateSoilNode(s, r.layer_thickness[k], area, sigma, dt, &r.nodes[node]);
    energy = step.energy;
    compression[node] = step.compression;
    energy_out[node] = step.energy;
  }
  // The energy's shares: a second pass over the loads, only in warps with energy.
  const unsigned lanes = __ballot_sync(0xffffffffu, energy > 0.0f);
  if (lanes == 0) return;
  const float scale = (energy > 0.0f && positive > 0.0f) ? energy / positive : 0.0f;
  for (int i = 0; i < n_loads; ++i) {
    const SurfaceLoad& L = loads[i];
    float part = 0;
    if (scale > 0.0f) part = scale * fmaxf(LoadStress(L, v, cx - L.x, cy - L.y, depth), 0.0f);
    for (int offset = 16; offset > 0; offset >>= 1) part += __shfl_down_sync(0xffffffffu, part, offset);
    if ((threadIdx.x & 31) == 0 && part > 0.0f) atomicAdd(&shares[i], double(part));
  }
}

Status CudaError(cudaError_t e, const char* what) {
  return Status::Internal(std::string(what) + ": " + cudaGetErrorString(e));
}

#define VTIM_CUDA_OK(expr, what)                         \
  do {                                                   \
    cudaError_t vtim_e_ = (expr);                        \
    if (vtim_e_ != cudaSuccess) return CudaError(vtim_e_, what); \
  } while (0)

// Device buffers freed on every path out.
struct DeviceBuffers {
  void* p[20] = {};
  int n = 0;
  template <typename T>
  Status Alloc(T** out, size_t count) {
    VTIM_CUDA_OK(cudaMalloc(reinterpret_cast<void**>(out), std::max<size_t>(1, count) * sizeof(T)), "cudaMalloc");
    p[n++] = *out;
    return Status::Ok();
  }
  ~DeviceBuffers() {
    for (int i = 0; i < n; ++i) cudaFree(p[i]);
  }
};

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
                                  float cluster_ratio) {
  VTIM_RETURN_IF_ERROR(ValidateLoads(loads, dt));
  const size_t nodes = r.node_count(), columns = r.column_count();
  // The load sets of the superposition (host): every level concatenated, each layer's offset.
  std::vector<LoadLevel> levels;
  if (cluster_ratio > 0) {
    levels = BuildLoadLevels(loads);
  } else {
    levels.push_back(LoadLevel{0, loads, {}});
  }
  const std::vector<int32_t> layer_level = LayerLevels(r, levels, cluster_ratio);
  std::vector<SurfaceLoad> all;
  std::vector<int> level_offset;
  for (const LoadLevel& lv : levels) {
    level_offset.push_back(int(all.size()));
    all.insert(all.end(), lv.loads.begin(), lv.loads.end());
  }
  std::vector<int> layer_offset(size_t(r.layers)), layer_count(size_t(r.layers));
  for (int k = 0; k < r.layers; ++k) {
    layer_offset[size_t(k)] = level_offset[size_t(layer_level[size_t(k)])];
    layer_count[size_t(k)] = int(levels[size_t(layer_level[size_t(k)])].loads.size());
  }
  cudaStream_t stream;
  VTIM_CUDA_OK(cudaStreamCreate(&stream), "cudaStreamCreate");
  cudaEvent_t e0, e1, e2, e3;
  cudaEventCreate(&e0);
  cudaEventCreate(&e1);
  cudaEventCreate(&e2);
  cudaEventCreate(&e3);
  std::vector<double> shares(all.size(), 0.0);
  Status status = [&]() -> Status {
    DeviceBuffers buf;
    SoilNode* d_nodes;
    float* d_thickness;
    uint8_t* d_class;
    SoilConstants* d_constants;
    SurfaceLoad* d_loads;
    int *d_offset, *d_count;
    float *d_stress, *d_depth, *d_compression, *d_energy;
    double* d_share;
    VTIM_RETURN_IF_ERROR(buf.Alloc(&d_nodes, nodes));
    VTIM_RETURN_IF_ERROR(buf.Alloc(&d_thickness, size_t(r.layers)));
    VTIM_RETURN_IF_ERROR(buf.Alloc(&d_class, columns));
    VTIM_RETURN_IF_ERROR(buf.Alloc(&d_constants, size_t(kUscsCount)));
    VTIM_RETURN_IF_ERROR(buf.Alloc(&d_loads, all.size()));
    VTIM_RETURN_IF_ERROR(buf.Alloc(&d_offset, size_t(r.layers)));
    VTIM_RETURN_IF_ERROR(buf.Alloc(&d_count, size_t(r.layers)));
    VTIM_RETURN_IF_ERROR(buf.Alloc(&d_stress, nodes));
    VTIM_RETURN_IF_ERROR(buf.Alloc(&d_depth, nodes));
    VTIM_RETURN_IF_ERROR(buf.Alloc(&d_compression, nodes));
    VTIM_RETURN_IF_ERROR(buf.Alloc(&d_energy, nodes));
    VTIM_RETURN_IF_ERROR(buf.Alloc(&d_share, all.size()));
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
    VTIM_CUDA_OK(cudaMemcpyAsync(d_offset, layer_offset.data(), layer_offset.size() * sizeof(int), cudaMemcpyHostToDevice,
                                 stream), "copy offsets");
    VTIM_CUDA_OK(cudaMemcpyAsync(d_count, layer_count.data(), layer_count.size() * sizeof(int), cudaMemcpyHostToDevice,
                                 stream), "copy counts");
    VTIM_CUDA_OK(cudaMemsetAsync(d_share, 0, std::max<size_t>(1, all.size()) * sizeof(double), stream), "memset");
    cudaEventRecord(e1, stream);
    DeviceRegion dr{r.nx, r.ny, r.layers, r.spacing, r.origin_x, r.origin_y, d_thickness, d_nodes, d_class, d_constants};
    NodeDepths<<<unsigned((nodes + kThreads - 1) / kThreads), kThreads, 0, stream>>>(dr, d_depth);
    const dim3 grid(unsigned((columns + kThreads - 1) / kThreads), unsigned(r.layers));
    StressAndCompaction<<<grid, kThreads, 0, stream>>>(dr, d_depth, d_loads, d_offset, d_count, dt, d_stress,
                                                       d_compression, d_energy, d_share);
    VTIM_CUDA_OK(cudaGetLastError(), "kernel launch");
    cudaEventRecord(e2, stream);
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
      timing->kernel_ms = k_ms;
      timing->total_ms = t_ms;
    }
    return Status::Ok();
  }();
  cudaEventDestroy(e0);
  cudaEventDestroy(e1);
  cudaEventDestroy(e2);
  cudaEventDestroy(e3);
  cudaStreamDestroy(stream);
  VTIM_RETURN_IF_ERROR(status);
  // The clusters' shares go to their members by normal force, as on the CPU.
  per_load_energy->assign(loads.size(), 0.0);
  for (size_t l = 0; l < levels.size(); ++l) {
    for (size_t j = 0; j < levels[l].loads.size(); ++j) {
      ShareClusterEnergy(levels[l], j, shares[size_t(level_offset[l]) + j], loads, per_load_energy);
    }
  }
  return Status::Ok();
}

}  // namespace vtim
