// vtim-import on files made by the test (ASCII grids, GeoTIFFs written by GDAL's own
// gdal_translate, CSV and JSON) and on the real DEMs of ../shared/data. The binary
// is run as a user runs it; results are read back through the store and the engine.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "demo_terrain.h"
#include "import/import_support.h"
#include "support/temp_dir.h"
#include "vtim/cache/terrain_engine.h"
#include "vtim/db/store.h"

namespace vtim {
namespace {

using testing::CommandResult;
using testing::Import;
using testing::Open;
using testing::Shell;
using testing::TempDir;
using testing::WriteAsc;

QueryResult QueryPoints(Store* store, const std::string& terrain, const std::vector<double>& x,
                        const std::vector<double>& y, Status* status = nullptr) {
  TerrainEngine engine(store, EngineOptions{});
  StatusOr<TerrainInfo> info = engine.FindTerrain(terrain);
  EXPECT_TRUE(info.ok()) << info.status().ToString();
  QueryResult r;
  Status s = engine.Query(QueryBatch{info->grid.terrain, x.data(), y.data(), x.size(), kQueryAll}, &r);
  if (status) *status = s;
  else EXPECT_TRUE(s.ok()) << s.ToString();
  return r;
}

double Bowl(double x, double y) { return 1500.0 + 0.002 * (x - 500100) * (x - 500100) + 0.01 * (y - 4200050); }

TEST(ImportDem, AGeoTiffWrittenByGdalKeepsHeightsAndGeoreference) {
  TempDir dir;
  const std::string asc = dir.File("bowl.asc"), tif = dir.File("bowl.tif"), db = dir.File("t.sqlite");
  WriteAsc(asc, 60, 40, 500000, 4200000, 2.5, -9999, Bowl);
  CommandResult t = Shell("gdal_translate -q -of GTiff -a_srs EPSG:32613 " + asc + " " + tif);
  ASSERT_EQ(t.code, 0) << t.output;
  CommandResult r = Import("dem --db " + db + " --terrain bowl --file " + tif + " --rci 75 --uscs CL");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("60 x 40 nodes"), std::string::npos) << r.output;

  auto store = Open(db);
  StatusOr<TerrainInfo> info = store->FindTerrain("bowl");
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->crs, "EPSG:32613");
  EXPECT_DOUBLE_EQ(info->grid.origin_x, 500001.25);  // the south-west pixel centre
  EXPECT_DOUBLE_EQ(info->grid.origin_y, 4200001.25);
  EXPECT_DOUBLE_EQ(info->grid.spacing, 2.5);
  std::vector<double> x, y;
  for (int k = 0; k < 50; ++k) {
    x.push_back(500001.25 + 2.5 * (k % 60));
    y.push_back(4200001.25 + 2.5 * ((7 * k) % 40));
  }
  QueryResult q = QueryPoints(store.get(), "bowl", x, y);
  for (size_t k = 0; k < x.size(); ++k) {
    EXPECT_NEAR(q.height[k], Bowl(x[k], y[k]), 2e-4) << k;
    EXPECT_EQ(q.rci[k], 75.0f);
    EXPECT_EQ(q.uscs[k], uint8_t(Uscs::kCL));
  }
}

TEST(ImportDem, AnAsciiGridWithNodataHolesIsFilled) {
  TempDir dir;
  const std::string asc = dir.File("holes.asc"), db = dir.File("t.sqlite");
  WriteAsc(asc, 20, 20, 0, 0, 1.0, -9999, [](double x, double y) {
    return (std::fabs(x - 10) < 3 && std::fabs(y - 10) < 3) ? -9999 : 10.0 + 0.1 * x;
  });
  CommandResult r = Import("dem --db " + db + " --terrain holes --file " + asc);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("filled 36 NODATA nodes"), std::string::npos) << r.output;
  auto store = Open(db);
  QueryResult q = QueryPoints(store.get(), "holes", {9.5}, {9.5});
  EXPECT_GT(q.height[0], 10.5);  // filled from neighbours, not NODATA
  EXPECT_LT(q.height[0], 12.5);
}

// Found by ascii_grid_fuzzer (tests/fuzz/regressions/ascii_grid_fuzzer/nan_origin.asc):
// GDAL reads "1.#SNAN" as NaN; the DEM's origin went on to the store, which refused
// it without naming the file.
TEST(ImportDem, AnOriginOrPixelSizeThatIsNotFiniteIsNamed) {
  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  for (const char* header : {"xllcorner 1.#SNAN-5\nyllcorner -5\ncellsize 1\n",
                             "xllcorner 0\nyllcorner 0\ncellsize 1e999\n"}) {
    const std::string asc = dir.File("bad.asc");
    std::ofstream(asc) << "ncols 2\nnrows 2\n" << header << "0 0\n0 1\n";
    CommandResult r = Import("dem --db " + db + " --terrain bad --file " + asc);
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find(asc + ": the raster's origin or pixel size is not finite"), std::string::npos)
        << r.output;
  }
}

