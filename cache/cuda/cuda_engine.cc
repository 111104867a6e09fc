#include "cuda_engine.h"

#include "device_surface_cache.h"
#include "soil_step_cuda.h"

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

  Status StepVertical(const SoilRegionView& region, const std::vector<SurfaceLoad>& loads, float dt,
                      const SoilStepOptions& options, SoilStepScratch* scratch,
                      std::vector<LoadResponse>* per_load) override {
    std::vector<double> shares;
    CudaStepTiming done;
    VTIM_RETURN_IF_ERROR(StepSoilRegionVerticalCuda(region, loads, dt, &scratch->stress, &shares, &done,
                                                    &scratch->compression, &scratch->energy, options.cluster_ratio));
    scratch->pairs = done.pairs;
    per_load->assign(loads.size(), LoadResponse());
    for (size_t i = 0; i < loads.size(); ++i) (*per_load)[i].vertical_energy = float(shares[i]);
    return Status::Ok();
  }

 private:
  std::string device_;
  std::unique_ptr<DeviceSurfaceCache> surface_;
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
