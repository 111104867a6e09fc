#include "tire_cuda.h"

#include <cuda_runtime.h>

#include <algorithm>
#include <cstring>

#include "cuda_support.h"
#include "vtim/cache/step_trace.h"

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
  out->assign(jobs.size(), {});
  std::vector<DeviceWheel> wheels(jobs.size());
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
  // The candidates, their samples and their elements' state, flat.
  std::vector<int32_t> candidates;
  std::vector<TerrainSample> samples;
  std::vector<TireElementState> before;
  candidates.reserve(total);
  samples.reserve(total);
  before.reserve(total);
  for (const TireContactJob& j : jobs) {
    candidates.insert(candidates.end(), j.candidates->begin(), j.candidates->end());
    samples.insert(samples.end(), j.samples->begin(), j.samples->end());
    for (int32_t e : *j.candidates) before.push_back(j.elements[e]);
  }
  Packer pack;
  const size_t at_wheels = pack.Add(wheels.data(), wheels.size());
  const size_t at_candidates = pack.Add(candidates.data(), total);
  const size_t at_samples = pack.Add(samples.data(), total);
  const size_t at_before = pack.Add(before.data(), total);
  VTIM_RETURN_IF_ERROR(m.in.Reserve(pack.size()));
  pack.CopyTo(static_cast<char*>(m.in.p));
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
  for (size_t w = 0; w < jobs.size(); ++w) {
    (*out)[w].assign(back + wheels[w].first, back + wheels[w].first + wheels[w].count);
  }
  return Status::Ok();
}

}  // namespace vtim
