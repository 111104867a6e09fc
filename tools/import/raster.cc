#include "raster.h"

#include <gdal.h>
#include <gdal_alg.h>
#include <gdal_priv.h>
#include <gdal_utils.h>
#include <ogr_spatialref.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <fstream>
#include <memory>
#include <sstream>

#include "progress.h"
#include "input_file.h"

namespace vtim::tools {

void RegisterGdalOnce() {
  static const bool once = [] {
    GDALAllRegister();
    CPLSetErrorHandler(CPLQuietErrorHandler);
    return true;
  }();
  (void)once;
}

Status WhyGdalCannotOpen(const std::string& path) {
  if (path.find(':') != std::string::npos) return Status::Ok();
  VSIStatBufL st;
  if (VSIStatL(path.c_str(), &st) != 0) return Status::NotFound(path + ": no such file");
  if (VSI_ISDIR(st.st_mode)) return Status::InvalidArgument(path + ": is a folder, not a file");
  return Status::Ok();
}

std::string LastGdalError() {
  const char* m = CPLGetLastErrorMsg();
  return m && *m ? m : "GDAL gave no reason";
}

namespace {

int ProgressCallback(double fraction, const char*, void* arg) {
  static_cast<Progress*>(arg)->Update(size_t(fraction * 1000));
  return TRUE;
}

}  // namespace

bool Raster::PixelOf(double x, double y, int* col, int* row) const {
  const double c = (x - transform[0]) / transform[1];
  const double r = (y - transform[3]) / transform[5];
  if (!(c >= 0 && r >= 0 && c < width && r < height)) return false;
  *col = int(c);
  *row = int(r);
  return true;
}

namespace {

// Band `band` of an open dataset, north-up, into a Raster named `path`.
StatusOr<Raster> ReadBand(GDALDataset* ds, const std::string& path, int band) {
  if (band < 1 || band > ds->GetRasterCount()) {
    return Status::InvalidArgument(path + ": has " + std::to_string(ds->GetRasterCount()) + " bands, no band " +
                                   std::to_string(band));
  }
  Raster r;
  r.path = path;
  r.width = ds->GetRasterXSize();
  r.height = ds->GetRasterYSize();
  if (ds->GetGeoTransform(r.transform.data()) != CE_None) {
    r.transform = {0, 1, 0, double(r.height), 0, -1};  // pixel units, north-up
  }
  if (r.transform[2] != 0 || r.transform[4] != 0) {
    return Status::InvalidArgument(path + ": the raster is rotated; warp it north-up first (gdalwarp)");
  }
  if (r.transform[5] > 0) {
    return Status::InvalidArgument(path + ": the raster is south-up; warp it north-up first (gdalwarp)");
  }
  if (const OGRSpatialReference* srs = ds->GetSpatialRef()) {
    const char* auth = srs->GetAuthorityName(nullptr);
    const char* code = srs->GetAuthorityCode(nullptr);
    if (auth && code && std::string(auth) == "EPSG") r.crs = std::string("EPSG:") + code;
  }
  GDALRasterBand* b = ds->GetRasterBand(band);
  int has = 0;
  const double nd = b->GetNoDataValue(&has);
  r.has_nodata = has != 0;
  r.nodata = nd;
  r.values.resize(size_t(r.width) * r.height);
  if (b->RasterIO(GF_Read, 0, 0, r.width, r.height, r.values.data(), r.width, r.height, GDT_Float64, 0, 0) !=
      CE_None) {
    return Status::IOError(path + ": reading band " + std::to_string(band) + ": " + LastGdalError());
  }
  return r;
}

StatusOr<std::unique_ptr<GDALDataset>> OpenRaster(const std::string& path) {
  RegisterGdalOnce();
  std::unique_ptr<GDALDataset> ds(GDALDataset::Open(path.c_str(), GDAL_OF_RASTER | GDAL_OF_READONLY));
  if (!ds) {
    VTIM_RETURN_IF_ERROR(WhyGdalCannotOpen(path));  // a missing file is no GDAL matter
    return Status::InvalidArgument(path + ": not a raster GDAL can read: " + LastGdalError());
  }
  return ds;
}

std::string CrsText(const OGRSpatialReference& srs) {
  const char* auth = srs.GetAuthorityName(nullptr);
  const char* code = srs.GetAuthorityCode(nullptr);
  const char* name = srs.GetName();
  std::string text = auth && code ? std::string(auth) + ":" + code : "a CRS without an EPSG code";
  if (name && *name) text += std::string(" (") + name + ")";
  return text;
}

}  // namespace

StatusOr<Raster> ReadRaster(const std::string& path, int band) {
  StatusOr<std::unique_ptr<GDALDataset>> ds = OpenRaster(path);
  if (!ds.ok()) return ds.status();
  return ReadBand(ds->get(), path, band);
}

Status CheckEpsg(const std::string& option, int code) {
  RegisterGdalOnce();
  OGRSpatialReference srs;
  if (code <= 0 || srs.importFromEPSG(code) != OGRERR_NONE) {
    return Status::InvalidArgument("--" + option + " " + std::to_string(code) + ": not an EPSG code PROJ knows");
  }
  return Status::Ok();
}

StatusOr<Raster> ReadDem(const std::string& path, int band, const DemCrsOptions& options, std::string* report) {
  for (auto [name, code] : {std::pair<const char*, int>{"epsg", options.epsg}, {"assign-epsg", options.assign_epsg},
                            {"target-epsg", options.target_epsg}}) {
    if (code != 0) VTIM_RETURN_IF_ERROR(CheckEpsg(name, code));
  }
  StatusOr<std::unique_ptr<GDALDataset>> opened = OpenRaster(path);
  if (!opened.ok()) return opened.status();
  GDALDataset* ds = opened->get();
  // The raster's CRS: the file's, the one assigned over it, or --epsg where it has none.
  OGRSpatialReference srs;
  srs.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  const OGRSpatialReference* own = ds->GetSpatialRef();
  if (options.assign_epsg != 0) {
    srs.importFromEPSG(options.assign_epsg);
  } else if (own) {
    srs = *own;
    srs.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
    if (options.epsg != 0) {
      OGRSpatialReference given;
      given.importFromEPSG(options.epsg);
      if (!srs.IsSame(&given)) {
        return Status::InvalidArgument("--epsg " + std::to_string(options.epsg) + " contradicts " + path +
                                       "'s own CRS, " + CrsText(srs) + "; give --assign-epsg " +
                                       std::to_string(options.epsg) + " if the file's CRS is wrong");
      }
    }
  } else if (options.epsg != 0) {
    srs.importFromEPSG(options.epsg);
  }
  const bool known = own || options.assign_epsg != 0 || options.epsg != 0;
  if (!known || !srs.IsGeographic()) {
    StatusOr<Raster> r = ReadBand(ds, path, band);
    if (r.ok() && options.assign_epsg != 0) r->crs = "EPSG:" + std::to_string(options.assign_epsg);
    return r;
  }
  // Degrees: warp to metres.
  std::array<double, 6> t{};
  if (ds->GetGeoTransform(t.data()) != CE_None) return Status::InvalidArgument(path + ": a geographic raster without a geotransform");
  const double lon = t[0] + 0.5 * ds->GetRasterXSize() * t[1], lat = t[3] + 0.5 * ds->GetRasterYSize() * t[5];
  if (!(std::isfinite(lon) && std::isfinite(lat) && std::fabs(lat) <= 90)) {
    return Status::InvalidArgument(path + ": its centre (" + std::to_string(lon) + ", " + std::to_string(lat) +
                                   ") is not a longitude and latitude in degrees");
  }
  const int zone = std::clamp(int(std::floor((lon + 180.0) / 6.0)) + 1, 1, 60);
  const int target = options.target_epsg != 0 ? options.target_epsg : (lat >= 0 ? 32600 : 32700) + zone;
  OGRSpatialReference to;
  to.importFromEPSG(target);
  if (to.IsGeographic()) {
    return Status::InvalidArgument("--target-epsg " + std::to_string(target) + " is geographic; name a projected CRS");
  }
  // Square pixels of about the source's size at its centre.
  constexpr double kMetresPerDegree = 111320.0;
  const double res = std::min(std::fabs(t[1]) * kMetresPerDegree * std::cos(lat * M_PI / 180.0),
                              std::fabs(t[5]) * kMetresPerDegree);
  char* src_wkt = nullptr;
  srs.exportToWkt(&src_wkt);
  const std::string source_wkt = src_wkt ? src_wkt : "";
  CPLFree(src_wkt);
  std::vector<std::string> args = {"-s_srs", source_wkt, "-t_srs", "EPSG:" + std::to_string(target), "-tr",
                                   std::to_string(res), std::to_string(res), "-r", "bilinear", "-of", "MEM",
                                   "-dstnodata", "nan"};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  GDALWarpAppOptions* warp = GDALWarpAppOptionsNew(argv.data(), nullptr);
  GDALDatasetH source = GDALDataset::ToHandle(ds);
  int failed = 0;
  std::unique_ptr<GDALDataset> warped(GDALDataset::FromHandle(GDALWarp("", nullptr, 1, &source, warp, &failed)));
  GDALWarpAppOptionsFree(warp);
  if (!warped || failed) return Status::InvalidArgument(path + ": warping it to EPSG:" + std::to_string(target) + " failed: " + LastGdalError());
  StatusOr<Raster> r = ReadBand(warped.get(), path, band);
  if (!r.ok()) return r.status();
  r->crs = "EPSG:" + std::to_string(target);
  std::ostringstream m;
  m.precision(4);
  m << "reprojected from " << CrsText(srs) << " (degrees) to " << CrsText(to) << ", " << res << " m pixels\n";
  *report += m.str();
  return r;
}

StatusOr<Raster> GridScatteredPoints(const std::string& path, double spacing) {
  if (!(std::isfinite(spacing) && spacing > 0)) return Status::InvalidArgument("--spacing must be > 0 m");
  std::ifstream in(path);
  if (!in) {
    VTIM_RETURN_IF_ERROR(WhyCannotRead(path));
    return Status::IOError(path + ": cannot be opened");
  }
  StatusOr<ScatteredPoints> points = ReadScatteredPoints(path, in);
  if (!points.ok()) return points.status();
  return GridPoints(path, *points, spacing);
}

StatusOr<ScatteredPoints> ReadScatteredPoints(const std::string& path, std::istream& in) {
  std::vector<double> xs, ys, zs;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    for (char& c : line) {
      if (c == ',' || c == ';' || c == '\t' || c == '\r') c = ' ';
    }
    std::istringstream fields(line);
    std::string a, b, c, extra;
    if (!(fields >> a)) continue;  // blank line
    fields >> b >> c;
    double v[3];
    const std::string* f[3] = {&a, &b, &c};
    bool numeric = !c.empty();
    for (int k = 0; k < 3 && numeric; ++k) {
      char* end = nullptr;
      v[k] = std::strtod(f[k]->c_str(), &end);
      numeric = end && *end == '\0' && !f[k]->empty();
    }
    if (!numeric) {
      if (xs.empty() && number == 1) continue;  // a header line
      return Status::InvalidArgument(path + ":" + std::to_string(number) + ": expected three numbers x, y, z, found '" +
                                     line + "'");
    }
    if (fields >> extra) {
      return Status::InvalidArgument(path + ":" + std::to_string(number) + ": more than three values");
    }
    if (!std::isfinite(v[0]) || !std::isfinite(v[1]) || !std::isfinite(v[2])) {
      return Status::InvalidArgument(path + ":" + std::to_string(number) + ": values must be finite");
    }
    xs.push_back(v[0]);
    ys.push_back(v[1]);
    zs.push_back(v[2]);
  }
  // Points at the same (x, y) break the triangulation: keep one, at their mean height.
  {
    std::vector<size_t> order(xs.size());
    for (size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return xs[a] < xs[b] || (xs[a] == xs[b] && ys[a] < ys[b]); });
    std::vector<double> ux, uy, uz;
    for (size_t k = 0; k < order.size();) {
      size_t e = k;
      double sum = 0;
      while (e < order.size() && xs[order[e]] == xs[order[k]] && ys[order[e]] == ys[order[k]]) sum += zs[order[e++]];
      ux.push_back(xs[order[k]]);
      uy.push_back(ys[order[k]]);
      uz.push_back(sum / double(e - k));
      k = e;
    }
    xs.swap(ux);
    ys.swap(uy);
    zs.swap(uz);
  }
  ScatteredPoints points;
  points.x = std::move(xs);
  points.y = std::move(ys);
  points.z = std::move(zs);
  return points;
}