// The first number after `key` in an ESRI ASCII header.
double Header(const std::string& path, const std::string& key) {
  std::ifstream in(path);
  std::string k;
  double v;
  while (in >> k >> v) {
    for (char& c : k) c = char(std::tolower(c));
    if (k == key) return v;
  }
  return NAN;
}

class RealDem : public ::testing::TestWithParam<const char*> {};

TEST_P(RealDem, ImportsAndAnswersWithinTheSurveyedRange) {
  const std::string path = std::string(VTIM_SHARED_DATA_DIR) + "/dem/" + GetParam();
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no real data at " << path;
  TempDir dir;
  const std::string db = dir.File("real.sqlite");
  CommandResult r = Import("dem --db " + db + " --terrain real --file " + path + " --epsg 26913");
  ASSERT_EQ(r.code, 0) << r.output;
  // The surveyed heights, read independently of GDAL.
  const double nodata = Header(path, "nodata_value");
  double lo = 1e300, hi = -1e300;
  std::ifstream body(path);
  std::string line;
  while (std::getline(body, line)) {
    if (line.empty() || std::isalpha(static_cast<unsigned char>(line[0]))) continue;
    std::istringstream vals(line);
    double v;
    while (vals >> v) {
      if (!std::isnan(nodata) && v == nodata) continue;
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  }
  auto store = Open(db);
  StatusOr<TerrainInfo> info = store->FindTerrain("real");
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->crs, "EPSG:26913");
  EXPECT_EQ(info->grid.nodes_x, int(Header(path, "ncols")));
  EXPECT_EQ(info->grid.nodes_y, int(Header(path, "nrows")));
  EXPECT_NEAR(info->min_height, lo, 1e-3);
  EXPECT_NEAR(info->max_height, hi, 1e-3);
  // A line across the terrain stays within the surveyed range and has unit normals.
  const TerrainGrid& g = info->grid;
  std::vector<double> x, y;
  for (int k = 0; k <= 100; ++k) {
    x.push_back(g.origin_x + g.width() * k / 100.0);
    y.push_back(g.origin_y + g.height() * (100 - k) / 100.0);
  }
  QueryResult q = QueryPoints(store.get(), "real", x, y);
  for (size_t k = 0; k < x.size(); ++k) {
    EXPECT_GE(q.height[k], lo - 1.0);
    EXPECT_LE(q.height[k], hi + 1.0);
    EXPECT_NEAR(q.normal_x[k] * q.normal_x[k] + q.normal_y[k] * q.normal_y[k] + q.normal_z[k] * q.normal_z[k], 1.0, 1e-5);
  }
}

INSTANTIATE_TEST_SUITE_P(SharedData, RealDem,
                         ::testing::Values("west_bijou_gully.asc", "bijou_gully_subset_5m.asc"));

TEST(ImportXyz, ScatteredPointsOfAPlaneGridToThePlane) {
  TempDir dir;
  const std::string csv = dir.File("pts.csv"), db = dir.File("t.sqlite");
  {
    std::ofstream out(csv);
    out << "x,y,z\n";
    unsigned seed = 11;
    for (int k = 0; k < 400; ++k) {
      seed = seed * 1103515245u + 12345u;
      const double x = 100 + double((seed >> 8) % 5000) / 100.0;
      seed = seed * 1103515245u + 12345u;
      const double y = 200 + double((seed >> 8) % 3000) / 100.0;
      out << x << "," << y << "," << 5 + 0.1 * x + 0.2 * y << "\n";
    }
    // The corners, so that the hull is the box, and repeated points, which are merged.
    for (auto [x, y] : {std::pair{100.0, 200.0}, {150.0, 200.0}, {100.0, 230.0}, {150.0, 230.0}, {150.0, 230.0},
                        {120.5, 210.25}, {120.5, 210.25}}) {
      out << x << "," << y << "," << 5 + 0.1 * x + 0.2 * y << "\n";
    }
  }
  CommandResult r = Import("xyz --db " + db + " --terrain plane --file " + csv + " --spacing 0.5");
  ASSERT_EQ(r.code, 0) << r.output;
  auto store = Open(db);
  QueryResult q = QueryPoints(store.get(), "plane", {101, 120.3, 149}, {201, 215.7, 229});
  EXPECT_NEAR(q.height[0], 5 + 10.1 + 40.2, 1e-3);
  EXPECT_NEAR(q.height[1], 5 + 12.03 + 43.14, 1e-3);
  EXPECT_NEAR(q.height[2], 5 + 14.9 + 45.8, 1e-3);
}

