// CpuBackend: the stages of a step on the host, on a pool of threads started once
// (the soil step's patches and the wheels' contacts). The engine's host tile cache
// answers the surface; the nodes live in the soil tiles' own copies.
// Thread safety: as StepBackend.
#pragma once

#include <memory>

#include "vtim/cache/step_backend.h"
#include "vtim/mechanics/thread_pool.h"

namespace vtim {

class CpuBackend : public StepBackend {
 public:
  // pool: the engine's, which runs the loops (not owned; it outlives the backend).
  explicit CpuBackend(ThreadPool* pool) : pool_(pool) {}

  std::string name() const override { return "cpu"; }
  StatusOr<bool> EvaluateSurface(const TerrainGrid&, const SurfacePoints&) override { return false; }
  Status TireContacts(const std::vector<TireContactJob>& jobs, float dt,
                      std::vector<std::vector<ElementContact>>* out) override;
  Status GatherNodes(uint64_t attempt, RegionBuffers* region) override;
  Status StepVertical(const SoilStepInput& in, std::vector<RegionStep>* out) override;
  Status StepContacts(const SoilStepInput& in, std::vector<RegionStep>* out) override;
  Status CommitNodes(std::vector<RegionBuffers>& regions) override;
  Status FetchNodes(const std::vector<SoilEntry*>&) override { return Status::Ok(); }
  void DropNodes(SoilEntry*) override {}
  void AddStats(CacheStats*) const override {}

 private:
  ThreadPool* pool_;
  std::vector<SoilStepScratch> scratch_;  // per region, kept between steps
};

// The contact stage on the host (StepSoilContacts per region), for every backend
// that leaves it there.
void StepContactsOnHost(const SoilStepInput& in, std::vector<RegionStep>* out);

}  // namespace vtim
