// CudaEngine: the engine with the surface tiles and the soil's nodes resident on the
// GPU: queries are answered by the device tile cache, and the soil's vertical step
// (gathering the regions from their tiles, stress superposition, compaction, energy)
// runs there on nodes that stay between steps (they come back to the host for
// checkpoints, ReadRegion and when the device's soil slots are full). The tire, shear
// and bulldozing run on the host. Same interface, same results within float
// tolerance. Thread safety: as CpuEngine.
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