TEST(ImportXyz, ABadLineIsNamedAndNothingIsWritten) {
  TempDir dir;
  const std::string csv = dir.File("bad.csv"), db = dir.File("t.sqlite");
  std::ofstream(csv) << "x,y,z\n0,0,1\n1,0,1\n0,1,abc\n1,1,1\n";
  CommandResult r = Import("xyz --db " + db + " --terrain bad --file " + csv + " --spacing 0.5");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(csv + ":4:"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(db)) << "a failed first import must not leave a database behind";
}

TEST(ImportNurbs, PatchesAddDetailAndErrorsNameLineOrField) {
  TempDir dir;
  const std::string asc = dir.File("flat.asc"), db = dir.File("t.sqlite");
  WriteAsc(asc, 21, 21, 0, 0, 1.0, -9999, [](double, double) { return 7.0; });
  ASSERT_EQ(Import("dem --db " + db + " --terrain flat --file " + asc).code, 0);
  // Pixel centres start at 0.5: world (5.5, 5.5) is local (5, 5).
  const std::string good = dir.File("good.json");
  std::ofstream(good) << R"({"patches": [{"degree_u": 1, "degree_v": 1,
      "x_min": 5.5, "x_max": 9.5, "y_min": 5.5, "y_max": 9.5,
      "knots_u": [0, 0, 1, 1], "knots_v": [0, 0, 1, 1],
      "heights": [[0.0, 0.2], [0.2, 0.4]]}]})";
  CommandResult r = Import("nurbs --db " + db + " --terrain flat --file " + good);
  ASSERT_EQ(r.code, 0) << r.output;
  {
    auto store = Open(db);
    QueryResult q = QueryPoints(store.get(), "flat", {7.5, 2.0}, {7.5, 2.0});
    EXPECT_NEAR(q.height[0], 7.2, 1e-5);  // bilinear patch at its centre
    EXPECT_NEAR(q.height[1], 7.0, 1e-5);
  }
  const std::string syntax = dir.File("syntax.json");
  std::ofstream(syntax) << "{\n  \"patches\": [\n    {\"degree_u\": 1,,}\n  ]\n}\n";
  r = Import("nurbs --db " + db + " --terrain flat --file " + syntax);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(syntax + ":3:"), std::string::npos) << r.output;
  const std::string knots = dir.File("knots.json");
  std::ofstream(knots) << R"({"patches": [{"degree_u": 1, "degree_v": 1, "x_min": 1, "x_max": 2, "y_min": 1,
      "y_max": 2, "knots_u": [0, 1, 1], "knots_v": [0, 0, 1, 1], "heights": [[0, 0], [0, 0]]}]})";
  r = Import("nurbs --db " + db + " --terrain flat --file " + knots);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("patches[0]: knots_u has 3 values"), std::string::npos) << r.output;
  // Found by nurbs_json_fuzzer (tests/fuzz/regressions/nurbs_json_fuzzer/
  // number_overflows_double.json): JSON's parser throws out_of_range for a number
  // beyond a double, which escaped and killed vtim-import (std::terminate).
  const std::string huge = dir.File("huge.json");
  std::ofstream(huge) << R"({"patches": [888E888]})";
  r = Import("nurbs --db " + db + " --terrain flat --file " + huge);
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find(huge + ": not valid JSON"), std::string::npos) << r.output;
  // A degree beyond int overflowed the knot count (count_u + degree_u + 1, seen by
  // nurbs_json_fuzzer's UBSan), and 4294967297 was read as degree 1.
  for (const char* degree : {"2147483647", "4294967297"}) {
    const std::string big = dir.File("degree.json");
    std::ofstream(big) << R"({"patches": [{"degree_u": )" << degree << R"(, "degree_v": 1, "x_min": 1, "x_max": 2,
        "y_min": 1, "y_max": 2, "knots_u": [0, 0, 0, 1, 1], "knots_v": [0, 0, 1, 1], "heights": [[0, 0], [0, 0]]}]})";
    r = Import("nurbs --db " + db + " --terrain flat --file " + big);
    EXPECT_EQ(r.code, 1) << r.output;
    EXPECT_NE(r.output.find(std::string("patches[0]: degree_u = ") + degree + " is outside [1, 7]"), std::string::npos)
        << r.output;
  }
  auto store = Open(db);
  EXPECT_EQ(store->FindTerrain("flat")->nurbs_patch_count, 1) << "failed imports added nothing";
}

