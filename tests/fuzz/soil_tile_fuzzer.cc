// Soil-tile blobs as the store's soil_tile rows hold them (docs/STORE.md, "Soil-tile
// body"): DecodeSoilTile must refuse them or round-trip them.
#include "tile_fuzz.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace vtim;
  const std::string_view blob = fuzz::Bytes(data, size);
  auto decode = [&](std::string_view b, SoilTile* t) { return DecodeSoilTile(b, fuzz::ClaimedKey(b), t); };
  fuzz::CheckRoundTrip<SoilTile>(blob, decode, EncodeSoilTile, "DecodeSoilTile");
  fuzz::CheckRoundTrip<SoilTile>(fuzz::WithRightCrc(blob), decode, EncodeSoilTile, "DecodeSoilTile");
  return 0;
}
