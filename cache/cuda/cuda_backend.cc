#include "cuda_backend.h"

#include <algorithm>
#include <mutex>
#include <unordered_map>

#include "device_surface_cache.h"
#include "soil_step_cuda.h"
#include "tire_cuda.h"
#include "vtim/cache/cpu_backend.h"

namespace vtim {
namespace {

class CudaBackend : public StepBackend {
 public:
  Status Init(const EngineOptions& options, SurfaceLoader loader) {
    StatusOr<std::unique_ptr<DeviceSurfaceCache>> cache =
        DeviceSurfaceCache::Create(options.cache_tiles, options.max_query_points, std::move(loader));
    if (!cache.ok()) return cache.status();
    surface_ = std::move(cache).value();
    StatusOr<std::unique_ptr<DeviceSoilState>> soil = DeviceSoilState::Create();
    if (!soil.ok()) return soil.status();
    soil_ = std::move(soil).value();
    StatusOr<std::unique_ptr<DeviceTires>> tires = DeviceTires::Create();
    if (!tires.ok()) return tires.status();
    tires_ = std::move(tires).value();
    walk_ = options.device_walk_cluster_tree;
    keep_on_device_ = options.device_resident_soil;
    // The host keeps up to soil_cache_tiles (and, within a step, what it touches).
    capacity_ = options.device_soil_tiles ? size_t(options.device_soil_tiles) : 2 * size_t(options.soil_cache_tiles);
    return Status::Ok();
  }

  std::string name() const override { return "cuda"; }

  // A batch over more tiles than half the device pool: the host's cache answers it
  // (in passes), with the same functions.
  StatusOr<bool> EvaluateSurface(const TerrainGrid& grid, const SurfacePoints& p) override {
    Status s = surface_->Evaluate(grid, p.lx, p.ly, p.n, p.base, p.slope_x, p.slope_y, p.rci, p.uscs);
    if (s.code() == Status::Code::kResourceExhausted) return false;
    if (!s.ok()) return s;
    return true;
  }

  // Every wheel's contacts in one pair of kernels.
  Status TireContacts(const std::vector<TireContactJob>& jobs, float dt,
                      std::vector<std::vector<ElementContact>>* out) override {
    return tires_->Contacts(jobs, dt, out);
  }

  Status GatherNodes(uint64_t attempt, RegionBuffers* b) override {
    attempt_ = attempt;
    if (!keep_on_device_) {
      host_.GatherNodes(attempt, b);
      return Status::Ok();
    }
    b->nodes.clear();  // they stay on the device
    // The step's tiles first, so that making room never sends one of them back.
    for (SoilEntry* e : b->tiles) {
      auto it = resident_.find(e);
      if (it != resident_.end()) it->second.step = attempt;
    }
    for (SoilEntry* e : b->tiles) {
      if (resident_.count(e)) continue;
      // Uploaded from the host's copy, which is current for a tile not resident.
      const size_t n = e->tile.nodes.size();
      StatusOr<int32_t> slot = AllocateSlot(n);
      if (!slot.ok()) return slot.status();
      Status up = soil_->Upload(*slot, e->tile.nodes.data(), n);
      if (!up.ok()) {
        soil_->Release(*slot);
        return up;
      }
      resident_.emplace(e, Resident{*slot, n, attempt});
    }
    return Status::Ok();
  }

