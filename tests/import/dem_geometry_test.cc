// Imports that keep the source's geometry (issue 14): the real DEMs of ../shared/data
// imported by vtim-import, served by a real server on loopback, exported by
// vtim-inspect and read back by GDAL. The reference is the ESRI ASCII file itself,
// parsed here without GDAL: its extent (cell edges, pixel-is-area), its pixel
// values and its NODATA pixels.
#include <gdal_priv.h>
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "import/import_support.h"
#include "support/temp_dir.h"
#include "vtim/server/server.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim {
namespace {

using testing::CommandResult;
using testing::Import;
using testing::Shell;
using testing::TempDir;
using testing::WriteAsc;

std::string Dem(const std::string& name) { return std::string(VTIM_SHARED_DATA_DIR) + "/dem/" + name; }

CommandResult Inspect(const std::string& args) { return Shell(std::string(VTIM_INSPECT_BIN) + " " + args); }

// An ESRI ASCII grid as the file says: header keys (lower case) and rows from the north.
struct AscGrid {
  int cols = 0, rows = 0;
  double x0 = 0, y0 = 0, cell = 0;  // lower-left corner (cell edges) and cell size
  bool has_nodata = false;
  double nodata = 0;
  std::vector<double> z;  // rows * cols, row 0 north
  double At(int col, int row) const { return z[size_t(row) * cols + col]; }
  bool Missing(int col, int row) const { return has_nodata && At(col, row) == nodata; }
  double CentreX(int col) const { return x0 + (col + 0.5) * cell; }
  double CentreY(int row) const { return y0 + (rows - 0.5 - row) * cell; }
};

AscGrid ReadAscText(const std::string& path) {
  AscGrid g;
  std::ifstream in(path);
  std::string key;
  for (int k = 0; k < 6 && in >> key; ++k) {
    for (char& c : key) c = char(std::tolower(static_cast<unsigned char>(c)));
    if (std::isdigit(static_cast<unsigned char>(key[0])) || key[0] == '-' || key[0] == '.') {
      g.z.push_back(std::stod(key));
      break;
    }
    double v = 0;
    in >> v;
    if (key == "ncols") g.cols = int(v);
    if (key == "nrows") g.rows = int(v);
    if (key == "xllcorner") g.x0 = v;
    if (key == "yllcorner") g.y0 = v;
    if (key == "cellsize") g.cell = v;
    if (key == "nodata_value") {
      g.has_nodata = true;
      g.nodata = v;
    }
  }
  double v;
  while (in >> v) g.z.push_back(v);
  EXPECT_EQ(g.z.size(), size_t(g.cols) * g.rows) << path;
  return g;
}

// A real server on loopback over `db`, and a stub to it.
class Served {
 public:
  explicit Served(const std::string& db) {
    ServerOptions o;
    o.db_path = db;
    o.listen = "127.0.0.1:0";
    o.backend = Backend::kCpu;
    auto server = Server::Start(o);
    EXPECT_TRUE(server.ok()) << server.status().ToString();
    if (!server.ok()) return;
    server_ = std::move(server).value();
    stub_ = v1::Terrain::NewStub(grpc::CreateChannel(server_->address(), grpc::InsecureChannelCredentials()));
  }
  ~Served() {
    if (!server_) return;
    server_->Shutdown();
    server_->Wait();
  }
  bool ok() const { return server_ != nullptr; }

