// TileSource: where the cache pages tiles from. The SQLite store implements it
// (db/), and so does an in-memory source for synthetic terrains (cache/), so that the
// cache builds and tests without SQLite. No SQL or file types appear here.
//
// Thread safety: implementations allow concurrent calls from any thread.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/mechanics/soil_parameters.h"
#include "vtim/tile/nurbs_patch.h"
#include "vtim/tile/soil_tile.h"
#include "vtim/tile/surface_tile.h"
#include "vtim/tile/terrain_info.h"

namespace vtim {

constexpr const char* kPristineSnapshot = "pristine";  // every terrain's first snapshot

struct SnapshotInfo {
  std::string name;
  int64_t version = 0;      // the store's soil version the snapshot names
  std::string created_utc;
};

// A session's numbered step, kept with the soil state it leaves: the engine step
// `step` applied the client's step `sequence` of session `session`. Written in the
// same transaction as the tiles, so that after any stop or crash the source says
// which client steps its state holds (a retried step is then never applied twice).
struct StepTag {
  std::string session;
  uint64_t sequence = 0;  // >= 1
  uint64_t step = 0;      // the engine's step number
};

// An axis-aligned rectangle in a terrain's local coordinates, m.
struct LocalBox {
  double min_x = 0, min_y = 0, max_x = 0, max_y = 0;
};

// Bit (i, j) of a tile's filled-node mask of N cells a side (TileSource::ReadFilledNodes).
inline bool FilledNodeBit(const std::vector<uint8_t>& bits, int32_t cells, int32_t i, int32_t j) {
  const size_t b = size_t(j) * size_t(cells + 1) + size_t(i);
  return b / 8 < bits.size() && ((bits[b / 8] >> (b % 8)) & 1u) != 0;
}

class TileSource {
 public:
  virtual ~TileSource() = default;

  // Every terrain of the source, ordered by id.
  virtual Status ListTerrains(std::vector<TerrainInfo>* out) = 0;

  // The surface tile at `key`. NotFound when the source has no such tile; Corruption
  // (naming terrain and tile) when it fails its checks.
  virtual Status ReadSurfaceTile(const TileKey& key, SurfaceTile* out) = 0;

  // Which nodes of the surface tile at `key` were filled rather than measured: one bit
  // per node (i, j) in [0, N] x [0, N] of the tile's own nodes (N = tile_cells), bit
  // j * (N + 1) + i, least significant bit of each byte first (FilledNodeBit). Empty
  // when every node of the tile was measured. The default: every node measured.
  virtual Status ReadFilledNodes(const TileKey& key, std::vector<uint8_t>* bits) {
    (void)key;
    bits->clear();
    return Status::Ok();
  }

  // The OpenCRG road over the surface tile at `key` (road_block.h): the pieces of its
  // reference line and node heights that reach into the tile. Empty where no road is
  // (the default: none). Corruption when it fails its checks.
  virtual Status ReadRoadBlock(const TileKey& key, std::vector<float>* block) {
    (void)key;
    block->clear();
    return Status::Ok();
  }

  // The detail patches of `terrain` whose rectangle overlaps `box`, ordered by id.
  virtual Status FindPatches(uint32_t terrain, const LocalBox& box, std::vector<NurbsPatch>* out) = 0;

  // The soil state tile at `key` (soil-tile coordinates). NotFound where no load
  // has been yet; Corruption when it fails its checks.
  virtual Status ReadSoilTile(const TileKey& key, SoilTile* out) = 0;

  // Writes the tiles in one transaction, with `durable_step`, the step whose state
  // they complete: all of it is durable when it returns OK, none of it when it fails
  // (the sink side of the cache's write-back and checkpoints).
  // `tags`: the sessions' last numbered steps up to durable_step (each replaces the
  // session's earlier one), committed with the tiles.
  virtual Status WriteSoilTiles(const std::vector<const SoilTile*>& tiles, uint64_t durable_step,
                                const std::vector<StepTag>& tags) = 0;
  Status WriteSoilTiles(const std::vector<const SoilTile*>& tiles, uint64_t durable_step) {
    return WriteSoilTiles(tiles, durable_step, {});
  }
  // The last numbered step of `session` that the source holds; NotFound when none.
  virtual StatusOr<StepTag> LastStepTag(const std::string& session) = 0;
  // The durable_step of the last write (0 before the first): a restarted engine
  // numbers its steps on from it.
  virtual StatusOr<uint64_t> DurableStep() = 0;
  // Ok when a write can be tried now; the reason (FailedPrecondition) when it is
  // known to fail, e.g. a file that can only be read. Cheap; called before each step.
  virtual Status CheckWritable() { return Status::Ok(); }

  // The soil parameters of a terrain, indexed by Uscs code (kUscsCount entries).
  virtual Status ReadSoilClasses(uint32_t terrain, std::vector<SoilParameters>* out) = 0;

  // Snapshots of the soil state as stored: create one of the present state, list
  // them, or make one the present state again (the caller drops what it cached).
  virtual Status CreateSnapshot(uint32_t terrain, const std::string& name) = 0;
  virtual Status ListSnapshots(uint32_t terrain, std::vector<SnapshotInfo>* out) = 0;
  virtual Status ResetToSnapshot(uint32_t terrain, const std::string& name) = 0;

  // --- Soil tiles shared with other writers (docs/ARCHITECTURE.md, "Several
  // servers, one terrain"). A source that is not shared (the default) is its
  // writer's alone: every tile is owned, and the calls below are never needed. ---
  // Whether other writers (servers) write this source's soil tiles beside this one.
  // Then the engine claims a tile before a step writes it, reads a claimed tile
  // from the source (its last checkpoint), reads the tiles it does not own again
  // after a while, and numbers its steps from ReserveStepNumbers.
  virtual bool SharesSoilTiles() const { return false; }
  // Makes the soil tile this writer's until ReleaseTile or the writer's end: Ok where
  // it is (already, or now); FailedPrecondition where another writer owns it, with
  // *owner (where given) set to that writer's advertised name. REQUIRES: writable.
  virtual Status ClaimTile(const TileKey& key, std::string* owner = nullptr) {
    (void)key;
    if (owner) owner->clear();
    return Status::Ok();
  }
  // Gives a claimed tile back (write it first); Ok for a tile not claimed.
  virtual Status ReleaseTile(const TileKey& key) {
    (void)key;
    return Status::Ok();
  }
  // A block of step numbers [*first, *last] that no other writer of the source is
  // given, all above its durable step when the first writer shared it.
  // Unimplemented where the source is not shared.
  virtual Status ReserveStepNumbers(uint64_t* first, uint64_t* last) {
    (void)first;
    (void)last;
    return Status::Unimplemented("step numbers are reserved only from a shared source");
  }
};

}  // namespace vtim