  Status StepVertical(const SoilStepInput& in, std::vector<RegionStep>* out) override {
    if (!keep_on_device_) return CopyVertical(in, out);
    const std::vector<RegionBuffers>& regions = *in.regions;
    std::vector<DeviceSoilState::Region>& device = device_regions_;
    device.resize(regions.size());
    for (size_t r = 0; r < regions.size(); ++r) {
      const RegionBuffers& b = regions[r];
      DeviceSoilState::Region& g = device[r];
      g.view = (*in.views)[r];
      g.view.nodes = nullptr;
      g.I0 = b.plan.I0;
      g.J0 = b.plan.J0;
      g.C = b.C;
      g.tile_x0 = b.plan.I0 / b.C;
      g.tile_y0 = b.plan.J0 / b.C;
      g.tiles_x = b.plan.I1 / b.C - g.tile_x0 + 1;
      g.tiles_y = b.plan.J1 / b.C - g.tile_y0 + 1;
      g.slots.clear();
      for (SoilEntry* e : b.tiles) g.slots.push_back(resident_.at(e).slot);
    }
    std::vector<DeviceSoilState::RegionResult> done;
    VTIM_RETURN_IF_ERROR(soil_->StepRegions(device, *in.loads, in.dt, in.options.cluster_ratio, walk_, &done));
    // One device pass ran the contacts too: their forces, energy and volume, and the
    // columns came back into the regions' buffers.
    for (size_t r = 0; r < regions.size(); ++r) {
      DeviceSoilState::RegionResult& d = done[r];
      RegionStep& s = (*out)[r];
      s.vertical.column_sinkage = std::move(d.sinkage);
      s.vertical.compacted_volume = d.compacted_volume;
      s.vertical.vertical_energy = d.vertical_energy;
      s.vertical.max_stress = d.max_stress;
      s.vertical.pairs = d.pairs;
      s.bulldozed_volume = d.bulldozed_volume;
      s.loads = std::move(d.contacts);
      for (size_t i = 0; i < (*in.loads)[r].size(); ++i) s.loads[i].vertical_energy = float(d.per_load_energy[i]);
    }
    return Status::Ok();
  }

  Status StepContacts(const SoilStepInput& in, std::vector<RegionStep>* out) override {
    if (!keep_on_device_) StepContactsOnHost(in, out);  // else done in the vertical pass
    return Status::Ok();
  }

  Status CommitNodes(std::vector<RegionBuffers>& regions) override {
    if (!keep_on_device_) return host_.CommitNodes(regions);
    VTIM_RETURN_IF_ERROR(soil_->Commit());
    for (RegionBuffers& b : regions) {
      for (SoilEntry* e : b.tiles) {
        // From now on the device's nodes are the present ones; the host keeps each
        // column's sinkage for its queries, from its copy where the step did not
        // reach (the engine writes the region's columns).
        if (!e->nodes_elsewhere) KeepSinkage(e, b.thickness.data());
        e->nodes_elsewhere = true;
      }
    }
    PublishStats();
    return Status::Ok();
  }

  Status FetchNodes(const std::vector<SoilEntry*>& entries) override {
    for (SoilEntry* e : entries) {
      if (!e->nodes_elsewhere) continue;
      const Resident& at = resident_.at(e);
      VTIM_RETURN_IF_ERROR(soil_->Download(at.slot, e->tile.nodes.data(), at.nodes));
      e->nodes_elsewhere = false;  // the sinkage stays: it is the nodes' own
      ++fetched_;
    }
    PublishStats();
    return Status::Ok();
  }

  void DropNodes(SoilEntry* e) override {
    auto it = resident_.find(e);
    if (it == resident_.end()) return;
    soil_->Release(it->second.slot);
    resident_.erase(it);
    PublishStats();
  }

  // The surface cache's counters are the device's.
  void AddStats(CacheStats* s) const override {
    const DeviceCacheStats d = surface_->stats();
    s->hits += d.hits;
    s->misses += d.misses;
    s->evictions += d.evictions;
    s->bytes_paged_in += d.bytes_paged_in;
    s->resident_tiles = d.resident_tiles;
    s->capacity_tiles = d.capacity_tiles;
    std::lock_guard<std::mutex> lock(stats_mu_);
    s->device_soil_tiles = device_stats_.device_soil_tiles;
    s->device_soil_bytes = device_stats_.device_soil_bytes;
    s->device_soil_fetches = device_stats_.device_soil_fetches;
    s->device_soil_evictions = device_stats_.device_soil_evictions;
  }

