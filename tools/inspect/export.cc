#include "export.h"

#include <gdal_priv.h>
#include <ogr_spatialref.h>

#include <bit>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <memory>

namespace vtim::inspect {
namespace {

static_assert(std::endian::native == std::endian::little, "the .vti header says LittleEndian");

std::string Base64(const std::vector<uint8_t>& bytes) {
  static const char* kAlphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
  std::string out;
  out.reserve((bytes.size() + 2) / 3 * 4);
  for (size_t i = 0; i < bytes.size(); i += 3) {
    const uint32_t a = bytes[i], b = i + 1 < bytes.size() ? bytes[i + 1] : 0,
                   c = i + 2 < bytes.size() ? bytes[i + 2] : 0;
    const uint32_t v = (a << 16) | (b << 8) | c;
    out += kAlphabet[(v >> 18) & 63];
    out += kAlphabet[(v >> 12) & 63];
    out += i + 1 < bytes.size() ? kAlphabet[(v >> 6) & 63] : '=';
    out += i + 2 < bytes.size() ? kAlphabet[v & 63] : '=';
  }
  return out;
}

// One DataArray: ASCII values, or base64 of a UInt32 byte count then the floats
// (little-endian, as the machine; the header says so).
void WriteArray(std::ostream& f, const char* name, const std::vector<float>& v, VtkEncoding encoding) {
  f << "        <DataArray type=\"Float32\" Name=\"" << name << "\" NumberOfComponents=\"1\" format=\""
    << (encoding == VtkEncoding::kAscii ? "ascii" : "binary") << "\">\n";
  if (encoding == VtkEncoding::kAscii) {
    char text[32];
    for (size_t i = 0; i < v.size(); ++i) {
      std::snprintf(text, sizeof(text), "%.9g", double(v[i]));
      f << (i % 8 == 0 ? "          " : " ") << text << (i % 8 == 7 || i + 1 == v.size() ? "\n" : "");
    }
  } else {
    const uint32_t n = uint32_t(v.size() * sizeof(float));
    std::vector<uint8_t> bytes(sizeof(n) + n);
    std::memcpy(bytes.data(), &n, sizeof(n));
    std::memcpy(bytes.data() + sizeof(n), v.data(), n);
    f << "          " << Base64(bytes) << "\n";
  }
  f << "        </DataArray>\n";
}

}  // namespace

void GeoTransformOf(const RasterGrid& grid, double t[6]) {
  t[0] = grid.x0;
  t[1] = grid.px;
  t[2] = 0;
  t[3] = grid.y0 + grid.ny * grid.px;
  t[4] = 0;
  t[5] = -grid.px;
}

Status WriteGeoTiff(const std::string& path, const Raster& raster, const std::string& crs, const LayerSpec& spec,
                    const std::string& state, std::string* note) {
  GDALAllRegister();
  GDALDriver* driver = GetGDALDriverManager()->GetDriverByName("GTiff");
  if (!driver) return Status::Unimplemented("this GDAL has no GTiff driver");
  const RasterGrid& g = raster.grid;
  char** options = nullptr;
  options = CSLSetNameValue(options, "COMPRESS", "DEFLATE");
  struct Closer {
    void operator()(GDALDataset* d) const { GDALClose(GDALDataset::ToHandle(d)); }
  };
  std::unique_ptr<GDALDataset, Closer> ds(driver->Create(path.c_str(), g.nx, g.ny, 1, GDT_Float32, options));
  CSLDestroy(options);
  if (!ds) return Status::IOError("--out " + path + ": GDAL cannot create it: " + CPLGetLastErrorMsg());
  double t[6];
  GeoTransformOf(g, t);
  ds->SetGeoTransform(t);
  if (crs.rfind("EPSG:", 0) == 0) {
    OGRSpatialReference srs;
    const int code = std::atoi(crs.c_str() + 5);
    if (srs.importFromEPSG(code) != OGRERR_NONE) {
      return Status::InvalidArgument("terrain CRS " + crs + " is not known to GDAL/PROJ");
    }
    if (ds->SetSpatialRef(&srs) != CE_None) return Status::IOError("--out " + path + ": cannot set the CRS");
  } else {
    *note = "terrain CRS is " + crs + ": the GeoTIFF has no coordinate reference, only the geotransform";
  }
  ds->SetMetadataItem("VTIM_LAYER", LayerName(spec.layer));
  ds->SetMetadataItem("VTIM_STATE", state.c_str());
  if (spec.layer == Layer::kDensity) ds->SetMetadataItem("VTIM_DEPTH_M", std::to_string(spec.depth).c_str());
  GDALRasterBand* band = ds->GetRasterBand(1);
  band->SetDescription(LayerName(spec.layer));
  band->SetUnitType(LayerUnit(spec.layer));
  std::vector<float> row(size_t(g.nx));
  for (int32_t r = 0; r < g.ny; ++r) {  // row 0 is the north row
    const int32_t j = g.ny - 1 - r;
    for (int32_t i = 0; i < g.nx; ++i) row[size_t(i)] = raster.At(i, j);
    if (band->RasterIO(GF_Write, 0, r, g.nx, 1, row.data(), g.nx, 1, GDT_Float32, 0, 0) != CE_None) {
      return Status::IOError("--out " + path + ": writing row " + std::to_string(r) + ": " + CPLGetLastErrorMsg());
    }
  }
  CPLErrorReset();
  GDALClose(GDALDataset::ToHandle(ds.release()));  // flushes and closes the file
  if (CPLGetLastErrorType() == CE_Failure) return Status::IOError("--out " + path + ": " + CPLGetLastErrorMsg());
  return Status::Ok();
}

Status WriteVti(const std::string& path, const SoilView& view, SurfaceSampler* surface, const RasterGrid& grid,
                VtkEncoding encoding, std::string* note) {
  const int32_t L = view.layers();
  const int64_t points = int64_t(grid.nx) * grid.ny * L;
  if (points > kMaxVtkValues) {
    return Status::InvalidArgument("the box holds " + std::to_string(points) + " points (" + std::to_string(grid.nx) +
                                   " x " + std::to_string(grid.ny) + " x " + std::to_string(L) + " layers); at most " +
                                   std::to_string(kMaxVtkValues) + ": raise --px or shrink --bbox");
  }
  const std::vector<double>& h0 = view.terrain().layer_thickness;
  const double mean = view.terrain().soil_depth() / L;
  bool uniform = true;
  for (double h : h0) uniform = uniform && std::fabs(h - mean) < 1e-9;
  if (!uniform) *note = "the layers are not of one thickness: z is nominal, spaced by their mean thickness";
  std::vector<float> density(static_cast<size_t>(points)), change(static_cast<size_t>(points));
  ColumnReader columns(view, surface);
  const TerrainGrid& g = view.terrain().grid;
  std::vector<float> rho, rho0;
  for (int32_t j = 0; j < grid.ny; ++j) {
    const int32_t J = ColumnOf(grid.y0 + (j + 0.5) * grid.px - g.origin_y, view.spacing(), view.columns_y());
    for (int32_t i = 0; i < grid.nx; ++i) {
      const int32_t I = ColumnOf(grid.x0 + (i + 0.5) * grid.px - g.origin_x, view.spacing(), view.columns_x());
      VTIM_RETURN_IF_ERROR(columns.Density(I, J, &rho, &rho0));
      for (int32_t z = 0; z < L; ++z) {  // z = 0 is the deepest layer
        const int32_t k = L - 1 - z;
        const size_t p = (size_t(z) * size_t(grid.ny) + size_t(j)) * size_t(grid.nx) + size_t(i);
        density[p] = rho[size_t(k)];
        change[p] = rho[size_t(k)] - rho0[size_t(k)];
      }
    }
  }
  std::ofstream f(path);
  if (!f) return Status::IOError("--out " + path + ": cannot write the file");
  char origin[160], spacing[120];
  std::snprintf(origin, sizeof(origin), "%.10g %.10g %.10g", grid.x0 + 0.5 * grid.px, grid.y0 + 0.5 * grid.px,
                -(view.terrain().soil_depth() - 0.5 * mean));
  std::snprintf(spacing, sizeof(spacing), "%.10g %.10g %.10g", grid.px, grid.px, mean);
  const std::string extent =
      "0 " + std::to_string(grid.nx - 1) + " 0 " + std::to_string(grid.ny - 1) + " 0 " + std::to_string(L - 1);
  f << "<?xml version=\"1.0\"?>\n"
    << "<!-- vtim-inspect: terrain '" << view.terrain().name << "' (" << view.terrain().crs << "), state '"
    << view.state_name() << "' (soil version " << view.version()
    << "); x, y world m; z m below the undisturbed surface -->\n"
    << "<VTKFile type=\"ImageData\" version=\"1.0\" byte_order=\"LittleEndian\" header_type=\"UInt32\">\n"
    << "  <ImageData WholeExtent=\"" << extent << "\" Origin=\"" << origin << "\" Spacing=\"" << spacing << "\">\n"
    << "    <Piece Extent=\"" << extent << "\">\n"
    << "      <PointData Scalars=\"density\">\n";
  WriteArray(f, "density", density, encoding);
  WriteArray(f, "density_change", change, encoding);
  f << "      </PointData>\n"
    << "      <CellData>\n"
    << "      </CellData>\n"
    << "    </Piece>\n"
    << "  </ImageData>\n"
    << "</VTKFile>\n";
  f.close();
  if (!f) return Status::IOError("--out " + path + ": cannot write the file");
  return Status::Ok();
}

}  // namespace vtim::inspect
