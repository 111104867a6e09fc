// MakeEngine: the one place that chooses a backend. Built into vtim_engine, which
// links the CUDA backend where this build has one (VTIM_WITH_CUDA).
#include "vtim/cache/engine.h"
#include "vtim/cache/terrain_engine.h"

#ifdef VTIM_WITH_CUDA
#include "cuda_backend.h"
#endif

namespace vtim {

bool CudaBackendAvailable(std::string* device) {
#ifdef VTIM_WITH_CUDA
  return CudaDeviceAvailable(device);
#else
  (void)device;
  return false;
#endif
}

StatusOr<std::unique_ptr<Engine>> MakeEngine(Backend backend, TileSource* source, const EngineOptions& options,
                                             std::string* note) {
  VTIM_RETURN_IF_ERROR(options.Validate());
  auto engine = std::make_unique<TerrainEngine>(source, options);
  VTIM_RETURN_IF_ERROR(engine->ReserveCaches());
  if (backend == Backend::kCpu) return std::unique_ptr<Engine>(std::move(engine));
#ifdef VTIM_WITH_CUDA
  StatusOr<std::unique_ptr<StepBackend>> cuda = MakeCudaBackend(options, engine->surface_loader());
  if (cuda.ok()) {
    engine->UseBackend(std::move(cuda).value());
    return std::unique_ptr<Engine>(std::move(engine));
  }
  const Status why = cuda.status();
#else
  const Status why = Status::Unimplemented("this build has no CUDA backend (nvcc was not found)");
#endif
  if (backend == Backend::kCuda) return why;
  if (note) *note = "auto: " + why.message() + ", so the CPU serves";
  return std::unique_ptr<Engine>(std::move(engine));
}

}  // namespace vtim