TEST(ImportSoil, RciAndUscsRastersSetTheirCellsAndABadPixelChangesNothing) {
  TempDir dir;
  const std::string asc = dir.File("flat.asc"), db = dir.File("t.sqlite");
  WriteAsc(asc, 11, 11, 0, 0, 1.0, -9999, [](double, double) { return 3.0; });
  ASSERT_EQ(Import("dem --db " + db + " --terrain f --file " + asc + " --rci 50 --uscs SM").code, 0);
  // A USCS raster covering the west half with CH (13), and an RCI raster over all.
  const std::string uscs = dir.File("uscs.asc"), rci = dir.File("rci.asc"), bad = dir.File("bad.asc");
  WriteAsc(uscs, 5, 10, 0.5, 0.5, 1.0, 0, [](double, double) { return 13; });
  WriteAsc(rci, 10, 10, 0.5, 0.5, 1.0, -1, [](double x, double) { return 20 + x; });
  WriteAsc(bad, 10, 10, 0.5, 0.5, 1.0, 0, [](double x, double y) { return (x > 7 && y > 7) ? 99 : 5; });
  CommandResult r = Import("uscs --db " + db + " --terrain f --file " + uscs);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("50 outside the raster kept"), std::string::npos) << r.output;
  ASSERT_EQ(Import("rci --db " + db + " --terrain f --file " + rci).code, 0);
  r = Import("uscs --db " + db + " --terrain f --file " + bad);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("pixel (column"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("99"), std::string::npos) << r.output;
  auto store = Open(db);
  QueryResult q = QueryPoints(store.get(), "f", {1.2, 8.7}, {4.3, 4.3});
  EXPECT_EQ(q.uscs[0], uint8_t(Uscs::kCH));
  EXPECT_EQ(q.uscs[1], uint8_t(Uscs::kSM)) << "the refused raster changed nothing";
  // Cell i of the terrain (nodes from x = 0.5) has its centre at x = i + 1, on the
  // RCI pixel whose value is 20 + (i + 1).
  EXPECT_NEAR(q.rci[0], 20 + 1, 1e-4);
  EXPECT_NEAR(q.rci[1], 20 + 9, 1e-4);
}

TEST(ImportSoilGrid, SetsLayersOrNamesTheBound) {
  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  ASSERT_EQ(Import("demo --db " + db).code, 0);
  CommandResult r = Import("soil-grid --db " + db + " --terrain demo --spacing 0.00508 --layers 24x0.0254");
  ASSERT_EQ(r.code, 0) << r.output;
  r = Import("soil-grid --db " + db + " --terrain demo --spacing 0.05 --layers 0.1,0.1");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("at least 0.6 m"), std::string::npos) << r.output;
  auto store = Open(db);
  StatusOr<TerrainInfo> info = store->FindTerrain("demo");
  EXPECT_DOUBLE_EQ(info->soil_grid_spacing, 0.00508);
  EXPECT_EQ(info->layer_thickness.size(), 24u);
}

TEST(ImportDemo, BuildsTheDemoTerrainWithItsFeatures) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  CommandResult r = Import("demo --db " + db);
  ASSERT_EQ(r.code, 0) << r.output;
  auto store = Open(db);
  StatusOr<TerrainInfo> info = store->FindTerrain(tools::kDemoTerrainName);
  ASSERT_TRUE(info.ok());
  EXPECT_EQ(info->nurbs_patch_count, 9);
  // Away from the patches, the base formula; on a bump, more; soils west and east.
  QueryResult q = QueryPoints(store.get(), "demo", {30.2, 122.0, 10.0, 390.0}, {40.7, 150.0, 10.0, 10.0});
  EXPECT_NEAR(q.height[0], tools::DemoBaseHeight(30.2, 40.7), 2e-4);
  EXPECT_GT(q.height[1] - tools::DemoBaseHeight(122.0, 150.0), 0.05);  // the bump's centre
  EXPECT_EQ(q.uscs[2], uint8_t(Uscs::kCL));
  EXPECT_EQ(q.uscs[3], uint8_t(Uscs::kSM));
  EXPECT_LT(q.rci[2], q.rci[3]);
  // A second demo of the same name is refused and leaves the first intact.
  r = Import("demo --db " + db);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("AlreadyExists"), std::string::npos) << r.output;
  EXPECT_TRUE(store->FindTerrain("demo").ok());
}

