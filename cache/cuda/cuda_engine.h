// CudaEngine: the engine with the soil's vertical step (stress superposition,
// compaction, energy) on the GPU; the tile cache, the tire and the horizontal step
// are the CPU engine's for now (the resident device cache is issue 5's next part).
// Same interface, same results within float tolerance. Thread safety: as CpuEngine.
#pragma once

#include <memory>

#include "vtim/cache/cpu_engine.h"

namespace vtim {

// The CUDA engine, or Unimplemented/FailedPrecondition when this build has no CUDA
// or no device is present (the message says which).
StatusOr<std::unique_ptr<Engine>> MakeCudaEngine(TileSource* source, const EngineOptions& options);

// Whether the CUDA engine can run here (built with CUDA and a device present).
bool CudaEngineAvailable(std::string* device_name);

}  // namespace vtim
