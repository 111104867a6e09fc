// Copying terrains whole between stores (vtim-import copy): SQLite to PostgreSQL and
// back, or between two files. Every row a terrain has is carried: the terrain and its
// grid, soil grid, layers and classes, surface tiles and every version of its soil
// tiles byte for byte (payloads and their checksums are not re-encoded), the
// filled-node masks, NURBS patches, snapshots, the present soil version, the session
// records and the sessions' step tags. A terrain
// that gets another id in the destination has its payloads re-keyed: their terrain
// field and CRC are rewritten, nothing else.
//
// The copy is one transaction in the destination, and is verified before it
// commits: every payload the destination holds decodes (magic, version, checksum),
// and a digest of everything copied, read back from the destination, equals the
// digest read from the source then. Otherwise nothing is written.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "vtim/db/store.h"

namespace vtim::tools {

// What one terrain's copy carried, and its digest (FNV-1a, 64 bit, over the rows in
// a fixed order; see TerrainDigest).
struct TerrainCopy {
  std::string name;
  uint32_t from_id = 0, to_id = 0;
  int64_t surface_tiles = 0, soil_rows = 0, filled_tiles = 0, road_blocks = 0, patches = 0, snapshots = 0,
          sessions = 0;
  uint64_t digest = 0;
};

// The digest of a terrain's content as stored, without ids (the terrain's, the
// patches' and the payloads' terrain field and CRC), so that a copy with a new id has
// its source's digest; counts the rows into *counts when given.
StatusOr<uint64_t> TerrainDigest(Store* store, uint32_t terrain, TerrainCopy* counts = nullptr);

// Copies the terrains named (every terrain of `from` when empty) into `to`, in one
// transaction of `to`, verified as above. AlreadyExists where `to` has a terrain of
// the same name; nothing is written then. The sessions' step tags go with the
// terrains (every tag when every terrain is copied, else those of the sessions
// recorded on the terrains copied; a tag `to` has for the same session is replaced)
// and are read back before the commit; *tags_copied lists them when given.
Status CopyTerrains(Store* from, Store* to, const std::vector<std::string>& names, std::vector<TerrainCopy>* out,
                    std::vector<StepTag>* tags_copied = nullptr);

// vtim-import copy --from SRC --to DST [--terrain NAME]: opens SRC read-only and DST
// (made where missing), copies, and says what it copied into *report.
Status RunCopy(const std::string& from, const std::string& to, const std::vector<std::string>& names,
               std::string* report);

}  // namespace vtim::tools