TEST(ImportCli, UnknownOptionsAndMissingFilesAreClearErrors) {
  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  CommandResult r = Import("dem --db " + db + " --terrain x --file " + dir.File("missing.tif"));
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(dir.File("missing.tif") + ": no such file"), std::string::npos) << r.output;
  // Every importer says so, not its parser's or GDAL's words for it.
  for (const std::string& c : {"xyz --spacing 1 --file " + dir.File("missing.csv"),
                               "crg --file " + dir.File("missing.crg")}) {
    r = Import(c + " --db " + db + " --terrain x");
    EXPECT_EQ(r.code, 1) << c;
    EXPECT_NE(r.output.find(": no such file"), std::string::npos) << c << ": " << r.output;
  }
  r = Import("dem --db " + db + " --terrain x --file " + dir.path().string());
  EXPECT_NE(r.output.find("is a folder, not a file"), std::string::npos) << r.output;
  r = Import("demo --db " + db + " --colour red");
  EXPECT_EQ(r.code, 2) << "a bad command line (docs/TOOLS.md, \"Command-line manners\")";
  EXPECT_NE(r.output.find("unknown option '--colour'"), std::string::npos) << r.output;
}

// A DEM in geographic degrees is warped to metres (the UTM zone of its centre, or
// --target-epsg), never taken as metres; --epsg is checked with PROJ and against the
// file's own CRS. The DEM: the shared 5 m gully, placed in EPSG:26913 and warped to
// EPSG:4326 by gdalwarp.
TEST(ImportDem, AGeographicDemIsWarpedToMetresAndEpsgCodesAreChecked) {
  TempDir dir;
  const std::string source = std::string(VTIM_SHARED_DATA_DIR) + "/dem/bijou_gully_subset_5m.asc";
  const std::string geo = dir.File("geo.tif");
  ASSERT_EQ(Shell("gdalwarp -q -s_srs EPSG:26913 -t_srs EPSG:4326 " + source + " " + geo).code, 0);
  const std::string db = dir.File("t.sqlite");
  CommandResult r = Import("dem --db " + db + " --terrain geo --file " + geo);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("reprojected from EPSG:4326"), std::string::npos) << r.output;
  testing::StoredTerrain t = testing::LoadTerrain(db, "geo");
  ASSERT_TRUE(t.ok);
  EXPECT_EQ(t.info.crs, "EPSG:32612");  // longitude -109.5: UTM zone 12 north
  EXPECT_NEAR(t.info.grid.spacing, 4.99, 0.05) << "metres, not degrees";
  // The same ground: heights within a metre of the source's range.
  testing::StoredTerrain plain;
  {
    const std::string db2 = dir.File("plain.sqlite");
    ASSERT_EQ(Import("dem --db " + db2 + " --terrain plain --file " + source).code, 0);
    plain = testing::LoadTerrain(db2, "plain");
  }
  auto range = [](const testing::StoredTerrain& s) {
    float lo = 1e30f, hi = -1e30f;
    for (float h : s.rasters.height) lo = std::min(lo, h), hi = std::max(hi, h);
    return std::pair<double, double>{s.info.grid.z_reference + lo, s.info.grid.z_reference + hi};
  };
  EXPECT_NEAR(range(t).first, range(plain).first, 1.0);
  EXPECT_NEAR(range(t).second, range(plain).second, 1.0);
  // --target-epsg chooses the projection.
  r = Import("dem --db " + db + " --terrain geo13 --file " + geo + " --target-epsg 32613");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(testing::LoadTerrain(db, "geo13").info.crs, "EPSG:32613");
  // Codes PROJ does not know, a --epsg that contradicts the file, and a geographic target.
  r = Import("dem --db " + db + " --terrain x --file " + source + " --epsg 99999");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("--epsg 99999: not an EPSG code PROJ knows"), std::string::npos) << r.output;
  r = Import("dem --db " + db + " --terrain x --file " + geo + " --epsg 26913");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("contradicts"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--assign-epsg 26913"), std::string::npos) << r.output;
  r = Import("dem --db " + db + " --terrain x --file " + geo + " --target-epsg 4326");
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("is geographic"), std::string::npos) << r.output;
  // --assign-epsg overrides the file's CRS (here: it was metres all along).
  const std::string wrong = dir.File("wrong.tif");
  ASSERT_EQ(Shell("gdal_translate -q -a_srs EPSG:4326 " + source + " " + wrong).code, 0);
  r = Import("dem --db " + db + " --terrain assigned --file " + wrong + " --assign-epsg 26913");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(testing::LoadTerrain(db, "assigned").info.crs, "EPSG:26913");
  EXPECT_NEAR(testing::LoadTerrain(db, "assigned").info.grid.spacing, plain.info.grid.spacing, 1e-9);
}

}  // namespace
}  // namespace vtim
