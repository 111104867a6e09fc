// What the three tile-blob targets share: the store hands a decoder the blob of a row
// and the row's key; a blob must either be refused (Corruption) or decode to a tile
// that the encoder turns back into exactly the same bytes. Each input is tried as it
// is (mostly refused by the CRC) and with its CRC made right, so that mutations reach
// the checks behind the checksum.
#pragma once

#include <cstring>
#include <string>

#include "fuzz_support.h"
#include "vtim/tile/tile_codec.h"

namespace vtim::fuzz {

// The key a blob claims (bytes 16..27), so that a blob stored under its own key is
// tried; a zero key when the blob is shorter than its header.
inline TileKey ClaimedKey(std::string_view blob) {
  TileKey k;
  if (blob.size() < kTileHeaderBytes) return k;
  std::memcpy(&k.tx, blob.data() + 16, 4);
  std::memcpy(&k.ty, blob.data() + 20, 4);
  std::memcpy(&k.terrain, blob.data() + 24, 4);
  return k;
}

// The blob with bytes 12..15 set to the CRC-32 of the block (those bytes zero).
inline std::string WithRightCrc(std::string_view blob) {
  std::string b(blob);
  if (b.size() < kTileHeaderBytes) return b;
  std::memset(b.data() + 12, 0, 4);
  const uint32_t crc = Crc32(b.data(), b.size());
  std::memcpy(b.data() + 12, &crc, 4);
  return b;
}

// Decode(blob) is refused as Corruption, or Encode(Decode(blob)) == blob.
template <typename Tile, typename Decode, typename Encode>
void CheckRoundTrip(std::string_view blob, Decode decode, Encode encode, const char* what) {
  Tile tile;
  const Status s = decode(blob, &tile);
  if (!s.ok()) {
    ExpectRefusal(s, {Status::Code::kCorruption}, what);
    return;
  }
  const std::string again = encode(tile);
  if (again != blob) {
    size_t at = 0;  // the first byte that differs, the CRC's aside (it differs with any other)
    while (at < again.size() && at < blob.size() && (again[at] == blob[at] || (at >= 12 && at < 16))) ++at;
    Fail(std::string(what) + ": a blob of " + std::to_string(blob.size()) + " bytes decoded, but encodes back to " +
         std::to_string(again.size()) + " bytes that differ from byte " + std::to_string(at));
  }
}

}  // namespace vtim::fuzz
