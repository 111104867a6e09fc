#include "cuda_engine.h"

#include <algorithm>
#include <mutex>
#include <unordered_map>

#include "device_surface_cache.h"
#include "soil_step_cuda.h"
#include "tire_cuda.h"

namespace vtim {
namespace {

class CudaEngine : public CpuEngine {
 public:
  CudaEngine(TileSource* source, const EngineOptions& options, std::string device)
      : CpuEngine(source, options), device_(std::move(device)) {}
  std::string backend_name() const override { return "cuda"; }

  Status Init(const EngineOptions& options) {
    StatusOr<std::unique_ptr<DeviceSurfaceCache>> cache = DeviceSurfaceCache::Create(
        options.cache_tiles, options.max_query_points,
        [this](const TerrainGrid& grid, const TileKey& key, SurfaceTile* tile, std::vector<NurbsPatch>* patches) {
          Loaded loaded;
          VTIM_RETURN_IF_ERROR(LoadTile(grid, key, &loaded));
          *tile = std::move(loaded.tile);
          *patches = std::move(loaded.patches);
          return Status::Ok();
        });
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

  // The surface cache's counters are the device's; the soil's are the base engine's.
  CacheStats stats() const override {
    CacheStats s = CpuEngine::stats();
    const DeviceCacheStats d = surface_->stats();
    s.hits += d.hits;
    s.misses += d.misses;
    s.evictions += d.evictions;
    s.bytes_paged_in += d.bytes_paged_in;
    s.resident_tiles = d.resident_tiles;
    s.capacity_tiles = d.capacity_tiles;
    std::lock_guard<std::mutex> lock(device_stats_mu_);
    s.device_soil_tiles = device_stats_.device_soil_tiles;
    s.device_soil_bytes = device_stats_.device_soil_bytes;
    s.device_soil_fetches = device_stats_.device_soil_fetches;
    s.device_soil_evictions = device_stats_.device_soil_evictions;
    return s;
  }

 protected:
  Status EvaluateSurface(const TerrainGrid& grid, const double* lx, const double* ly, size_t n, double* base,
                         float* slope_x, float* slope_y, float* rci, uint8_t* uscs) override {
    Status s = surface_->Evaluate(grid, lx, ly, n, base, slope_x, slope_y, rci, uscs);
    // A batch over more tiles than half the device pool: the host cache answers it
    // (in passes), with the same functions.
    if (s.code() == Status::Code::kResourceExhausted) {
      return CpuEngine::EvaluateSurface(grid, lx, ly, n, base, slope_x, slope_y, rci, uscs);
    }
    return s;
  }

  // Every wheel's contacts in one pair of kernels (REQUIRES: step_mu_ held).
  Status ComputeTireContacts(const std::vector<TireContactJob>& jobs, float dt, bool,
                             std::vector<std::vector<ElementContact>>* out) override {
    return tires_->Contacts(jobs, dt, out);
  }

  // --- the soil nodes, resident on the device (REQUIRES: soil_mu_ held) ---

  Status GatherNodes(const TerrainInfo& t, RegionBuffers* b) override {
    if (!keep_on_device_) return CpuEngine::GatherNodes(t, b);
    b->nodes.clear();  // they stay on the device
    // The step's tiles first, so that making room never sends one of them back.
    for (SoilEntry* e : b->tiles) {
      auto it = resident_.find(e);
      if (it != resident_.end()) it->second.step = step_attempt_;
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
      resident_.emplace(e, Resident{*slot, n, step_attempt_});
    }
    return Status::Ok();
  }

  Status StepVerticalRegions(std::vector<RegionBuffers>& regions, std::vector<SoilRegionView>& views,
                             const std::vector<std::vector<SurfaceLoad>>& loads, float dt,
                             const SoilStepOptions& options, std::vector<SoilStepScratch>* scratch,
                             std::vector<std::vector<LoadResponse>>* per_load) override {
    if (!keep_on_device_) return CopyVerticalRegions(views, loads, dt, options, scratch, per_load);
    std::vector<DeviceSoilState::Region> device(regions.size());
    for (size_t r = 0; r < regions.size(); ++r) {
      const RegionBuffers& b = regions[r];
      DeviceSoilState::Region& g = device[r];
      g.view = views[r];
      g.view.nodes = nullptr;
      g.I0 = b.plan.I0;
      g.J0 = b.plan.J0;
      g.C = b.C;
      g.tile_x0 = b.plan.I0 / b.C;
      g.tile_y0 = b.plan.J0 / b.C;
      g.tiles_x = b.plan.I1 / b.C - g.tile_x0 + 1;
      g.tiles_y = b.plan.J1 / b.C - g.tile_y0 + 1;
      for (SoilEntry* e : b.tiles) g.slots.push_back(resident_.at(e).slot);
    }
    std::vector<DeviceSoilState::RegionResult> done;
    VTIM_RETURN_IF_ERROR(soil_->StepRegions(device, loads, dt, options.cluster_ratio, walk_, &done));
    for (size_t r = 0; r < regions.size(); ++r) {
      DeviceSoilState::RegionResult& d = done[r];
      regions[r].sinkage = std::move(d.sinkage);
      SoilStepScratch& s = (*scratch)[r];
      s.has_node_sums = true;
      s.compacted_volume = d.compacted_volume;
      s.vertical_energy = d.vertical_energy;
      s.max_stress = d.max_stress;
      s.pairs = d.pairs;
      // The contacts ran there too: their forces and energy; the columns came back
      // into the region's buffers.
      s.has_contacts = true;
      s.bulldozed_volume = d.bulldozed_volume;
      std::vector<LoadResponse>& out = (*per_load)[r];
      out = std::move(d.contacts);
      for (size_t i = 0; i < loads[r].size(); ++i) out[i].vertical_energy = float(d.per_load_energy[i]);
    }
    return Status::Ok();
  }

  Status CommitNodes(std::vector<RegionBuffers>& regions) override {
    if (!keep_on_device_) return CpuEngine::CommitNodes(regions);
    VTIM_RETURN_IF_ERROR(soil_->Commit());
    for (RegionBuffers& b : regions) {
      for (SoilEntry* e : b.tiles) {
        // From now on the device's nodes are the present ones; the host keeps each
        // column's sinkage for its queries, from its copy where the step did not reach.
        if (!e->nodes_elsewhere) KeepSinkage(e, b.thickness.data());
        e->nodes_elsewhere = true;
      }
      b.ForEachEntry([&](size_t r, SoilEntry* e, size_t c) { e->sinkage[c] = b.sinkage[r]; });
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

 private:
  // Without the resident soil: each region's nodes copied to the device and back
  // around its vertical step.
  Status CopyVerticalRegions(std::vector<SoilRegionView>& views, const std::vector<std::vector<SurfaceLoad>>& loads,
                             float dt, const SoilStepOptions& options, std::vector<SoilStepScratch>* scratch,
                             std::vector<std::vector<LoadResponse>>* per_load) {
    for (size_t r = 0; r < views.size(); ++r) {
      SoilStepScratch& s = (*scratch)[r];
      std::vector<double> shares;
      CudaStepTiming done;
      VTIM_RETURN_IF_ERROR(StepSoilRegionVerticalCuda(views[r], loads[r], dt, &s.stress, &shares, &done, &s.compression,
                                                      &s.energy, options.cluster_ratio, walk_));
      s.pairs = done.pairs;
      (*per_load)[r].assign(loads[r].size(), LoadResponse());
      for (size_t i = 0; i < loads[r].size(); ++i) (*per_load)[r][i].vertical_energy = float(shares[i]);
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
      if (r.step < step_attempt_) by_age.emplace_back(r.step, e);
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

  std::string device_;
  std::unique_ptr<DeviceSurfaceCache> surface_;
  std::unique_ptr<DeviceSoilState> soil_;
  std::unique_ptr<DeviceTires> tires_;
  std::unordered_map<SoilEntry*, Resident> resident_;  // entries are stable until DropNodes
  size_t capacity_ = 0;   // resident soil tiles at most
  bool walk_ = false;     // walk the cluster tree (EngineOptions::device_walk_cluster_tree)
  bool keep_on_device_ = true;  // EngineOptions::device_resident_soil
  uint64_t fetched_ = 0, evicted_ = 0;
  // The device soil's counters as of the last change, for stats() without soil_mu_.
  void PublishStats() {
    std::lock_guard<std::mutex> lock(device_stats_mu_);
    device_stats_.device_soil_tiles = uint32_t(resident_.size());
    device_stats_.device_soil_bytes = soil_->resident_bytes();
    device_stats_.device_soil_fetches = fetched_;
    device_stats_.device_soil_evictions = evicted_;
  }
  mutable std::mutex device_stats_mu_;
  CacheStats device_stats_;  // GUARDED_BY(device_stats_mu_)
};

}  // namespace

bool CudaEngineAvailable(std::string* device_name) { return CudaDeviceAvailable(device_name); }

StatusOr<std::unique_ptr<Engine>> MakeCudaEngine(TileSource* source, const EngineOptions& options) {
  std::string device;
  if (!CudaDeviceAvailable(&device)) return Status::FailedPrecondition("no CUDA device is present");
  auto engine = std::make_unique<CudaEngine>(source, options, device);
  VTIM_RETURN_IF_ERROR(engine->Init(options));
  return std::unique_ptr<Engine>(std::move(engine));
}

}  // namespace vtim
