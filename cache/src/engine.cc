#include "vtim/cache/engine.h"

#include "vtim/cache/cpu_engine.h"

namespace vtim {

StatusOr<std::unique_ptr<Engine>> MakeEngine(Backend backend, TileSource* source, const EngineOptions& options) {
  VTIM_RETURN_IF_ERROR(options.Validate());
  if (backend == Backend::kCuda) {
    return Status::Unimplemented("the CUDA backend is not part of this version; use --backend cpu or auto");
  }
  // kAuto: the CUDA backend does not exist yet, so the CPU serves.
  return std::unique_ptr<Engine>(new CpuEngine(source, options));
}

}  // namespace vtim