  grpc::Status Query(const std::string& terrain, const std::vector<double>& x, const std::vector<double>& y,
                     uint32_t fields, v1::QueryResponse* out) {
    v1::QueryRequest req;
    req.set_terrain(terrain);
    req.set_fields(fields);
    for (size_t k = 0; k < x.size(); ++k) {
      req.add_x(x[k]);
      req.add_y(y[k]);
    }
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(30));
    return stub_->Query(&ctx, req, out);
  }
  // A session with no wheels on `terrain` (for ApplyLoads); its id, or empty.
  std::string OpenSession(const std::string& terrain) {
    v1::OpenSessionRequest req;
    req.set_name("loads");
    req.set_terrain(terrain);
    v1::OpenSessionResponse resp;
    grpc::ClientContext ctx;
    const grpc::Status s = stub_->OpenSession(&ctx, req, &resp);
    EXPECT_TRUE(s.ok()) << s.error_message();
    return resp.session();
  }
  // Loads of 5 cm at 400 kPa at the points (world m).
  grpc::Status ApplyLoads(const std::string& session, const std::vector<std::pair<double, double>>& at,
                          v1::ApplyLoadsResponse* out) {
    v1::ApplyLoadsRequest req;
    req.set_session(session);
    req.set_dt(0.05);
    for (const auto& [x, y] : at) {
      v1::SurfaceLoad* l = req.add_loads();
      l->set_x(x);
      l->set_y(y);
      l->set_area(0.0025);
      l->set_fz(0.0025 * 400e3);
    }
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    return stub_->ApplyLoads(&ctx, req, out);
  }
  grpc::Status Info(const std::string& terrain, v1::TerrainInfo* out) {
    v1::GetTerrainInfoRequest req;
    req.set_terrain(terrain);
    grpc::ClientContext ctx;
    return stub_->GetTerrainInfo(&ctx, req, out);
  }

 private:
  std::unique_ptr<Server> server_;
  std::unique_ptr<v1::Terrain::Stub> stub_;
};

// The raster's whole extent is served: the extent the server reports is the file's
// (cell edges), and points in the outer half cell, up to the raster's own edge, are
// answered with the edge pixel's ground; a point beyond the edge is OUT_OF_RANGE.
TEST(DemGeometry, TheOuterHalfCellOfARealDemIsServed) {
  const std::string path = Dem("bijou_gully_subset_5m.asc");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no real data at " << path;
  const AscGrid asc = ReadAscText(path);
  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  const CommandResult r = Import("dem --db " + db + " --terrain gully --file " + path);
  ASSERT_EQ(r.code, 0) << r.output;
  Served served(db);
  ASSERT_TRUE(served.ok());
  v1::TerrainInfo info;
  ASSERT_TRUE(served.Info("gully", &info).ok());
  const double x1 = asc.x0 + asc.cols * asc.cell, y1 = asc.y0 + asc.rows * asc.cell;
  EXPECT_NEAR(info.extent().min_x(), asc.x0, 1e-9);
  EXPECT_NEAR(info.extent().min_y(), asc.y0, 1e-9);
  EXPECT_NEAR(info.extent().max_x(), x1, 1e-9);
  EXPECT_NEAR(info.extent().max_y(), y1, 1e-9);

  // Points between each corner pixel's centre and the raster's corner, and on the
  // middle of each edge, a quarter cell and a hair inside the edge.
  const double q = 0.25 * asc.cell, e = 1e-6;
  const int last_c = asc.cols - 1, last_r = asc.rows - 1, mid_c = asc.cols / 2, mid_r = asc.rows / 2;
  struct Probe {
    double x, y;
    int col, row;  // the pixel holding it
  };
  const std::vector<Probe> probes = {
      {asc.x0 + q, asc.y0 + q, 0, last_r},       {x1 - q, asc.y0 + q, last_c, last_r},
      {asc.x0 + q, y1 - q, 0, 0},                {x1 - q, y1 - q, last_c, 0},
      {asc.x0 + e, asc.y0 + e, 0, last_r},       {x1 - e, y1 - e, last_c, 0},
      {asc.x0, asc.CentreY(mid_r), 0, mid_r},    {x1, asc.CentreY(mid_r), last_c, mid_r},
      {asc.CentreX(mid_c), asc.y0, mid_c, last_r}, {asc.CentreX(mid_c), y1, mid_c, 0},
  };
  std::vector<double> x, y;
  for (const Probe& p : probes) {
    x.push_back(p.x);
    y.push_back(p.y);
  }
  v1::QueryResponse resp;
  const grpc::Status s = served.Query("gully", x, y, v1::QUERY_FIELD_UNDISTURBED_HEIGHT | v1::QUERY_FIELD_NORMAL, &resp);
  ASSERT_TRUE(s.ok()) << s.error_message();
  ASSERT_EQ(resp.undisturbed_height_size(), int(probes.size()));
  for (size_t k = 0; k < probes.size(); ++k) {
    const Probe& p = probes[k];
    // Corner probes lie beyond the corner pixel's centre in both directions, edge
    // probes on the edge pixel's outward line: the pixel's own value.
    EXPECT_NEAR(resp.undisturbed_height(int(k)), asc.At(p.col, p.row), 1e-3) << k;
    EXPECT_GT(resp.normal_z(int(k)), 0.5f) << k;
  }
  // The edge pixel's outward half: level in the outward direction.
  v1::QueryResponse pair;
  ASSERT_TRUE(served.Query("gully", {asc.x0 + 0.1 * asc.cell, asc.x0 + 0.45 * asc.cell},
                           {asc.CentreY(mid_r), asc.CentreY(mid_r)}, v1::QUERY_FIELD_UNDISTURBED_HEIGHT, &pair)
                  .ok());
  EXPECT_NEAR(pair.undisturbed_height(0), pair.undisturbed_height(1), 1e-6);
  EXPECT_NEAR(pair.undisturbed_height(0), asc.At(0, mid_r), 1e-3);

  // Beyond the raster's edge: refused, naming the served extent.
  for (const auto& [bx, by] : std::vector<std::pair<double, double>>{
           {asc.x0 - 0.01, asc.CentreY(mid_r)}, {x1 + 0.01, asc.CentreY(mid_r)}, {asc.CentreX(mid_c), y1 + 0.01}}) {
    v1::QueryResponse out;
    const grpc::Status refused = served.Query("gully", {bx}, {by}, 0, &out);
    EXPECT_EQ(refused.error_code(), grpc::StatusCode::OUT_OF_RANGE) << bx << ", " << by;
    EXPECT_NE(refused.error_message().find("x in [0, "), std::string::npos) << refused.error_message();
  }
}

