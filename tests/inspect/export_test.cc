// vtim-inspect export: the GeoTIFF read by gdalinfo and GDAL's API, the .vti parsed.
#include <gdal_priv.h>
#include <gtest/gtest.h>

#include <cstring>
#include <nlohmann/json.hpp>
#include <sstream>

#include "inspect_fixture.h"

namespace vtim {
namespace {

TEST_F(InspectTest, GdalReadsTheGeoTiffWithTheTerrainsCrsAndGeotransform) {
  const double x0 = gully_->grid.origin_x + kGullyX - 1.0, y0 = gully_->grid.origin_y + kGullyY - 0.5;
  char box[160];
  std::snprintf(box, sizeof(box), "%.2f,%.2f,%.2f,%.2f", x0, y0, x0 + 2.0, y0 + 1.0);
  const std::string tif = Out("gully.tif");
  const CommandResult r = Run("export --db " + db_ + " --terrain gully --layer dz --format geotiff --bbox " + box +
                              " --px 0.05 --out " + tif);
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string json_path = Out("gdalinfo.json");
  ASSERT_EQ(std::system(("gdalinfo -json " + tif + " > " + json_path).c_str()), 0);
  const nlohmann::json info = nlohmann::json::parse(testing::ReadFile(json_path));
  EXPECT_EQ(info["size"][0], 40);
  EXPECT_EQ(info["size"][1], 20);
  const auto& t = info["geoTransform"];
  EXPECT_NEAR(t[0].get<double>(), x0, 1e-6);
  EXPECT_NEAR(t[1].get<double>(), 0.05, 1e-12);
  EXPECT_EQ(t[2].get<double>(), 0.0);
  EXPECT_NEAR(t[3].get<double>(), y0 + 1.0, 1e-6);
  EXPECT_NEAR(t[5].get<double>(), -0.05, 1e-12);
  const std::string wkt = info["coordinateSystem"]["wkt"];
  EXPECT_NE(wkt.find("ID[\"EPSG\",26913]"), std::string::npos) << wkt.substr(0, 200);
  EXPECT_NE(wkt.find("UTM zone 13N"), std::string::npos);
  // The values: GDAL's reader at the gully's deepest column gives its change in height.
  const testing::RawColumn deepest = ReadRawState(db_, "gully").Deepest();
  ASSERT_LT(deepest.change, -1e-3);
  GDALAllRegister();
  GDALDataset* ds = static_cast<GDALDataset*>(GDALOpen(tif.c_str(), GA_ReadOnly));
  ASSERT_NE(ds, nullptr);
  const int col = int(std::floor((deepest.x - x0) / 0.05)), row = int(std::floor((y0 + 1.0 - deepest.y) / 0.05));
  float v = 0, corner = 1;
  ASSERT_EQ(ds->GetRasterBand(1)->RasterIO(GF_Read, col, row, 1, 1, &v, 1, 1, GDT_Float32, 0, 0), CE_None);
  ASSERT_EQ(ds->GetRasterBand(1)->RasterIO(GF_Read, 0, 0, 1, 1, &corner, 1, 1, GDT_Float32, 0, 0), CE_None);
  EXPECT_NEAR(v, deepest.change, 1e-6);
  EXPECT_EQ(corner, 0.0f);
  EXPECT_STREQ(ds->GetRasterBand(1)->GetUnitType(), "m");
  GDALClose(ds);
  // A LOCAL terrain gets its geotransform and no CRS, and the tool says so.
  const CommandResult local =
      Run("export --db " + db_ + " --terrain demo --layer energy --format geotiff --out " + Out("demo.tif"));
  ASSERT_EQ(local.code, 0) << local.err;
  EXPECT_NE(local.out.find("no coordinate reference"), std::string::npos) << local.out;
}

// The numbers of an attribute: <... Name="value" ...>.
std::vector<double> Attribute(const std::string& xml, const std::string& name) {
  return NumbersAfter(xml, name + "=\"", 6);
}

std::vector<float> DataArray(const std::string& xml, const std::string& name, bool* binary) {
  const size_t at = xml.find("Name=\"" + name + "\"");
  const size_t open = xml.find('>', at) + 1, close = xml.find("</DataArray>", open);
  const std::string tag = xml.substr(at, open - at), body = xml.substr(open, close - open);
  std::vector<float> out;
  *binary = tag.find("format=\"binary\"") != std::string::npos;
  if (!*binary) {
    std::stringstream in(body);
    float v;
    while (in >> v) out.push_back(v);
    return out;
  }
  std::string bytes;  // base64, by hand
  int bits = 0, acc = 0;
  for (char ch : body) {
    const char* alphabet = "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    const char* p = std::strchr(alphabet, ch);
    if (!p || ch == '\0') continue;
    acc = (acc << 6) | int(p - alphabet);
    bits += 6;
    if (bits >= 8) {
      bits -= 8;
      bytes.push_back(char((acc >> bits) & 0xff));
    }
  }
  uint32_t n = 0;
  std::memcpy(&n, bytes.data(), 4);
  out.resize(n / 4);
  std::memcpy(out.data(), bytes.data() + 4, n);
  return out;
}

TEST_F(InspectTest, TheVtiHoldsTheLayeredDensityWhereTheToolSaysItIs) {
  const RawState raw = ReadRawState(db_, "demo");
  const CommandResult r =
      Run("export --db " + db_ + " --terrain demo --format vtk --encoding ascii --bbox 99,49,101,51 --out " +
          Out("soil.vti"));
  ASSERT_EQ(r.code, 0) << r.err;
  const std::string xml = testing::ReadFile(Out("soil.vti"));
  ASSERT_EQ(xml.rfind("<?xml version=\"1.0\"?>", 0), 0u);
  EXPECT_NE(xml.find("<VTKFile type=\"ImageData\""), std::string::npos);
  const std::vector<double> extent = Attribute(xml, "WholeExtent");
  ASSERT_EQ(extent, (std::vector<double>{0, 19, 0, 19, 0, double(raw.h0.size() - 1)}));
  const std::vector<double> origin = NumbersAfter(xml, "Origin=\"", 3), spacing = NumbersAfter(xml, "Spacing=\"", 3);
  EXPECT_NEAR(origin.at(0), 99.05, 1e-9);
  EXPECT_NEAR(origin.at(1), 49.05, 1e-9);
  EXPECT_NEAR(origin.at(2), -(0.6 - 0.025), 1e-9) << "the deepest layer's mid-depth";
  EXPECT_NEAR(spacing.at(2), 0.05, 1e-12);
  bool binary = true;
  const std::vector<float> density = DataArray(xml, "density", &binary);
  EXPECT_FALSE(binary);
  const size_t L = raw.h0.size();
  ASSERT_EQ(density.size(), 20 * 20 * L);
  // Point (i, j, z): x fastest, z = L - 1 the top layer. The box holds the first rut.
  testing::RawColumn deepest;
  for (const testing::RawColumn& c : raw.columns) {
    if (c.x < 101 && c.change < deepest.change) deepest = c;
  }
  ASSERT_LT(deepest.change, 0.0);
  const int i = int(std::floor((deepest.x - 99.0) / 0.1)), j = int(std::floor((deepest.y - 49.0) / 0.1));
  for (size_t k = 0; k < L; ++k) {
    const size_t z = L - 1 - k;
    EXPECT_FLOAT_EQ(density[(z * 20 + size_t(j)) * 20 + size_t(i)], deepest.density[k]) << "layer " << k;
  }
  const std::vector<float> change = DataArray(xml, "density_change", &binary);
  EXPECT_GT(change[((L - 1) * 20 + size_t(j)) * 20 + size_t(i)], 0.0f);
  EXPECT_EQ(change[0], 0.0f) << "the box's corner is untouched";
  // The base64 file holds the same floats.
  const CommandResult b =
      Run("export --db " + db_ + " --terrain demo --format vtk --bbox 99,49,101,51 --out " + Out("soil64.vti"));
  ASSERT_EQ(b.code, 0) << b.err;
  const std::vector<float> decoded = DataArray(testing::ReadFile(Out("soil64.vti")), "density", &binary);
  EXPECT_TRUE(binary);
  EXPECT_EQ(decoded, density);
}

}  // namespace
}  // namespace vtim
