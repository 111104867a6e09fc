// The export command: a layer as a GeoTIFF (GDAL; one Float32 band, the terrain's
// CRS and a north-up geotransform in world m), or the layered soil density as VTK
// ImageData (.vti XML, for ParaView). Thread safety: none.
#pragma once

#include <string>

#include "layers.h"
#include "soil_view.h"
#include "surface.h"

namespace vtim::inspect {

// GDAL geotransform of a raster grid: x = t0 + col t1, y = t3 + row t5, row 0 north.
void GeoTransformOf(const RasterGrid& grid, double t[6]);

// Writes the raster; its rows go north to south. `crs` is "EPSG:<code>" (written as
// that CRS) or "LOCAL" (no CRS; *note says so). The band's description is the layer's
// name, its unit the layer's unit.
Status WriteGeoTiff(const std::string& path, const Raster& raster, const std::string& crs, const LayerSpec& spec,
                    const std::string& state, std::string* note);

enum class VtkEncoding { kAscii, kBase64 };

// Writes the density of every layer of the grid's columns (the column under each
// pixel centre) as point data of an ImageData: x and y the pixel centres (world m),
// z the layers' initial mid-depths as elevation below the undisturbed surface
// (negative, m; index 0 the deepest layer), spacing the mean initial layer
// thickness. Arrays "density" and "density_change", Float32, kg/m^3.
Status WriteVti(const std::string& path, const SoilView& view, SurfaceSampler* surface, const RasterGrid& grid,
                VtkEncoding encoding, std::string* note);

constexpr int64_t kMaxVtkValues = int64_t(1) << 26;  // points of one .vti

}  // namespace vtim::inspect
