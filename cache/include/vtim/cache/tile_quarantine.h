// TileQuarantine: the stored tiles whose payload failed its checks (checksum, size,
// key, soil grid), so that the engine neither reads them again nor overwrites them.
// A query or step that needs a quarantined tile is refused with Corruption naming the
// terrain and the tile; the rest of the terrain is served as before. A soil tile
// leaves the quarantine when ResetToSnapshot replaces its terrain's soil state.
// Kept in memory only: a restarted server finds a bad tile again on its first read.
//
// Thread-safe: mu_ guards the entries; every method may be called from any thread.
#pragma once

#include <atomic>
#include <cstdint>
#include <map>
#include <mutex>
#include <string>
#include <tuple>
#include <vector>

#include "vtim/base/status.h"
#include "vtim/tile/tile_key.h"

namespace vtim {

class TileQuarantine {
 public:
  enum class Kind { kSurface, kSoil };
  struct Entry {
    Kind kind = Kind::kSoil;
    TileKey key;
    std::string terrain;  // the terrain's name
    std::string reason;   // the failed check, as first reported
  };

  // Records the tile (the first time, with a line on stderr) and returns the status
  // to report: Corruption with the cause's message, marked as quarantined.
  Status Add(Kind kind, const TileKey& key, const std::string& terrain, const Status& cause);
  // Corruption naming the tile and its first failure when it is quarantined, else Ok.
  Status Check(Kind kind, const TileKey& key) const;
  // Releases the soil tiles of a terrain (its soil state was replaced by a reset).
  void ReleaseSoil(uint32_t terrain);
  std::vector<Entry> List() const;

  static const char* KindName(Kind kind) { return kind == Kind::kSoil ? "soil" : "surface"; }

 private:
  using Id = std::tuple<int, uint32_t, int32_t, int32_t>;  // kind, terrain, tx, ty
  static Id IdOf(Kind kind, const TileKey& key) { return {int(kind), key.terrain, key.tx, key.ty}; }

  mutable std::mutex mu_;
  std::map<Id, Entry> entries_;      // GUARDED_BY(mu_)
  std::atomic<size_t> count_{0};     // entries_.size(), read without the lock
};

}  // namespace vtim
