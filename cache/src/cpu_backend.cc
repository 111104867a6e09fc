#include "vtim/cache/cpu_backend.h"

#include <algorithm>

namespace vtim {
namespace {

// Candidates of all wheels from which the contacts run on the pool.
constexpr size_t kPooledCandidates = 2048;

}  // namespace

Status CpuBackend::TireContacts(const std::vector<TireContactJob>& jobs, float dt,
                                std::vector<std::vector<ElementContact>>* out) {
  out->resize(jobs.size());
  size_t candidates = 0;
  for (const TireContactJob& j : jobs) candidates += j.candidates->size();
  auto wheel = [&](size_t w, int) {
    const TireContactJob& j = jobs[w];
    vtim::TireContacts(*j.tire, *j.state, j.soil, dt, *j.candidates, *j.samples, j.elements, &(*out)[w]);
  };
  // A car's few hundred candidates cost less than handing them out.
  if (candidates < kPooledCandidates) {
    for (size_t w = 0; w < jobs.size(); ++w) wheel(w, 0);
  } else {
    pool_->ParallelFor(jobs.size(), wheel);
  }
  return Status::Ok();
}

Status CpuBackend::GatherNodes(uint64_t, RegionBuffers* b) {
  const int32_t L = b->layers;
  b->nodes.resize(size_t(b->nx) * b->ny * L);
  b->ForEach([&](size_t r, SoilTile& tile, size_t c) {
    std::copy_n(tile.nodes.begin() + std::ptrdiff_t(c * L), L, b->nodes.begin() + std::ptrdiff_t(r * L));
  });
  return Status::Ok();
}

Status CpuBackend::StepVertical(const SoilStepInput& in, std::vector<RegionStep>* out) {
  const size_t regions = in.views->size();
  scratch_.resize(std::max(scratch_.size(), regions));
  SoilStepOptions options = in.options;
  options.pool = pool_;
  // The regions' cluster trees at once, a region a thread (each region's node loop
  // then runs on the whole pool).
  if (regions > 1) {
    pool_->ParallelFor(regions, [&](size_t r, int) { BuildStepClusters((*in.loads)[r], options, &scratch_[r]); });
  }
  for (size_t r = 0; r < regions; ++r) {
    RegionStep& step = (*out)[r];
    StepSoilVertical((*in.views)[r], (*in.loads)[r], in.dt, options, &scratch_[r], &step.loads, &step.vertical);
  }
  return Status::Ok();
}

Status CpuBackend::StepContacts(const SoilStepInput& in, std::vector<RegionStep>* out) {
  // Regions share no column, so their contacts run side by side, a region a thread.
  pool_->ParallelFor(in.views->size(), [&](size_t r, int) {
    RegionStep& step = (*out)[r];
    step.bulldozed_volume = StepSoilContacts((*in.views)[r], (*in.loads)[r], &step.loads);
  });
  return Status::Ok();
}

Status CpuBackend::CommitNodes(std::vector<RegionBuffers>& regions) {
  for (RegionBuffers& b : regions) {
    const int32_t L = b.layers;
    b.ForEach([&](size_t r, SoilTile& tile, size_t c) {
      std::copy_n(b.nodes.begin() + std::ptrdiff_t(r * L), L, tile.nodes.begin() + std::ptrdiff_t(c * L));
    });
  }
  return Status::Ok();
}

void StepContactsOnHost(const SoilStepInput& in, std::vector<RegionStep>* out) {
  for (size_t r = 0; r < in.views->size(); ++r) {
    RegionStep& step = (*out)[r];
    step.bulldozed_volume = StepSoilContacts((*in.views)[r], (*in.loads)[r], &step.loads);
  }
}

}  // namespace vtim
