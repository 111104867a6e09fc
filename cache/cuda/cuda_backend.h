// CudaBackend: the stages of a step on the GPU. The surface tiles live in the device
// tile cache (queries and the tire's surface lookups); the tire contacts run in
// kernels; the soil's nodes stay on the device between steps, where each step
// gathers its regions from their tiles, computes stress, compaction, energy, shear
// and bulldozing in one pass, and commits them back into the tiles' slots. Nodes come
// back to the host for checkpoints, ReadRegion and when the device's soil slots are
// full. Same results as the CPU backend within float tolerance.
// Thread safety: as StepBackend.
#pragma once

#include <memory>
#include <string>

#include "vtim/cache/engine.h"
#include "vtim/cache/step_backend.h"
#include "vtim/cache/terrain_engine.h"

namespace vtim {

// The CUDA backend, or FailedPrecondition where no device is present. Its surface
// cache pages tiles in through `loader` (the engine's).
StatusOr<std::unique_ptr<StepBackend>> MakeCudaBackend(const EngineOptions& options, SurfaceLoader loader);

// True where a CUDA device can be used; its name into *name (soil_step_cuda.h).
bool CudaDeviceAvailable(std::string* name);

}  // namespace vtim