// Loads in the outer half pixel, where queries are answered with the edge's ground,
// are applied there too: ApplyLoads is accepted, the rut is there and queries at the
// loads see it. A load there acts where that ground is answered from, the nearest
// point of the nodes' rectangle: the step is the one of the same loads placed there
// (same sinkage and energy), and the ground farther in is untouched.
TEST(DemGeometry, ALoadInTheOuterHalfPixelOfARealDemIsApplied) {
  const std::string path = Dem("bijou_gully_subset_5m.asc");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no real data at " << path;
  const AscGrid asc = ReadAscText(path);
  TempDir dir;
  const std::string margin_db = dir.File("margin.sqlite"), edge_db = dir.File("edge.sqlite");
  for (const std::string& db : {margin_db, edge_db}) {
    const CommandResult r = Import("dem --db " + db + " --terrain gully --file " + path);
    ASSERT_EQ(r.code, 0) << r.output;
  }
  // A 4 x 4 patch in the west edge's outer half pixel, mid height: 0.1 to 0.13
  // pixels in from the raster's edge (the edge pixel's centre is half a pixel in).
  const double x = asc.x0 + 0.1 * asc.cell, y = asc.CentreY(asc.rows / 2);
  const double edge_x = asc.CentreX(0);  // the nodes' rectangle's west edge
  std::vector<std::pair<double, double>> margin, edge;
  for (int j = 0; j < 4; ++j) {
    for (int i = 0; i < 4; ++i) {
      margin.emplace_back(x + 0.05 * i, y + 0.05 * j);
      edge.emplace_back(edge_x, y + 0.05 * j);
    }
  }
  v1::ApplyLoadsResponse in_margin, on_edge;
  v1::QueryResponse seen, inside;
  {
    Served served(margin_db);
    ASSERT_TRUE(served.ok());
    const std::string session = served.OpenSession("gully");
    ASSERT_FALSE(session.empty());
    const grpc::Status s = served.ApplyLoads(session, margin, &in_margin);
    ASSERT_TRUE(s.ok()) << s.error_code() << ": " << s.error_message();
    ASSERT_EQ(in_margin.loads_size(), 16);
    EXPECT_GT(in_margin.max_sinkage(), 1e-4);
    EXPECT_GT(in_margin.vertical_energy(), 0);
    std::vector<double> qx, qy;
    for (const auto& [px, py] : margin) {
      qx.push_back(px);
      qy.push_back(py);
    }
    ASSERT_TRUE(served.Query("gully", qx, qy, v1::QUERY_FIELD_HEIGHT_CHANGE, &seen).ok());
    // A metre in from the edge node line, beyond the loads' reach: untouched.
    ASSERT_TRUE(served.Query("gully", {edge_x + 1.0}, {y + 0.1}, v1::QUERY_FIELD_HEIGHT_CHANGE, &inside).ok());
  }
  ASSERT_EQ(seen.height_change_size(), 16);
  for (int k = 0; k < 16; ++k) EXPECT_LT(seen.height_change(k), -1e-4) << k;  // the rut, under the loads
  EXPECT_EQ(inside.height_change(0), 0.0f);
  {
    Served served(edge_db);
    ASSERT_TRUE(served.ok());
    const std::string session = served.OpenSession("gully");
    ASSERT_TRUE(served.ApplyLoads(session, edge, &on_edge).ok());
  }
  EXPECT_NEAR(in_margin.max_sinkage(), on_edge.max_sinkage(), 1e-6 * on_edge.max_sinkage());
  EXPECT_NEAR(in_margin.vertical_energy(), on_edge.vertical_energy(), 1e-6 * on_edge.vertical_energy());
}

