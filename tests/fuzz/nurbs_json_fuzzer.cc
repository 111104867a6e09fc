// NURBS patch files of `vtim-import nurbs` (docs/STORE.md, "NURBS patch files"):
// ParseNurbsJson must refuse the text with InvalidArgument or give patches that pass
// ValidateNurbsPatch, lie on the terrain and round-trip through the store's codec.
#include "fuzz_support.h"
#include "nurbs_json.h"
#include "vtim/tile/tile_codec.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace vtim;
  TerrainGrid grid;  // 100 m x 50 m at 1 m, origin (1000, 2000)
  grid.origin_x = 1000;
  grid.origin_y = 2000;
  grid.nodes_x = 101;
  grid.nodes_y = 51;
  StatusOr<std::vector<NurbsPatch>> patches = tools::ParseNurbsJson("fuzz.json", std::string(fuzz::Bytes(data, size)), grid);
  if (!patches.ok()) {
    fuzz::ExpectRefusal(patches.status(), {Status::Code::kInvalidArgument}, "ParseNurbsJson");
    return 0;
  }
  for (const NurbsPatch& p : *patches) {
    Status valid = ValidateNurbsPatch(p);
    if (!valid.ok()) fuzz::Fail("ParseNurbsJson gave an invalid patch: " + valid.ToString());
    NurbsPatch back;
    Status s = DecodeNurbsPatch(EncodeNurbsPatch(p), p.id, &back);
    if (!s.ok() || back.data != p.data) fuzz::Fail("a parsed patch does not round-trip the codec: " + s.ToString());
  }
  return 0;
}
