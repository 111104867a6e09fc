// TileHashTable: open-addressing (linear probing) map from TileKey to a 32-bit value,
// in one flat array of slots so that it can be copied to the device and probed inside
// a kernel. Capacity is a power of two, kept at most half full; removal shifts the
// probe chain back (no tombstones), so lookups stay short after many evictions.
//
// Thread safety: none. Find() is const and may run concurrently with other Find()
// calls; Insert() and Erase() need exclusive access (the owner's lock).
#pragma once

#include <cstdint>
#include <vector>

#include "vtim/base/hostdev.h"
#include "vtim/tile/tile_key.h"

namespace vtim {

struct TileHashSlot {
  TileKey key{kEmptyTerrain, 0, 0};
  uint32_t value = 0;
  static constexpr uint32_t kEmptyTerrain = 0xffffffffu;  // no terrain has this id
};
static_assert(sizeof(TileHashSlot) == 16, "hash slots are 16 bytes");

constexpr uint32_t kTileHashMiss = 0xffffffffu;

// A read-only view of the slots, for host loops and kernels.
struct TileHashView {
  const TileHashSlot* slots = nullptr;
  uint32_t mask = 0;  // capacity - 1

  VTIM_HOSTDEV uint32_t Find(const TileKey& key) const {
    uint32_t i = uint32_t(HashTileKey(key)) & mask;
    for (uint32_t probes = 0; probes <= mask; ++probes) {
      const TileHashSlot& s = slots[i];
      if (s.key.terrain == TileHashSlot::kEmptyTerrain) return kTileHashMiss;
      if (s.key == key) return s.value;
      i = (i + 1) & mask;
    }
    return kTileHashMiss;
  }
};

class TileHashTable {
 public:
  // Room for at least `max_entries` keys at a load factor of at most 1/2.
  explicit TileHashTable(uint32_t max_entries = 16) { Reset(max_entries); }

  void Reset(uint32_t max_entries) {
    uint32_t cap = 16;
    while (cap < 2 * max_entries) cap *= 2;
    slots_.assign(cap, TileHashSlot{});
    size_ = 0;
  }
  void Clear() {
    for (TileHashSlot& s : slots_) s = TileHashSlot{};
    size_ = 0;
  }
  uint32_t size() const { return size_; }
  uint32_t capacity() const { return uint32_t(slots_.size()); }
  TileHashView view() const { return TileHashView{slots_.data(), capacity() - 1}; }
  uint32_t Find(const TileKey& key) const { return view().Find(key); }

  // Inserts key -> value if the key is absent; returns the value now stored for it.
  // Grows the table when it would pass half full.
  uint32_t Insert(const TileKey& key, uint32_t value) {
    if (2 * (size_ + 1) > capacity()) Grow();
    const uint32_t mask = capacity() - 1;
    uint32_t i = uint32_t(HashTileKey(key)) & mask;
    while (slots_[i].key.terrain != TileHashSlot::kEmptyTerrain) {
      if (slots_[i].key == key) return slots_[i].value;
      i = (i + 1) & mask;
    }
    slots_[i].key = key;
    slots_[i].value = value;
    ++size_;
    return value;
  }

  // Removes key if present; returns whether it was.
  bool Erase(const TileKey& key) {
    const uint32_t mask = capacity() - 1;
    uint32_t i = uint32_t(HashTileKey(key)) & mask;
    while (true) {
      if (slots_[i].key.terrain == TileHashSlot::kEmptyTerrain) return false;
      if (slots_[i].key == key) break;
      i = (i + 1) & mask;
    }
    // Backward-shift: move later members of the chain into the hole when their home
    // position does not lie cyclically in (hole, j].
    uint32_t hole = i, j = i;
    while (true) {
      j = (j + 1) & mask;
      if (slots_[j].key.terrain == TileHashSlot::kEmptyTerrain) break;
      const uint32_t home = uint32_t(HashTileKey(slots_[j].key)) & mask;
      const bool home_in_range = hole <= j ? (home > hole && home <= j) : (home > hole || home <= j);
      if (!home_in_range) {
        slots_[hole] = slots_[j];
        hole = j;
      }
    }
    slots_[hole] = TileHashSlot{};
    --size_;
    return true;
  }

 private:
  void Grow() {
    std::vector<TileHashSlot> old;
    old.swap(slots_);
    slots_.assign(old.size() * 2, TileHashSlot{});
    size_ = 0;
    for (const TileHashSlot& s : old) {
      if (s.key.terrain != TileHashSlot::kEmptyTerrain) Insert(s.key, s.value);
    }
  }

  std::vector<TileHashSlot> slots_;
  uint32_t size_ = 0;
};

}  // namespace vtim