// Reads band 1 of a GeoTIFF: size, geotransform and values (row 0 north).
struct Tiff {
  int nx = 0, ny = 0;
  double t[6] = {};
  std::vector<float> v;
  bool ok = false;
};
Tiff ReadTiff(const std::string& path) {
  GDALAllRegister();
  Tiff out;
  GDALDataset* ds = static_cast<GDALDataset*>(GDALOpen(path.c_str(), GA_ReadOnly));
  if (!ds) return out;
  out.nx = ds->GetRasterXSize();
  out.ny = ds->GetRasterYSize();
  ds->GetGeoTransform(out.t);
  out.v.resize(size_t(out.nx) * out.ny);
  out.ok = ds->GetRasterBand(1)->RasterIO(GF_Read, 0, 0, out.nx, out.ny, out.v.data(), out.nx, out.ny, GDT_Float32, 0,
                                          0) == CE_None;
  GDALClose(ds);
  return out;
}

// vtim-inspect export --grid source writes the DEM's own grid (origin, pixel size,
// size) and, at its pixel centres, the DEM's values; --layer filled its NODATA.
TEST(DemGeometry, AnExportOnTheSourceGridReproducesTheDem) {
  for (const std::string name : {"bijou_gully_subset_5m.asc", "west_bijou_gully.asc"}) {
    const std::string path = Dem(name);
    if (!std::filesystem::exists(path)) GTEST_SKIP() << "no real data at " << path;
    const AscGrid asc = ReadAscText(path);
    TempDir dir;
    const std::string db = dir.File("t.sqlite"), relief = dir.File("relief.tif"), filled = dir.File("filled.tif");
    const CommandResult r = Import("dem --db " + db + " --terrain dem --file " + path);
    ASSERT_EQ(r.code, 0) << r.output;
    const CommandResult e = Inspect("export --db " + db + " --terrain dem --snapshot pristine --format geotiff "
                                    "--layer relief --grid source --out " + relief);
    ASSERT_EQ(e.code, 0) << e.output;
    const CommandResult f = Inspect("export --db " + db + " --terrain dem --format geotiff --layer filled "
                                    "--grid source --out " + filled);
    ASSERT_EQ(f.code, 0) << f.output;
    const Tiff t = ReadTiff(relief), m = ReadTiff(filled);
    ASSERT_TRUE(t.ok && m.ok) << name;
    EXPECT_EQ(t.nx, asc.cols) << name;
    EXPECT_EQ(t.ny, asc.rows) << name;
    EXPECT_NEAR(t.t[0], asc.x0, 1e-6) << name;
    EXPECT_NEAR(t.t[1], asc.cell, 1e-9) << name;
    EXPECT_NEAR(t.t[3], asc.y0 + asc.rows * asc.cell, 1e-6) << name;
    EXPECT_NEAR(t.t[5], -asc.cell, 1e-9) << name;
    size_t compared = 0, missing = 0;
    double worst = 0;
    for (int row = 0; row < asc.rows; ++row) {
      for (int col = 0; col < asc.cols; ++col) {
        const size_t k = size_t(row) * asc.cols + col;
        EXPECT_EQ(m.v[k], asc.Missing(col, row) ? 1.0f : 0.0f) << name << " column " << col << " row " << row;
        if (asc.Missing(col, row)) {
          ++missing;
          continue;
        }
        worst = std::max(worst, std::fabs(double(t.v[k]) - asc.At(col, row)));
        ++compared;
      }
    }
    EXPECT_LT(worst, 1e-3) << name;  // float32 world heights of ~1700 m: 1e-4 m steps
    EXPECT_GT(compared, size_t(asc.cols) * asc.rows / 4) << name;
    std::printf("%s: %zu pixels compared, largest difference %.3g m; %zu NODATA pixels marked filled\n", name.c_str(),
                compared, worst, missing);
  }
}

