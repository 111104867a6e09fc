// Surface-tile blobs as the store's surface_tile rows hold them (docs/STORE.md,
// "Surface-tile body"): DecodeSurfaceTile must refuse them or round-trip them.
#include "tile_fuzz.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace vtim;
  const std::string_view blob = fuzz::Bytes(data, size);
  auto decode = [&](std::string_view b, SurfaceTile* t) { return DecodeSurfaceTile(b, fuzz::ClaimedKey(b), t); };
  fuzz::CheckRoundTrip<SurfaceTile>(blob, decode, EncodeSurfaceTile, "DecodeSurfaceTile");
  fuzz::CheckRoundTrip<SurfaceTile>(fuzz::WithRightCrc(blob), decode, EncodeSurfaceTile, "DecodeSurfaceTile");
  return 0;
}