StatusOr<Raster> GridPoints(const std::string& path, const ScatteredPoints& points, double spacing) {
  RegisterGdalOnce();
  if (!(std::isfinite(spacing) && spacing > 0)) return Status::InvalidArgument("--spacing must be > 0 m");
  const std::vector<double>& xs = points.x;
  const std::vector<double>& ys = points.y;
  const std::vector<double>& zs = points.z;
  if (xs.size() < 3) return Status::InvalidArgument(path + ": needs at least 3 points, has " + std::to_string(xs.size()));
  double x0 = xs[0], x1 = xs[0], y0 = ys[0], y1 = ys[0];
  for (size_t i = 0; i < xs.size(); ++i) {
    x0 = std::min(x0, xs[i]);
    x1 = std::max(x1, xs[i]);
    y0 = std::min(y0, ys[i]);
    y1 = std::max(y1, ys[i]);
  }
  const double nxd = std::floor((x1 - x0) / spacing) + 1, nyd = std::floor((y1 - y0) / spacing) + 1;
  if (nxd < 2 || nyd < 2) return Status::InvalidArgument(path + ": the points span less than one --spacing");
  if (nxd * nyd > 4e8) return Status::InvalidArgument(path + ": the grid would have more than 4e8 nodes");
  const int nx = int(nxd), ny = int(nyd);
  GDALGridLinearOptions options{};
  options.nSizeOfStructure = sizeof(options);
  options.dfRadius = -1;  // outside the hull: the nearest point, at any distance
  options.dfNoDataValue = 0;
  std::vector<float> grid(size_t(nx) * ny);
  Progress progress("gridding " + std::to_string(xs.size()) + " points", 1000);
  // GDAL places pixel i at x_min + (i + 0.5) dx: widen by half a spacing so pixels are nodes.
  const CPLErr err = GDALGridCreate(GGA_Linear, &options, GUInt32(xs.size()), xs.data(), ys.data(), zs.data(),
                                    x0 - 0.5 * spacing, x0 + (nx - 0.5) * spacing, y0 - 0.5 * spacing,
                                    y0 + (ny - 0.5) * spacing, GUInt32(nx), GUInt32(ny), GDT_Float32, grid.data(),
                                    ProgressCallback, &progress);
  progress.Finish();
  if (err != CE_None) return Status::InvalidArgument(path + ": gridding failed: " + LastGdalError());
  Raster r;
  r.path = path;
  r.width = nx;
  r.height = ny;
  // Row 0 of GDAL's grid is the south row; a Raster's row 0 is north.
  r.transform = {x0 - 0.5 * spacing, spacing, 0, y0 + (ny - 0.5) * spacing, 0, -spacing};
  r.values.resize(grid.size());
  for (int row = 0; row < ny; ++row) {
    for (int col = 0; col < nx; ++col) r.values[size_t(row) * nx + col] = grid[size_t(ny - 1 - row) * nx + col];
  }
  return r;
}

}  // namespace vtim::tools
