// Soil-tile blobs as the store's soil_tile rows hold them (docs/STORE.md, "Soil-tile
// body"): DecodeSoilTile must refuse them or round-trip them. A format-1 blob (16-byte
// columns, phase_time at node byte 16) that decodes is upgraded: its format-2
// encoding must then round-trip.
#include <cstring>

#include "tile_fuzz.h"

namespace {

void Check(std::string_view blob) {
  using namespace vtim;
  auto decode = [&](std::string_view b, SoilTile* t) { return DecodeSoilTile(b, fuzz::ClaimedKey(b), t); };
  uint16_t format = 0;
  if (blob.size() >= 6) std::memcpy(&format, blob.data() + 4, 2);
  SoilTile tile;
  if (format != 1 || !decode(blob, &tile).ok()) {
    fuzz::CheckRoundTrip<SoilTile>(blob, decode, EncodeSoilTile, "DecodeSoilTile");
    return;
  }
  fuzz::CheckRoundTrip<SoilTile>(EncodeSoilTile(tile), decode, EncodeSoilTile, "DecodeSoilTile (a format-1 upgrade)");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace vtim;
  const std::string_view blob = fuzz::Bytes(data, size);
  Check(blob);
  Check(fuzz::WithRightCrc(blob));
  return 0;
}