 private:
  // Without the resident soil: each region's nodes copied to the device and back
  // around its vertical stage; the sums and sinkage from the nodes on the host.
  Status CopyVertical(const SoilStepInput& in, std::vector<RegionStep>* out) {
    scratch_.resize(std::max(scratch_.size(), in.views->size()));
    for (size_t r = 0; r < in.views->size(); ++r) {
      const SoilRegionView& view = (*in.views)[r];
      SoilStepScratch& s = scratch_[r];
      RegionStep& step = (*out)[r];
      std::vector<double> shares;
      CudaStepTiming done;
      VTIM_RETURN_IF_ERROR(StepSoilRegionVerticalCuda(view, (*in.loads)[r], in.dt, &s.stress, &shares, &done,
                                                      &s.compression, &s.energy, in.options.cluster_ratio, walk_));
      step.vertical.pairs = done.pairs;
      SumVertical(view, s, &step.vertical);
      ColumnSinkages(view, &step.vertical);
      step.loads.assign((*in.loads)[r].size(), LoadResponse());
      for (size_t i = 0; i < step.loads.size(); ++i) step.loads[i].vertical_energy = float(shares[i]);
    }
    return Status::Ok();
  }

  struct Resident {
    int32_t slot;
    size_t nodes;
    uint64_t step;  // the last step attempt that used it
  };

  // A device slot for a tile of n nodes. Beyond the engine's device soil tiles, or
  // where the device is full, the least recently used tiles not in this step go back
  // to the host first; a step that needs more than that many tiles gets them anyway
  // where the device has room.
  StatusOr<int32_t> AllocateSlot(size_t n) {
    if (resident_.size() >= capacity_) VTIM_RETURN_IF_ERROR(EvictResident(resident_.size() - capacity_ + 1));
    StatusOr<int32_t> slot = soil_->Allocate(n);
    if (!slot.ok() && slot.status().code() == Status::Code::kResourceExhausted) {
      VTIM_RETURN_IF_ERROR(EvictResident(std::max<size_t>(1, resident_.size() / 4)));
      slot = soil_->Allocate(n);
    }
    return slot;
  }

  // Sends up to `count` of the least recently used tiles not in the step under way
  // back to the host.
  Status EvictResident(size_t count) {
    std::vector<std::pair<uint64_t, SoilEntry*>> by_age;
    for (const auto& [e, r] : resident_) {
      if (r.step < attempt_) by_age.emplace_back(r.step, e);
    }
    std::sort(by_age.begin(), by_age.end());
    for (size_t k = 0; k < count && k < by_age.size(); ++k) {
      SoilEntry* e = by_age[k].second;
      VTIM_RETURN_IF_ERROR(FetchNodes({e}));
      DropNodes(e);
      ++evicted_;
    }
    return Status::Ok();
  }

  // The device soil's counters as of the last change, for AddStats without the soil lock.
  void PublishStats() {
    std::lock_guard<std::mutex> lock(stats_mu_);
    device_stats_.device_soil_tiles = uint32_t(resident_.size());
    device_stats_.device_soil_bytes = soil_->resident_bytes();
    device_stats_.device_soil_fetches = fetched_;
    device_stats_.device_soil_evictions = evicted_;
  }

  std::unique_ptr<DeviceSurfaceCache> surface_;
  std::unique_ptr<DeviceSoilState> soil_;
  std::unique_ptr<DeviceTires> tires_;
  CpuBackend host_{nullptr};  // the copy mode's gather and commit (no pool needed)
  std::unordered_map<SoilEntry*, Resident> resident_;  // entries are stable until DropNodes
  std::vector<DeviceSoilState::Region> device_regions_;  // kept between steps
  std::vector<SoilStepScratch> scratch_;  // the copy mode's per-node results, per region
  uint64_t attempt_ = 0;  // the step attempt under way (its tiles are never evicted)
  size_t capacity_ = 0;   // resident soil tiles at most
  bool walk_ = false;     // walk the cluster tree (EngineOptions::device_walk_cluster_tree)
  bool keep_on_device_ = true;  // EngineOptions::device_resident_soil
  uint64_t fetched_ = 0, evicted_ = 0;
  mutable std::mutex stats_mu_;
  CacheStats device_stats_;  // GUARDED_BY(stats_mu_)
};

}  // namespace

StatusOr<std::unique_ptr<StepBackend>> MakeCudaBackend(const EngineOptions& options, SurfaceLoader loader) {
  std::string device;
  if (!CudaDeviceAvailable(&device)) return Status::FailedPrecondition("no CUDA device is present");
  auto backend = std::make_unique<CudaBackend>();
  VTIM_RETURN_IF_ERROR(backend->Init(options, std::move(loader)));
  return std::unique_ptr<StepBackend>(std::move(backend));
}

}  // namespace vtim