// The real survey's NODATA: Query says, per point, whether its ground was measured
// or filled; the points are the pixel centres and points near the corners of
// pixels, each answered as the pixel holding it.
TEST(DemNodata, QueryTellsFilledGroundFromMeasuredGround) {
  const std::string path = Dem("west_bijou_gully.asc");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no real data at " << path;
  const AscGrid asc = ReadAscText(path);
  ASSERT_TRUE(asc.has_nodata);
  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  const CommandResult r = Import("dem --db " + db + " --terrain gully --file " + path);
  ASSERT_EQ(r.code, 0) << r.output;
  Served served(db);
  ASSERT_TRUE(served.ok());
  std::vector<double> x, y;
  std::vector<bool> want;
  size_t missing = 0;
  const double d = 0.4 * asc.cell;
  for (int row = 0; row < asc.rows; ++row) {
    for (int col = 0; col < asc.cols; ++col) {
      missing += asc.Missing(col, row) ? 1 : 0;
      for (const auto& [ox, oy] : std::vector<std::pair<double, double>>{{0, 0}, {-d, -d}, {d, d}, {d, -d}}) {
        x.push_back(asc.CentreX(col) + ox);
        y.push_back(asc.CentreY(row) + oy);
        want.push_back(asc.Missing(col, row));
      }
    }
  }
  ASSERT_GT(missing, 0u);
  EXPECT_NE(r.output.find("filled " + std::to_string(missing) + " NODATA nodes"), std::string::npos) << r.output;
  for (uint32_t fields : {uint32_t(v1::QUERY_FIELD_GROUND_FILLED), uint32_t(v1::QUERY_FIELD_ALL)}) {
    v1::QueryResponse resp;
    const grpc::Status s = served.Query("gully", x, y, fields, &resp);
    ASSERT_TRUE(s.ok()) << s.error_message();
    ASSERT_EQ(resp.ground_filled_size(), int(x.size()));
    size_t wrong = 0;
    for (size_t k = 0; k < x.size(); ++k) wrong += resp.ground_filled(int(k)) != want[k] ? 1 : 0;
    EXPECT_EQ(wrong, 0u) << "fields " << fields;
  }
  // A field not asked for stays empty.
  v1::QueryResponse heights;
  ASSERT_TRUE(served.Query("gully", x, y, v1::QUERY_FIELD_HEIGHT, &heights).ok());
  EXPECT_EQ(heights.ground_filled_size(), 0);
}

