#include "cuda_engine.h"

#include "soil_step_cuda.h"

namespace vtim {
namespace {

class CudaEngine : public CpuEngine {
 public:
  CudaEngine(TileSource* source, const EngineOptions& options, std::string device)
      : CpuEngine(source, options), device_(std::move(device)) {}
  std::string backend_name() const override { return "cuda"; }

 protected:
  Status StepVertical(const SoilRegionView& region, const std::vector<SurfaceLoad>& loads, float dt,
                      const SoilStepOptions& options, SoilStepScratch* scratch,
                      std::vector<LoadResponse>* per_load) override {
    std::vector<double> shares;
    VTIM_RETURN_IF_ERROR(StepSoilRegionVerticalCuda(region, loads, dt, &scratch->stress, &shares, nullptr,
                                                    &scratch->compression, &scratch->energy, options.cluster_ratio));
    per_load->assign(loads.size(), LoadResponse());
    for (size_t i = 0; i < loads.size(); ++i) (*per_load)[i].vertical_energy = float(shares[i]);
    return Status::Ok();
  }

 private:
  std::string device_;
};

}  // namespace

bool CudaEngineAvailable(std::string* device_name) { return CudaDeviceAvailable(device_name); }

StatusOr<std::unique_ptr<Engine>> MakeCudaEngine(TileSource* source, const EngineOptions& options) {
  std::string device;
  if (!CudaDeviceAvailable(&device)) return Status::FailedPrecondition("no CUDA device is present");
  return std::unique_ptr<Engine>(new CudaEngine(source, options, device));
}

}  // namespace vtim
