// vtim-import soil-map on GeoJSON files the tests write by hand: polygons with holes,
// overlapping features, a layer in another CRS, and features with bad fields. The
// stored USCS and RCI rasters are compared cell by cell with what the polygons
// say, worked out here from the rectangles' edges.
#include <gtest/gtest.h>
#include <ogr_spatialref.h>

#include <fstream>
#include <memory>
#include <sstream>

#include "import/import_support.h"
#include "support/temp_dir.h"

namespace vtim {
namespace {

using testing::CommandResult;
using testing::Import;
using testing::LoadTerrain;
using testing::StoredTerrain;
using testing::TempDir;
using testing::WriteAsc;

constexpr double kX0 = 500000, kY0 = 4200000;  // UTM zone 13N, m

// A flat terrain of 30 x 20 nodes 1 m apart; cell (i, j) has its centre at
// (kX0 + 1 + i, kY0 + 1 + j). Everything SM with RCI 50 to start with.
std::string FlatTerrain(const TempDir& dir, const std::string& extra = " --epsg 32613") {
  const std::string asc = dir.File("flat.asc"), db = dir.File("t.sqlite");
  WriteAsc(asc, 30, 20, kX0, kY0, 1.0, -9999, [](double, double) { return 3.0; });
  CommandResult r = Import("dem --db " + db + " --terrain f --file " + asc + extra + " --rci 50 --uscs SM");
  EXPECT_EQ(r.code, 0) << r.output;
  return db;
}

struct Box {
  double x0, y0, x1, y1;  // world m
  bool Holds(double x, double y) const { return x >= x0 && x < x1 && y >= y0 && y < y1; }
};

// A GeoJSON polygon ring of a box, counter-clockwise.
std::string Ring(const Box& b) {
  std::ostringstream s;
  s.precision(12);
  s << "[[" << b.x0 << ", " << b.y0 << "], [" << b.x1 << ", " << b.y0 << "], [" << b.x1 << ", " << b.y1 << "], ["
    << b.x0 << ", " << b.y1 << "], [" << b.x0 << ", " << b.y0 << "]]";
  return s.str();
}

const char* kUtmCrs = R"("crs": {"type": "name", "properties": {"name": "urn:ogc:def:crs:EPSG::32613"}},)";

TEST(ImportSoilMap, PolygonsWithAHoleSetTheirCellsAndTheLaterFeatureWins) {
  TempDir dir;
  const std::string db = FlatTerrain(dir);
  const Box a{kX0 + 2.6, kY0 + 2.6, kX0 + 14.4, kY0 + 12.4}, hole{kX0 + 5.3, kY0 + 5.3, kX0 + 8.7, kY0 + 8.7};
  const Box b{kX0 + 12.2, kY0 + 10.1, kX0 + 20.8, kY0 + 16.9};
  const std::string map = dir.File("soil.geojson");
  std::ofstream(map) << R"({"type": "FeatureCollection", )" << kUtmCrs << R"( "features": [
    {"type": "Feature", "properties": {"soil": "CL", "cone": 60.5},
     "geometry": {"type": "Polygon", "coordinates": [)" << Ring(a) << ", " << Ring(hole) << R"(]}},
    {"type": "Feature", "properties": {"soil": 13, "cone": 90},
     "geometry": {"type": "Polygon", "coordinates": [)" << Ring(b) << "]}}]}";
  CommandResult r = Import("soil-map --db " + db + " --terrain f --file " + map + " --uscs-field soil --rci-field cone");
  ASSERT_EQ(r.code, 0) << r.output;
  const StoredTerrain t = LoadTerrain(db, "f");
  ASSERT_TRUE(t.ok);
  size_t cl = 0, ch = 0;
  for (int j = 0; j < t.info.grid.cells_y(); ++j) {
    for (int i = 0; i < t.info.grid.cells_x(); ++i) {
      const double x = kX0 + 1 + i, y = kY0 + 1 + j;
      Uscs want = Uscs::kSM;
      float rci = 50;
      if (a.Holds(x, y) && !hole.Holds(x, y)) want = Uscs::kCL, rci = 60.5f;
      if (b.Holds(x, y)) want = Uscs::kCH, rci = 90;
      cl += want == Uscs::kCL;
      ch += want == Uscs::kCH;
      EXPECT_EQ(t.rasters.uscs[t.Cell(i, j)], uint8_t(want)) << "cell " << i << ", " << j;
      EXPECT_EQ(t.rasters.rci[t.Cell(i, j)], rci) << "cell " << i << ", " << j;
    }
  }
  EXPECT_GT(cl, 0u);
  EXPECT_GT(ch, 0u);
  EXPECT_NE(r.output.find(" CL " + std::to_string(cl) + " CH " + std::to_string(ch)), std::string::npos) << r.output;
}