// A DEM without NODATA answers "measured" everywhere.
TEST(DemNodata, ADemWithoutNodataIsMeasuredEverywhere) {
  TempDir dir;
  const std::string asc = dir.File("plane.asc"), db = dir.File("t.sqlite");
  WriteAsc(asc, 8, 6, 100, 200, 2.0, -9999, [](double x, double) { return 0.1 * x; });
  ASSERT_EQ(Import("dem --db " + db + " --terrain plane --file " + asc).code, 0);
  Served served(db);
  ASSERT_TRUE(served.ok());
  v1::QueryResponse resp;
  ASSERT_TRUE(served.Query("plane", {100.0, 105.3, 116.0}, {200.0, 207.7, 212.0}, 0, &resp).ok());
  ASSERT_EQ(resp.ground_filled_size(), 3);
  for (bool f : resp.ground_filled()) EXPECT_FALSE(f);
}

// --nodata refuse: a raster with NODATA is an error naming the file, the count and
// the first NODATA pixel, and nothing is written (a terrain already stored stays).
TEST(DemNodata, RefusingNodataNamesTheFileTheCountAndTheFirstPixel) {
  TempDir dir;
  const std::string holes = dir.File("holes.asc"), plane = dir.File("plane.asc"), db = dir.File("t.sqlite");
  WriteAsc(holes, 20, 20, 0, 0, 1.0, -9999, [](double x, double y) {
    return (std::fabs(x - 10) < 3 && std::fabs(y - 10) < 3) ? -9999 : 10.0 + 0.1 * x;
  });
  WriteAsc(plane, 20, 20, 0, 0, 1.0, -9999, [](double x, double) { return 10.0 + 0.1 * x; });
  ASSERT_EQ(Import("dem --db " + db + " --terrain first --file " + plane + " --nodata refuse").code, 0);
  const CommandResult r = Import("dem --db " + db + " --terrain holes --file " + holes + " --nodata refuse");
  EXPECT_EQ(r.code, 1) << r.output;
  // 6 x 6 pixels, centres 7.5 .. 12.5; the first in the file's order: column 7, row 7.
  EXPECT_NE(r.output.find(holes + ": 36 of 400 pixels are NODATA, the first at (column 7, row 7)"), std::string::npos)
      << r.output;
  const CommandResult bad = Import("dem --db " + db + " --terrain holes --file " + holes + " --nodata drop");
  EXPECT_EQ(bad.code, 2) << "a bad value is a bad command line: " << bad.output;
  EXPECT_NE(bad.output.find("--nodata: drop not in {fill,refuse}"), std::string::npos) << bad.output;
  auto store = testing::Open(db);
  EXPECT_EQ(store->FindTerrain("holes").status().code(), Status::Code::kNotFound);
  StatusOr<TerrainInfo> first = store->FindTerrain("first");
  ASSERT_TRUE(first.ok());
  EXPECT_EQ(first->filled_nodes, 0);
  // The default fills them, and says how many it marked.
  const CommandResult filled = Import("dem --db " + db + " --terrain holes --file " + holes);
  EXPECT_EQ(filled.code, 0) << filled.output;
  EXPECT_NE(filled.output.find("filled 36 NODATA nodes"), std::string::npos) << filled.output;
  store = testing::Open(db);
  EXPECT_EQ(store->FindTerrain("holes")->filled_nodes, 36);
}

// vtim-inspect map --layer filled draws the mask; the PNG is made and the report
// gives the layer's range (0 to 1 where some ground was filled).
TEST(DemNodata, InspectMapsTheFilledGround) {
  const std::string path = Dem("west_bijou_gully.asc");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no real data at " << path;
  TempDir dir;
  const std::string db = dir.File("t.sqlite"), png = dir.File("filled.png");
  ASSERT_EQ(Import("dem --db " + db + " --terrain gully --file " + path).code, 0);
  const CommandResult m = Inspect("map --db " + db + " --terrain gully --layer filled --grid source --out " + png);
  ASSERT_EQ(m.code, 0) << m.output;
  EXPECT_TRUE(std::filesystem::exists(png));
  EXPECT_NE(m.output.find("filled from 0 to 1"), std::string::npos) << m.output;
}

}  // namespace
}  // namespace vtim
