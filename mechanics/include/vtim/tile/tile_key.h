// TileKey: the address of a tile, (terrain, tile x, tile y), and its spatial hash.
// Tiles are the unit of storage, caching, paging and (later) locking. Plain data,
// usable on host and device.
#pragma once

#include <cstdint>

#include "vtim/base/hostdev.h"

namespace vtim {

struct TileKey {
  uint32_t terrain = 0;  // terrain id in the database (terrain.id)
  int32_t tx = 0;        // tile column, from the terrain's grid origin, east
  int32_t ty = 0;        // tile row, north
};
static_assert(sizeof(TileKey) == 12, "TileKey is 12 bytes: terrain, tx, ty");

VTIM_HOSTDEV VTIM_INLINE bool operator==(const TileKey& a, const TileKey& b) {
  return a.terrain == b.terrain && a.tx == b.tx && a.ty == b.ty;
}
VTIM_HOSTDEV VTIM_INLINE bool operator<(const TileKey& a, const TileKey& b) {
  if (a.terrain != b.terrain) return a.terrain < b.terrain;
  if (a.ty != b.ty) return a.ty < b.ty;
  return a.tx < b.tx;
}

// Packs a key into 64 bits: terrain in the top 16 bits, tx and ty in 24 bits each
// (two's complement). Exact for terrain < 65536 and |tx|, |ty| < 2^23; the hash
// table keys on the full TileKey, so packing is only used for hashing and sorting.
VTIM_HOSTDEV VTIM_INLINE uint64_t PackTileKey(const TileKey& k) {
  return (uint64_t(k.terrain & 0xffffu) << 48) | (uint64_t(uint32_t(k.ty) & 0xffffffu) << 24) |
         uint64_t(uint32_t(k.tx) & 0xffffffu);
}

// The spatial hash of a tile key (SplitMix64 finaliser over the packed key): spreads
// neighbouring tiles over the table so that open addressing probes stay short.
VTIM_HOSTDEV VTIM_INLINE uint64_t HashTileKey(const TileKey& k) {
  uint64_t z = PackTileKey(k) + 0x9e3779b97f4a7c15ull;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ull;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebull;
  return z ^ (z >> 31);
}

}  // namespace vtim
