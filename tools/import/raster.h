// Reading rasters and scattered points for import, through GDAL. Every error names
// the file and, where there is one, the line or the pixel.
#pragma once

#include <array>
#include <cmath>
#include <istream>
#include <string>
#include <vector>

#include "vtim/base/status.h"

namespace vtim::tools {

// One band of a north-up raster, in memory.
struct Raster {
  std::string path;
  int width = 0, height = 0;          // pixels
  std::array<double, 6> transform{};  // GDAL geotransform: x = t0 + col*t1, y = t3 + row*t5
  bool has_nodata = false;
  double nodata = 0;
  std::vector<double> values;         // row-major, row 0 north
  std::string crs = "LOCAL";          // "EPSG:<code>" when the file says so

  double At(int col, int row) const { return values[size_t(row) * width + col]; }
  bool IsNodata(double v) const { return !std::isfinite(v) || (has_nodata && v == nodata); }
  // The pixel holding world (x, y), or false when it is outside.
  bool PixelOf(double x, double y, int* col, int* row) const;
};

// Registers GDAL's drivers, once per process, and routes GDAL's messages to
// LastGdalError() instead of standard error.
void RegisterGdalOnce();
// The message of GDAL's last error, or "GDAL gave no reason".
std::string LastGdalError();
// Why GDAL could not open `path`, where that is about the file and not its format:
// "PATH: no such file" (GDAL's own file systems, /vsimem/ too), "is a folder"; OK
// otherwise, and for dataset names that are no file (those with a ':').
Status WhyGdalCannotOpen(const std::string& path);

// Reads band `band` (1-based) of any raster GDAL opens. Refuses rotated rasters.
StatusOr<Raster> ReadRaster(const std::string& path, int band = 1);

// How a DEM's coordinates become the terrain's metres.
struct DemCrsOptions {
  int epsg = 0;         // --epsg: the CRS where the file names none (it must agree with one it names)
  int assign_epsg = 0;  // --assign-epsg: the file's CRS is wrong; this one is right
  int target_epsg = 0;  // --target-epsg: the projected CRS a geographic DEM is warped to
                        // (0: the UTM zone of its centre)
};

// A DEM for a terrain: band `band` in a projected CRS, in metres. A raster in
// geographic degrees (EPSG:4326, ...) is warped (bilinear, square pixels of about its
// own size) to options.target_epsg or the UTM zone of its centre, and *report says
// so; degrees are never taken for metres. Every EPSG code is checked with PROJ; a
// --epsg that contradicts the file's own CRS is refused (naming both and
// --assign-epsg).
StatusOr<Raster> ReadDem(const std::string& path, int band, const DemCrsOptions& options, std::string* report);

// InvalidArgument naming `option` unless PROJ knows EPSG:code.
Status CheckEpsg(const std::string& option, int code);

// Scattered points x,y,z from a CSV file (comma, semicolon or blank separated; an
// optional header line; '#' comments), gridded by linear interpolation over their
// Delaunay triangulation (nearest point outside the hull) onto nodes spaced `spacing`
// apart from the points' south-west corner. The result's pixels are the nodes.
StatusOr<Raster> GridScatteredPoints(const std::string& path, double spacing);

// The two halves of GridScatteredPoints. ReadScatteredPoints parses the text of
// `path` (errors name path:line) and keeps one point per (x, y), at the mean height
// of the points there; GridPoints grids them (at least 3) as above.
struct ScatteredPoints {
  std::vector<double> x, y, z;  // m, finite
};
StatusOr<ScatteredPoints> ReadScatteredPoints(const std::string& path, std::istream& in);
StatusOr<Raster> GridPoints(const std::string& path, const ScatteredPoints& points, double spacing);

}  // namespace vtim::tools
