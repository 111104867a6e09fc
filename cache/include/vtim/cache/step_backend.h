// StepBackend: where the stages of a step run. The engine (TerrainEngine) owns the
// terrains, the soil tiles, their durability and the order of a step's stages; a
// backend computes the stages and returns what each computed:
//   surface      the undisturbed surface at points (the backend's tile cache)
//   tire         every wheel's element contacts (Eqs. 1-2, Janosi at the contact)
//   gather       a region's nodes from their tiles, to wherever the backend keeps them
//   vertical     stress, compaction and energy of every node of every region
//   contacts     shear and bulldozing at every contact of every region
//   commit       the stepped nodes back into their tiles (only once every stage of
//                the step succeeded)
//   fetch, drop  the host's copy of a tile's nodes made current, or forgotten
// CpuBackend (cpu_backend.h) runs them on a thread pool; CudaBackend (cache/cuda/)
// on the GPU, with the nodes resident there.
//
// Thread safety: the engine calls the soil stages (gather, vertical, contacts,
// commit) one step at a time (its step lock). Gather, commit and drop run under the
// engine's soil lock; vertical and contacts run without it, while queries may call
// the surface stage and ReadRegion may call fetch. A backend makes those safe.
#pragma once

#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/mechanics/soil_step.h"
#include "vtim/mechanics/tire.h"
#include "vtim/tile/soil_tile.h"
#include "vtim/tile/terrain_grid.h"

namespace vtim {

struct CacheStats;

// One soil tile the engine holds (REQUIRES: the engine's soil lock to change it).
struct SoilEntry {
  SoilTile tile;
  bool exists = false;  // false: no soil state there (not in the source either)
  bool dirty = false;   // changed since it was last written to the source
  // The engine's change count when the tile last changed (unique across entries): a
  // checkpoint written without the soil lock clears `dirty` only where it is still
  // the generation it copied.
  uint64_t generation = 0;
  // The nodes' present values are the backend's (the device's copy); tile.nodes is
  // older, and `sinkage` holds each column's compaction sinkage. FetchNodes brings
  // them back before anything reads them on the host.
  bool nodes_elsewhere = false;
  std::vector<float> sinkage;  // [columns^2]: always where nodes_elsewhere; where not,
                               // empty or the sinkage of tile.nodes (kept for queries)
  uint64_t last_use = 0;
  // When it was read from the source (a tile owned by another server is read again
  // after EngineOptions::shared_refresh_s).
  std::chrono::steady_clock::time_point read_at{};
};

// Fills the entry's sinkage from its host nodes where it has none (h0: the layers'
// initial thickness); steps keep it current after that.
void KeepSinkage(SoilEntry* e, const float* h0);

// A soil region of one step: whole soil columns [I0, I1] x [J0, J1] and the loads in it.
struct StepPlan {
  std::vector<size_t> loads;
  int32_t I0 = 0, I1 = 0, J0 = 0, J1 = 0;
};

// One region's columns copied out of their tiles, stepped, and copied back.
struct RegionBuffers {
  StepPlan plan;
  int32_t nx = 0, ny = 0, layers = 0, C = 1;
  std::vector<float> thickness;    // [layers] initial thickness H0, m
  std::vector<SoilEntry*> tiles;   // row by row of tiles over the plan
  std::vector<SoilNode> nodes;     // the host's copy; empty where the backend keeps them
  std::vector<SoilColumn> columns;
  std::vector<uint8_t> classes;
  // Calls f(region index, entry, index in the tile) for every column of the region.
  template <typename F>
  void ForEachEntry(F&& f) {
    const int32_t tiles_x = plan.I1 / C - plan.I0 / C + 1;
    for (int32_t j = 0; j < ny; ++j) {
      for (int32_t i = 0; i < nx; ++i) {
        const int32_t I = plan.I0 + i, J = plan.J0 + j;
        SoilEntry* e = tiles[size_t(J / C - plan.J0 / C) * size_t(tiles_x) + size_t(I / C - plan.I0 / C)];
        f(size_t(j) * size_t(nx) + size_t(i), e, size_t(J % C) * size_t(C) + size_t(I % C));
      }
    }
  }
  // Calls f(region index, tile, index in the tile) for every column of the region.
  template <typename F>
  void ForEach(F&& f) {
    ForEachEntry([&](size_t r, SoilEntry* e, size_t c) { f(r, e->tile, c); });
  }
};

// What the soil stages computed for one region.
struct RegionStep {
  VerticalResult vertical;          // the vertical stage's sums and column sinkage
  std::vector<LoadResponse> loads;  // by the region's loads: vertical_energy (vertical),
                                    // shear_force, bulldozing_force, horizontal_energy (contacts)
  double bulldozed_volume = 0;      // m^3 the contacts moved into berms
};

// The stage's inputs for every region of one step.
struct SoilStepInput {
  std::vector<RegionBuffers>* regions = nullptr;
  // views[r]: region r's columns (the host's, in its buffers), classes, constants
  // and layers; nodes where the host keeps them, else null; column_sinkage is set
  // by the engine from the vertical stage's result before the contacts.
  std::vector<SoilRegionView>* views = nullptr;
  const std::vector<std::vector<SurfaceLoad>>* loads = nullptr;  // [region] its loads
  float dt = 0;
  SoilStepOptions options;
  uint64_t attempt = 0;  // the step's attempt number: which tiles it uses
};

// The undisturbed surface at local points (SurfaceQuery's outputs): where base is
// given, z_reference + height and the slopes; where rci or uscs is given, the cell's
// value. Every output has n entries.
struct SurfacePoints {
  const double* lx = nullptr;
  const double* ly = nullptr;
  size_t n = 0;
  double* base = nullptr;
  float* slope_x = nullptr;
  float* slope_y = nullptr;
  float* rci = nullptr;
  uint8_t* uscs = nullptr;
};

class StepBackend {
 public:
  virtual ~StepBackend() = default;
  virtual std::string name() const = 0;

