#include <cuda_runtime.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <thread>

#include "cuda_support.h"
#include "soil_kernels.cuh"
#include "soil_step_cuda.h"
#include "vtim/cache/step_trace.h"
#include "vtim/mechanics/thread_pool.h"

namespace vtim {
namespace {

using namespace soil_kernels;

// What comes back of one region, ahead of its sinkage and shares in pinned memory.
struct RegionHead {
  int error;
  int pad;
  unsigned long long pairs;
  NodeSums sums;
  double bulldozed_volume;
};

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
    // `out` (one copy back from the end of the inputs' buffer): the head, each
    // column's sinkage, the clusters' energy, the contacts' responses, the columns.
    size_t at_sinkage = 0, at_share = 0, at_contacts = 0, at_columns = 0;
    long long* d_cycles = nullptr;  // VTIM_STRESS_PROFILE: 3 per block (cycles, clusters, energy pass cycles)
    size_t profiled_blocks = 0, profiled_patches = 0;
  };
  // The stress kernel's blocks of every region, summed by layer (VTIM_STRESS_PROFILE).
  static void PrintStressProfile(const std::vector<std::unique_ptr<Work>>& work, size_t regions) {
    size_t layers = 0;
    for (size_t r = 0; r < regions; ++r) {
      if (work[r]->profiled_patches) layers = std::max(layers, work[r]->profiled_blocks / work[r]->profiled_patches);
    }
    std::vector<double> sum(layers), sum2(layers), clusters(layers);
    std::vector<long long> peak(layers), peak2(layers);
    std::vector<size_t> blocks(layers);
    double all = 0;
    for (size_t r = 0; r < regions; ++r) {
      const Work& k = *work[r];
      if (!k.profiled_blocks) continue;
      std::vector<long long> c(3 * k.profiled_blocks);
      if (cudaMemcpy(c.data(), k.d_cycles, c.size() * sizeof(long long), cudaMemcpyDeviceToHost) != cudaSuccess) return;
      for (size_t b = 0; b < k.profiled_blocks; ++b) {
        const size_t layer = b / k.profiled_patches;
        sum[layer] += double(c[3 * b]);
        sum2[layer] += double(c[3 * b + 2]);
        clusters[layer] += double(c[3 * b + 1]);
        peak[layer] = std::max(peak[layer], c[3 * b]);
        peak2[layer] = std::max(peak2[layer], c[3 * b + 2]);
        ++blocks[layer];
        all += double(c[3 * b] + c[3 * b + 2]);
      }
    }
    std::fprintf(stderr, "stress kernel, %zu regions: %.3g block-cycles in all\n", regions, all);
    std::fprintf(stderr, "  layer blocks | mean cycles  max cycles | energy pass mean  max | mean clusters | share\n");
    for (size_t l = 0; l < layers; ++l) {
      if (!blocks[l]) continue;
      const double n = double(blocks[l]);
      std::fprintf(stderr, "  %5zu %6zu | %11.0f %11lld | %16.0f %5lld | %13.1f | %5.1f %%\n", l, blocks[l], sum[l] / n,
                   peak[l], sum2[l] / n, peak2[l], clusters[l] / n, 100.0 * (sum[l] + sum2[l]) / all);
    }
  }
  std::vector<std::unique_ptr<Work>> work;
  size_t pending = 0;  // regions stepped and not yet committed
  std::unique_ptr<ThreadPool> pool;  // a step's regions, a region a task (trees and launches, results)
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
  const bool trace = StepTraceOn();  // the kernels' times too, by events on each stream
  // VTIM_STRESS_PROFILE=N: every Nth step prints how the stress kernel's work fell
  // on its blocks, by layer (cycles from clock64), to stderr.
  static const int profile_every = [] {
    const char* e = std::getenv("VTIM_STRESS_PROFILE");
    return e ? std::max(0, std::atoi(e)) : 0;
  }();
  static int profile_calls = 0;
  const bool profile = profile_every > 0 && ++profile_calls % profile_every == 0;
  // Each region a task of the pool: its cluster tree (on the host), its inputs in
  // one copy, its kernels and its results' copies, on its own stream, so that a
  // region's kernels start as soon as its own tree and inputs are ready (the
  // runtime's calls are thread-safe; the regions share nothing). One wait for all of
  // them at the end (also when a launch failed: nothing may still run on the
  // buffers when this returns).
  auto launch = [&](size_t r) -> Status {
    {
      StepTraceSpan tree_span("vertical.region_tree");
      BuildClusterHierarchy(loads[r], cluster_ratio, &m.work[r]->h);  // in place: nothing allocated in steady state
    }
    const Region& g = regions[r];
    const SoilRegionView& v = g.view;
    Impl::Work& k = *m.work[r];
    Workspace& w = k.w;
    const size_t nodes = v.node_count(), columns = v.column_count();
    k.columns = columns;
    const ClusterHierarchy& h = k.h;
    const size_t contacts = loads[r].size();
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
    // The outputs follow the inputs in the same buffer, zeroed by the host, with the
    // columns (stepped in place) last: one copy in, one copy back, no memset (each
    // runtime call costs microseconds, and 8 regions' threads share the driver).
    const size_t at_head = pack.Reserve<RegionHead>(1);
    const size_t at_sinkage = pack.Reserve<float>(columns);
    const size_t at_share = pack.Reserve<double>(h.loads.size());
    const size_t at_contacts = pack.Reserve<LoadResponse>(contacts);
    const size_t at_columns = pack.Add(v.columns, columns);
    k.at_sinkage = at_sinkage - at_head;
    k.at_share = at_share - at_head;
    k.at_contacts = at_contacts - at_head;
    k.at_columns = at_columns - at_head;
    const size_t back = pack.size() - at_head;
    VTIM_RETURN_IF_ERROR(k.in.Reserve(pack.size()));
    char* staged = static_cast<char*>(k.in.p);
    pack.CopyTo(staged);
    // ContactStep writes the contacts' forces and energy; the rest of each response
    // is zero (the host fills in the vertical energy, sinkage and power).
    std::memset(staged + at_head, 0, at_columns - at_head);
    char* d_in;
    float* d_depth;
    VTIM_RETURN_IF_ERROR(w.Get(0, &k.d_nodes, nodes));
    VTIM_RETURN_IF_ERROR(w.Get(1, &d_in, pack.size()));
    VTIM_RETURN_IF_ERROR(w.Get(2, &d_depth, nodes));
    auto* d_head = reinterpret_cast<RegionHead*>(d_in + at_head);
    auto* d_sinkage = reinterpret_cast<float*>(d_in + at_sinkage);
    auto* d_share = reinterpret_cast<double*>(d_in + at_share);
    auto* d_contacts = reinterpret_cast<LoadResponse*>(d_in + at_contacts);
    ContactMove* d_moves;
    VTIM_RETURN_IF_ERROR(w.Get(6, &d_moves, contacts));
    VTIM_RETURN_IF_ERROR(k.out.Reserve(back));
    cudaStream_t stream = w.stream;
    if (trace) cudaEventRecord(w.ev[0], stream);
    VTIM_CUDA_OK(cudaMemcpyAsync(d_in, k.in.p, pack.size(), cudaMemcpyHostToDevice, stream), "copy a region's inputs");
    auto in = [&](size_t at) { return static_cast<void*>(d_in + at); };
    k.tiles = RegionTiles{v.nx, v.ny, v.layers, g.I0, g.J0, g.C, g.tile_x0, g.tile_y0, g.tiles_x,
                          static_cast<SoilNode* const*>(in(at_tiles))};
    LaunchGather(stream, k.tiles, k.d_nodes);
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
    long long* d_cycles = nullptr;
    k.profiled_blocks = 0;
    if (profile) {
      k.profiled_blocks = size_t(SoilPatchesX(v)) * size_t(SoilPatchesY(v)) * size_t(v.layers);
      k.profiled_patches = size_t(SoilPatchesX(v)) * size_t(SoilPatchesY(v));
      VTIM_RETURN_IF_ERROR(w.Get(20, &d_cycles, 3 * k.profiled_blocks));
      k.d_cycles = d_cycles;
    }
    VTIM_RETURN_IF_ERROR(LaunchVertical(stream, dr, d_depth, static_cast<const SurfaceLoad*>(in(at_loads)), tree,
                                        int(h.loads.size()), cluster_ratio, static_cast<const float*>(in(at_z)), dt,
                                        nullptr, nullptr, nullptr, d_share, &d_head->error, &d_head->pairs,
                                        &d_head->sums, d_cycles));
    if (trace) cudaEventRecord(w.ev[2], stream);
    LaunchSinkage(stream, dr, d_sinkage);
    // Shear and bulldozing on the columns, with the sinkage the compaction left.
    SoilRegionView cv = v;
    cv.layer_thickness = dr.layer_thickness;
    cv.nodes = k.d_nodes;  // the top layers' densities, for the mass of bulldozed soil
    cv.columns = static_cast<SoilColumn*>(in(at_columns));
    cv.soil_class = dr.soil_class;
    cv.constants = dr.constants;
    cv.column_sinkage = d_sinkage;
    const SurfaceLoad* d_contact_loads = static_cast<const SurfaceLoad*>(in(at_contact_loads));
    LaunchContacts(stream, cv, d_contact_loads, int(contacts), d_moves, d_contacts, &d_head->bulldozed_volume);
    VTIM_CUDA_OK(cudaGetLastError(), "kernel launch");
    if (trace) cudaEventRecord(w.ev[3], stream);
    VTIM_CUDA_OK(cudaMemcpyAsync(k.out.p, d_head, back, cudaMemcpyDeviceToHost, stream), "copy results");
    return Status::Ok();
  };
  StepTraceSpan launch_span("vertical.launch");
  std::vector<Status> launches(regions.size());
  if (!m.pool) m.pool = std::make_unique<ThreadPool>(int(std::min<unsigned>(16, std::thread::hardware_concurrency())));
  m.pool->ParallelFor(regions.size(), [&](size_t r, int) { launches[r] = launch(r); });
  Status launched;
  for (const Status& st : launches) {
    if (!st.ok() && launched.ok()) launched = st;
  }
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
  if (profile) Impl::PrintStressProfile(m.work, regions.size());
  StepTraceSpan results_span("vertical.results");
  for (size_t r = 0; r < regions.size(); ++r) {
    RegionHead head;
    std::memcpy(&head, m.work[r]->out.p, sizeof head);
    if (head.error != 0) return Status::Internal("the cluster walk's frontier passed its bound (FrontierBound)");
  }
  // Each region's results from its own staging, a region a task.
  auto results = [&](size_t r) {
    Impl::Work& k = *m.work[r];
    const char* host = static_cast<const char*>(k.out.p);
    RegionHead head;
    std::memcpy(&head, host, sizeof head);
    RegionResult& res = (*out)[r];
    res.sinkage.resize(k.columns);
    std::memcpy(res.sinkage.data(), host + k.at_sinkage, k.columns * sizeof(float));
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
    // The stepped columns into the host's region buffer (every region succeeded).
    std::memcpy(regions[r].view.columns, host + k.at_columns, k.columns * sizeof(SoilColumn));
  };
  m.pool->ParallelFor(regions.size(), [&](size_t r, int) { results(r); });
  m.pending = regions.size();
  return Status::Ok();
}

Status DeviceSoilState::Commit() {
  Impl& m = *impl_;
  for (size_t r = 0; r < m.pending; ++r) {
    Impl::Work& k = *m.work[r];
    LaunchScatter(k.w.stream, k.tiles, k.d_nodes);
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
