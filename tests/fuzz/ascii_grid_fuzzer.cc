// DEM rasters of `vtim-import dem`, through GDAL's ESRI ASCII grid driver only (the
// others are left out: GDAL's own decoders are not what this target looks for, and
// they are slow): the bytes become a file in GDAL's /vsimem/, ReadRaster must read it
// or refuse it, and RastersFromDem must turn what it read into finite heights on a
// grid of the raster's size, or refuse it.
#include <gdal_priv.h>

#include <cmath>
#include <cstring>
#include <vector>

#include "fuzz_support.h"
#include "raster.h"
#include "terrain_import.h"

namespace {

// Registers GDAL as vtim-import does, then deregisters every driver but AAIGrid. The
// others stay reachable from `parked`, never freed (destroying one at this point
// crashes GDAL 3.6).
bool KeepOnlyAsciiGrid() {
  static auto* parked = new std::vector<GDALDriver*>();
  vtim::tools::RegisterGdalOnce();
  GDALDriverManager* m = GetGDALDriverManager();
  for (int i = m->GetDriverCount() - 1; i >= 0; --i) {
    GDALDriver* d = m->GetDriver(i);
    if (std::strcmp(d->GetDescription(), "AAIGrid") == 0) continue;
    m->DeregisterDriver(d);
    parked->push_back(d);
  }
  return m->GetDriverCount() == 1;
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  using namespace vtim;
  static const bool only_ascii = KeepOnlyAsciiGrid();
  if (!only_ascii) fuzz::Fail("GDAL has no AAIGrid driver");
  const char* path = "/vsimem/fuzz.asc";
  VSILFILE* f = VSIFileFromMemBuffer(path, const_cast<GByte*>(data), vsi_l_offset(size), FALSE);
  if (!f) fuzz::Fail("VSIFileFromMemBuffer failed");
  VSIFCloseL(f);
  StatusOr<tools::Raster> raster = tools::ReadRaster(path);
  VSIUnlink(path);
  if (!raster.ok()) {
    fuzz::ExpectRefusal(raster.status(), {Status::Code::kInvalidArgument, Status::Code::kIOError}, "ReadRaster");
    return 0;
  }
  if (raster->width < 1 || raster->height < 1 ||
      raster->values.size() != size_t(raster->width) * size_t(raster->height)) {
    fuzz::Fail("ReadRaster: values that do not match the raster's size");
  }
  TerrainInfo info;
  std::string report;
  StatusOr<TerrainRasters> r = tools::RastersFromDem(*raster, &info, &report);
  if (!r.ok()) {
    fuzz::ExpectRefusal(r.status(), {Status::Code::kInvalidArgument}, "RastersFromDem");
    return 0;
  }
  const TerrainGrid& g = info.grid;
  if (g.nodes_x != raster->width || g.nodes_y != raster->height ||
      r->height.size() != size_t(g.nodes_x) * size_t(g.nodes_y)) {
    fuzz::Fail("RastersFromDem: rasters that do not match the DEM");
  }
  if (!(std::isfinite(g.spacing) && g.spacing > 0 && std::isfinite(g.origin_x) && std::isfinite(g.origin_y) &&
        std::isfinite(g.z_reference))) {
    fuzz::Fail("RastersFromDem: a grid whose spacing, origin or z_reference is not finite");
  }
  for (float h : r->height) {
    if (!std::isfinite(h)) fuzz::Fail("RastersFromDem: a height that is not finite");
  }
  return 0;
}