TEST(ImportSoilMap, ALayerInLongitudeAndLatitudeIsReprojectedToTheTerrain) {
  TempDir dir;
  const std::string db = FlatTerrain(dir);
  // A box in UTM, its corners given in WGS 84 (GeoJSON's own CRS when it names none).
  const Box box{kX0 + 3.5, kY0 + 3.5, kX0 + 9.5, kY0 + 9.5};
  OGRSpatialReference utm, wgs84;
  ASSERT_EQ(utm.importFromEPSG(32613), OGRERR_NONE);
  ASSERT_EQ(wgs84.importFromEPSG(4326), OGRERR_NONE);
  utm.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  wgs84.SetAxisMappingStrategy(OAMS_TRADITIONAL_GIS_ORDER);
  std::unique_ptr<OGRCoordinateTransformation> ct(OGRCreateCoordinateTransformation(&utm, &wgs84));
  ASSERT_TRUE(ct);
  double xs[5] = {box.x0, box.x1, box.x1, box.x0, box.x0}, ys[5] = {box.y0, box.y0, box.y1, box.y1, box.y0};
  ASSERT_TRUE(ct->Transform(5, xs, ys));
  std::ostringstream ring;
  ring.precision(15);
  for (int k = 0; k < 5; ++k) ring << (k ? ", [" : "[[") << xs[k] << ", " << ys[k] << "]";
  ring << "]";
  const std::string map = dir.File("lonlat.geojson");
  std::ofstream(map) << R"({"type": "FeatureCollection", "features": [{"type": "Feature",
      "properties": {"uscs": "GW", "rci": 120}, "geometry": {"type": "Polygon", "coordinates": [)"
                     << ring.str() << "]}}]}";
  CommandResult r = Import("soil-map --db " + db + " --terrain f --file " + map);
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("reprojected from EPSG:4326 to EPSG:32613"), std::string::npos) << r.output;
  const StoredTerrain t = LoadTerrain(db, "f");
  size_t gw = 0;
  for (int j = 0; j < t.info.grid.cells_y(); ++j) {
    for (int i = 0; i < t.info.grid.cells_x(); ++i) {
      const bool in = box.Holds(kX0 + 1 + i, kY0 + 1 + j);
      gw += in;
      EXPECT_EQ(t.rasters.uscs[t.Cell(i, j)], uint8_t(in ? Uscs::kGW : Uscs::kSM)) << "cell " << i << ", " << j;
    }
  }
  EXPECT_EQ(gw, 36u) << "6 x 6 cell centres lie in the box";
}

TEST(ImportSoilMap, BadFeaturesAreNamedByIndexAndFieldAndChangeNothing) {
  TempDir dir;
  const std::string db = FlatTerrain(dir);
  const StoredTerrain before = LoadTerrain(db, "f");
  const std::string good = std::string(R"({"type": "Feature", "properties": {"uscs": "CL", "rci": 60},
      "geometry": {"type": "Polygon", "coordinates": [)") + Ring({kX0 + 2, kY0 + 2, kX0 + 9, kY0 + 9}) + "]}}";
  auto collection = [&](const std::string& features) {
    return std::string(R"({"type": "FeatureCollection", )") + kUtmCrs + R"( "features": [)" + features + "]}";
  };
  struct Case {
    std::string name, json, options, error;
  };
  const std::vector<Case> cases = {
      {"unknown_class", collection(good + R"(, {"type": "Feature", "properties": {"uscs": "XY", "rci": 60},
          "geometry": {"type": "Polygon", "coordinates": [)" + Ring({kX0 + 3, kY0 + 3, kX0 + 5, kY0 + 5}) + "]}}"),
       "", ": feature 1: field 'uscs' is 'XY', not a USCS symbol"},
      {"no_rci", collection(R"({"type": "Feature", "properties": {"uscs": "CL", "rci": null},
          "geometry": {"type": "Polygon", "coordinates": [)" + Ring({kX0 + 3, kY0 + 3, kX0 + 5, kY0 + 5}) + "]}}, " +
                            good),
       "", ": feature 0: field 'rci' is not set"},
      {"rci_range", collection(good + ", " + good + R"(, {"type": "Feature", "properties": {"uscs": "SP", "rci": 5000},
          "geometry": {"type": "Polygon", "coordinates": [)" + Ring({kX0 + 3, kY0 + 3, kX0 + 5, kY0 + 5}) + "]}}"),
       "", ": feature 2: field 'rci' is '5000', not an RCI in [0, 1000]"},
      {"point", collection(R"({"type": "Feature", "properties": {"uscs": "CL", "rci": 60},
          "geometry": {"type": "Point", "coordinates": [500003, 4200003]}})"),
       "", ": feature 0: the geometry is a Point, not a polygon"},
      {"no_field", collection(good), " --uscs-field soil", ": layer 'no_field' has no field 'soil' (it has: uscs, rci)"},
  };
  for (const Case& c : cases) {
    const std::string map = dir.File(c.name + ".geojson");
    std::ofstream(map) << c.json;
    CommandResult r = Import("soil-map --db " + db + " --terrain f --file " + map + c.options);
    EXPECT_EQ(r.code, 1) << c.name;
    EXPECT_NE(r.output.find(map + c.error), std::string::npos) << c.name << ": " << r.output;
  }
  // A layer with a CRS on a terrain without one is refused, unless told the
  // coordinates are the terrain's own.
  TempDir local_dir;
  const std::string local = FlatTerrain(local_dir, "");
  const std::string map = dir.File("good.geojson");
  std::ofstream(map) << collection(good);
  CommandResult r = Import("soil-map --db " + local + " --terrain f --file " + map);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find("is LOCAL (no CRS)"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--layer-crs terrain"), std::string::npos) << r.output;
  r = Import("soil-map --db " + local + " --terrain f --file " + map + " --layer-crs terrain");
  EXPECT_EQ(r.code, 0) << r.output;
  EXPECT_EQ(LoadTerrain(local, "f").rasters.uscs[size_t(5 * 29 + 5)], uint8_t(Uscs::kCL));

  const StoredTerrain after = LoadTerrain(db, "f");
  EXPECT_EQ(after.rasters.uscs, before.rasters.uscs) << "refused maps changed nothing";
  EXPECT_EQ(after.rasters.rci, before.rasters.rci);
}

}  // namespace
}  // namespace vtim
