// NURBS detail-patch blobs as the store's nurbs_patch rows hold them (docs/STORE.md,
// "NURBS-patch body"): DecodeNurbsPatch must refuse them or round-trip them, and a
// patch it accepts must pass ValidateNurbsPatch (the device evaluates it unchecked).
#include "tile_fuzz.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace vtim;
  const std::string_view blob = fuzz::Bytes(data, size);
  auto decode = [](std::string_view b, NurbsPatch* p) {
    Status s = DecodeNurbsPatch(b, 42, p);
    if (s.ok() && !ValidateNurbsPatch(*p).ok()) fuzz::Fail("DecodeNurbsPatch accepted an invalid patch");
    return s;
  };
  fuzz::CheckRoundTrip<NurbsPatch>(blob, decode, EncodeNurbsPatch, "DecodeNurbsPatch");
  fuzz::CheckRoundTrip<NurbsPatch>(fuzz::WithRightCrc(blob), decode, EncodeNurbsPatch, "DecodeNurbsPatch");
  return 0;
}
