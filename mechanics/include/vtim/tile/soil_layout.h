// The layered soil state's fixed-size records, shared by the mechanics (which update
// them), the soil tiles of the store and the cache (which keep and move them), and
// the device (one copy). Plain data; docs/STORE.md and docs/MODEL.md give the fields.
#pragma once

#include <cstdint>

namespace vtim {

enum SoilPhase : uint32_t {
  kPhaseRest = 0,         // never compressed, or settled
  kPhaseCompression = 1,  // density rising toward the equilibrium density
  kPhaseRebound = 2,      // compression ended; density falling toward the rebound target
};

struct SoilNode {
  float density = 0;          // 0: dry bulk density rho, kg/m^3
  float initial_density = 0;  // 4: rho0 when the column was created (Eq. 8)
  float peak_density = 0;     // 8: the largest density reached: sets the preconsolidation stress
  float phase_density = 0;    // 12: compression: density when it began; rebound: the target
  float density_residual = 0; // 16: kg/m^3 of density below float32's resolution at `density`
                              //     (the true density is density + density_residual; format 2)
  float energy = 0;           // 20: J spent compressing this node, accumulated (Eq. 9)
  float power = 0;            // 24: W in the last step (Eq. 10)
  uint32_t phase = kPhaseRest;  // 28: SoilPhase
};
static_assert(sizeof(SoilNode) == 32, "SoilNode is 32 bytes");

struct SoilColumn {
  float removed = 0;             // 0: m of soil pushed out of this column by bulldozing
  float berm = 0;                // 4: m of soil deposited on this column by bulldozing
  float shear_displacement = 0;  // 8: m, the largest Janosi shear displacement a contact here reached
  float horizontal_energy = 0;   // 12: J spent shearing and bulldozing here, accumulated
  // 16: kg/m^2 of soil bulldozing heaped here (+) or cut from here (-), net: the column's
  // soil is its layers' mass (initial_density x H0 each, fixed) plus this. The cut soil
  // leaves at the density of the rut wall's top layer and the heap keeps it, so the
  // terrain's mass is conserved (format 2).
  float bulldozed_mass = 0;
};
static_assert(sizeof(SoilColumn) == 20, "SoilColumn is 20 bytes");

}  // namespace vtim
