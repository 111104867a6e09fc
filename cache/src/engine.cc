#include "vtim/cache/engine.h"

#include "vtim/cache/cpu_engine.h"

namespace vtim {

StatusOr<std::unique_ptr<Engine>> MakeEngine(Backend backend, TileSource* source, const EngineOptions& options) {
  VTIM_RETURN_IF_ERROR(options.Validate());
  if (backend == Backend::kCuda) {
    // The CUDA engine lives in vtim_cuda (cache/cuda/), above this library; the
    // server makes it where the build has it.
    return Status::Unimplemented("the CUDA backend is not in this library; use MakeCudaEngine (cache/cuda)");
  }
  return std::unique_ptr<Engine>(new CpuEngine(source, options));
}

}  // namespace vtim
