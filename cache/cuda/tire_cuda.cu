#include "tire_cuda.h"

#include <cuda_runtime.h>

#include <algorithm>
#include <cstring>
#include <thread>
#include <vector>

#include "cuda_support.h"
#include "vtim/cache/step_trace.h"
#include "vtim/mechanics/thread_pool.h"

namespace vtim {
namespace {

constexpr int kTireThreads = 128;

// One wheel as the kernels read it.
struct DeviceWheel {
  TireParameters tire;
  WheelState state;
  SoilConstants soil;
  int32_t first;         // its first candidate in the flat arrays
  int32_t count;         // its candidates
  int32_t element_base;  // its first element in `length`
  int32_t elements;      // its tire's elements
};

// blockIdx.y: the wheel. This step's length of every element of every wheel: R,
// then Eq. 1 at the candidates (a candidate is one element, so no two threads write
// the same entry).
__global__ void PassiveLengths(const DeviceWheel* wheels, float* length) {
  const DeviceWheel& w = wheels[blockIdx.y];
  for (int e = int(blockIdx.x * blockDim.x + threadIdx.x); e < w.elements; e += int(gridDim.x * blockDim.x)) {
    length[w.element_base + e] = float(w.tire.radius);
  }
}

__global__ void CandidateLengths(const DeviceWheel* wheels, const int32_t* candidates, const TerrainSample* samples,
                                 float* length) {
  const DeviceWheel& w = wheels[blockIdx.y];
  const int k = int(blockIdx.x * blockDim.x + threadIdx.x);
  if (k >= w.count) return;
  const int32_t e = candidates[w.first + k];
  const TireElementFrame f = ElementFrame(w.tire, w.state, e);
  length[w.element_base + e] = ElementLength(w.tire, w.state, f, samples[w.first + k]);
}

__global__ void ElementContacts(const DeviceWheel* wheels, const int32_t* candidates, const TerrainSample* samples,
                         const TireElementState* before, const float* length, float dt, ElementContact* out) {
  const DeviceWheel& w = wheels[blockIdx.y];
  const int k = int(blockIdx.x * blockDim.x + threadIdx.x);
  if (k >= w.count) return;
  const int at = w.first + k;
  const int32_t e = candidates[at];
  const TireElementFrame f = ElementFrame(w.tire, w.state, e);
  out[at] = TireElementContact(w.tire, w.state, w.soil, dt, e, f, length + w.element_base, samples[at], before[at]);
}

}  // namespace

struct DeviceTires::Impl {
  Workspace w;
  PinnedBuffer in, out;
  // Kept between steps, so that a step of the same size allocates nothing.
  std::vector<DeviceWheel> wheels;
  // The wheels' packing and unpacking, a wheel a task (made on first use).
  std::unique_ptr<ThreadPool> pool;
  ThreadPool& Pool() {
    if (!pool) pool = std::make_unique<ThreadPool>(int(std::min<unsigned>(16, std::thread::hardware_concurrency())));
    return *pool;
  }
};

StatusOr<std::unique_ptr<DeviceTires>> DeviceTires::Create() {
  std::unique_ptr<DeviceTires> t(new DeviceTires());
  t->impl_ = std::make_unique<Impl>();
  VTIM_RETURN_IF_ERROR(t->impl_->w.Init());
  return std::move(t);
}

DeviceTires::~DeviceTires() = default;

Status DeviceTires::Contacts(const std::vector<TireContactJob>& jobs, float dt,
                             std::vector<std::vector<ElementContact>>* out) {
  Impl& m = *impl_;
  out->resize(jobs.size());  // each wheel's vector keeps its room
  for (std::vector<ElementContact>& o : *out) o.clear();
  std::vector<DeviceWheel>& wheels = m.wheels;
  wheels.resize(jobs.size());
  size_t total = 0, elements = 0;
  int32_t widest = 0;
  for (size_t w = 0; w < jobs.size(); ++w) {
    const TireContactJob& j = jobs[w];
    DeviceWheel& d = wheels[w];
    d.tire = *j.tire;
    d.state = *j.state;
    d.soil = j.soil;
    d.first = int32_t(total);
    d.count = int32_t(j.candidates->size());
    d.element_base = int32_t(elements);
    d.elements = j.tire->element_count();
    total += j.candidates->size();
    elements += size_t(d.elements);
    widest = std::max(widest, std::max(d.count, d.elements));
  }
  if (total == 0) return Status::Ok();
  StepTraceSpan pack_span("tire.pack");
  // The candidates, their samples and their elements' state, flat, written straight
  // into the pinned staging, a wheel a task (the elements' state is a gather from
  // each wheel's 10,800 of the paper tire: cache misses, not bandwidth).
  Packer pack;
  const size_t at_wheels = pack.Add(wheels.data(), wheels.size());
  const size_t at_candidates = pack.Reserve<int32_t>(total);
  const size_t at_samples = pack.Reserve<TerrainSample>(total);
  const size_t at_before = pack.Reserve<TireElementState>(total);
  VTIM_RETURN_IF_ERROR(m.in.Reserve(pack.size()));
  char* staged = static_cast<char*>(m.in.p);
  pack.CopyTo(staged);
  auto* candidates = reinterpret_cast<int32_t*>(staged + at_candidates);
  auto* samples = reinterpret_cast<TerrainSample*>(staged + at_samples);
  auto* before = reinterpret_cast<TireElementState*>(staged + at_before);
  ThreadPool& pool = m.Pool();
  pool.ParallelFor(jobs.size(), [&](size_t w, int) {
    const TireContactJob& j = jobs[w];
    const size_t first = size_t(wheels[w].first), n = j.candidates->size();
    if (n == 0) return;
    std::memcpy(candidates + first, j.candidates->data(), n * sizeof(int32_t));
    std::memcpy(samples + first, j.samples->data(), n * sizeof(TerrainSample));
    const int32_t* index = j.candidates->data();
    for (size_t k = 0; k < n; ++k) before[first + k] = j.elements[index[k]];
  });
  VTIM_RETURN_IF_ERROR(m.out.Reserve(total * sizeof(ElementContact)));
  char* d_in;
  float* d_length;
  ElementContact* d_out;
  VTIM_RETURN_IF_ERROR(m.w.Get(0, &d_in, pack.size()));
  VTIM_RETURN_IF_ERROR(m.w.Get(1, &d_length, elements));
  VTIM_RETURN_IF_ERROR(m.w.Get(2, &d_out, total));
  cudaStream_t stream = m.w.stream;
  pack_span.End();
  StepTraceSpan device_span("tire.device");
  VTIM_CUDA_OK(cudaMemcpyAsync(d_in, m.in.p, pack.size(), cudaMemcpyHostToDevice, stream), "copy the tires' inputs");
  const auto* d_wheels = reinterpret_cast<const DeviceWheel*>(d_in + at_wheels);
  const auto* d_candidates = reinterpret_cast<const int32_t*>(d_in + at_candidates);
  const auto* d_samples = reinterpret_cast<const TerrainSample*>(d_in + at_samples);
  const auto* d_before = reinterpret_cast<const TireElementState*>(d_in + at_before);
  const dim3 grid(unsigned((widest + kTireThreads - 1) / kTireThreads), unsigned(jobs.size()));
  PassiveLengths<<<grid, kTireThreads, 0, stream>>>(d_wheels, d_length);
  CandidateLengths<<<grid, kTireThreads, 0, stream>>>(d_wheels, d_candidates, d_samples, d_length);
  ElementContacts<<<grid, kTireThreads, 0, stream>>>(d_wheels, d_candidates, d_samples, d_before, d_length, dt, d_out);
  VTIM_CUDA_OK(cudaGetLastError(), "tire kernels");
  VTIM_CUDA_OK(cudaMemcpyAsync(m.out.p, d_out, total * sizeof(ElementContact), cudaMemcpyDeviceToHost, stream),
               "copy the contacts");
  VTIM_CUDA_OK(cudaStreamSynchronize(stream), "synchronize");
  device_span.End();
  StepTraceSpan unpack_span("tire.unpack");
  const auto* back = static_cast<const ElementContact*>(m.out.p);
  pool.ParallelFor(jobs.size(), [&](size_t w, int) {
    (*out)[w].assign(back + wheels[w].first, back + wheels[w].first + wheels[w].count);
  });
  return Status::Ok();
}

}  // namespace vtim