  // The surface at the points (REQUIRES: inside the grid's extent). Returns true
  // when answered; false when the engine's host tile cache must answer (the CPU
  // backend always; the CUDA one for a batch over half its device pool).
  virtual StatusOr<bool> EvaluateSurface(const TerrainGrid& grid, const SurfacePoints& points) = 0;

  // out[w][k]: TireContacts' contact of jobs[w]'s candidate k.
  virtual Status TireContacts(const std::vector<TireContactJob>& jobs, float dt,
                              std::vector<std::vector<ElementContact>>* out) = 0;

  // The nodes of the region's tiles, to where the backend steps them (after the
  // engine filled its entries, columns and classes). REQUIRES: soil lock held.
  virtual Status GatherNodes(uint64_t attempt, RegionBuffers* region) = 0;
  // The vertical stage of every region into out[r] (vertical, loads' vertical_energy).
  // Changes no tile. REQUIRES: CheckRegion ok for host views, ValidateLoads ok.
  virtual Status StepVertical(const SoilStepInput& in, std::vector<RegionStep>* out) = 0;
  // The contact stage of every region, on its views (column_sinkage set): the
  // regions' columns in their buffers, out[r]'s contact fields and bulldozed volume.
  // A backend whose vertical pass ran the contacts too (the CUDA backend's resident
  // soil: one device pass) filled them there, and this hands nothing more over.
  virtual Status StepContacts(const SoilStepInput& in, std::vector<RegionStep>* out) = 0;
  // Writes the stepped nodes into their tiles, once every stage of the step has
  // succeeded (the engine then writes the columns and each column's kept sinkage).
  // REQUIRES: soil lock held.
  virtual Status CommitNodes(std::vector<RegionBuffers>& regions) = 0;
  // Makes the entries' tile.nodes current (nodes_elsewhere false). REQUIRES: soil lock.
  virtual Status FetchNodes(const std::vector<SoilEntry*>& entries) = 0;
  // The entry is about to be forgotten (eviction, reset). REQUIRES: soil lock held.
  virtual void DropNodes(SoilEntry* entry) = 0;

  // The backend's own counters into *stats (its surface cache, its device soil).
  virtual void AddStats(CacheStats* stats) const = 0;
};

}  // namespace vtim
