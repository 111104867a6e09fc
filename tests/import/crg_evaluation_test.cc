// vtim-import crg, then a real server on loopback over the database it wrote: the
// heights (and slopes) the server answers between the road's nodes against OpenCRG's
// evaluation. The reference is the test's own reimplementation of OpenCRG's C API
// (crgEvalxy2uv, then crgEvaluv2z), in double precision: a point's (u, v) from the
// reference line's segments (from the nearest reference point, the cell between the
// normals of the chords through its two cross sections; v the distance from the
// segment's line, u by OpenCRG's ta / (ta + tb)), then z bilinear in (u, v) from the
// file's grid values plus the reference line's z and banking, interpolated in u. The
// test points are spread over the road's cells; the reader and the reference line
// are the importer's (crg_import_test checks their node values against the files).
#include <grpcpp/grpcpp.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "crg_reference_line.h"
#include "import/import_support.h"
#include "opencrg.h"
#include "support/temp_dir.h"
#include "vtim/server/server.h"
#include "vtim/v1/terrain.grpc.pb.h"

namespace vtim {
namespace {

using testing::Import;
using testing::TempDir;

constexpr double kOpenCrgTolerance = 1e-3;  // m: the bound between vtim and OpenCRG
// Slopes, relative to 1 + |slope|: float evaluation of cells 1 cm long (the Belgian block).
constexpr double kSlopeTolerance = 1e-2;

std::string Crg(const std::string& name) { return std::string(VTIM_SHARED_DATA_DIR) + "/opencrg/" + name; }

// A point of the road between its nodes, and OpenCRG's height and slopes there.
struct RoadPoint {
  double x = 0, y = 0, z = 0;
  double dzdx = 0, dzdy = 0;
};

// OpenCRG's evaluation of a road, reimplemented from its C API's definition.
class OpenCrgReference {
 public:
  OpenCrgReference(const tools::CrgRoad& road, const tools::CrgReferenceLine& line) : road_(road), line_(line) {}

  // OpenCRG's z at (x, y); false where the point is beyond the road's ends or edges.
  bool Height(double x, double y, double* z) const {
    const std::vector<double>&X = line_.x, &Y = line_.y;
    const size_t n = X.size();
    // The globally nearest reference point, then up and down the line.
    size_t i = 0;
    double best = INFINITY;
    for (size_t k = 0; k < n; ++k) {
      const double d = (x - X[k]) * (x - X[k]) + (y - Y[k]) * (y - Y[k]);
      if (d < best) best = d, i = k;
    }
    if (i < 1) i = 1;
    while (i < n - 1 && (x - X[i]) * (X[i + 1] - X[i - 1]) + (y - Y[i]) * (Y[i + 1] - Y[i - 1]) > 0) ++i;
    while (i > 1) {
      const size_t i0 = i - 2;
      if ((x - X[i - 1]) * (X[i] - X[i0]) + (y - Y[i - 1]) * (Y[i] - Y[i0]) < 0) --i; else break;
    }
    const size_t i0 = i >= 2 ? i - 2 : 0, i3 = std::min(i + 1, n - 1);
    const double x1 = X[i - 1], y1 = Y[i - 1], x2 = X[i], y2 = Y[i];
    const double ta = ((X[i] - X[i0]) * (x - x1) + (Y[i] - Y[i0]) * (y - y1)) /
                      ((X[i] - X[i0]) * (x2 - x1) + (Y[i] - Y[i0]) * (y2 - y1));
    const double tb = ((X[i3] - x1) * (x2 - x) + (Y[i3] - y1) * (y2 - y)) /
                      ((X[i3] - x1) * (x2 - x1) + (Y[i3] - y1) * (y2 - y1));
    const double inc = road_.u_increment;
    const double u = (double(i) - 1) * inc + ta / (ta + tb) * inc;  // from the first cross section
    const double v = ((x2 - x1) * (y - y1) - (y2 - y1) * (x - x1)) / std::hypot(x2 - x1, y2 - y1);
    const std::vector<double>& V = road_.v;
    if (!(u >= 0 && u <= (double(n) - 1) * inc && v >= V.front() && v <= V.back())) return false;
    // crgEvaluv2z: the cell in u and v, bilinear grid values, then reference z and banking.
    double fu = u / inc;
    size_t iu = size_t(fu);
    if (iu >= n - 1) {
      iu = n - 2;
      fu = 1;
    } else {
      fu -= double(iu);
    }
    size_t iv = 0;
    while (iv + 2 < V.size() && v >= V[iv + 1]) ++iv;
    const double fv = (v - V[iv]) / (V[iv + 1] - V[iv]);
    const int r = int(iu), c = int(iv);
    const double z00 = road_.Z(r, c), z10 = road_.Z(r + 1, c), z01 = road_.Z(r, c + 1), z11 = road_.Z(r + 1, c + 1);
    *z = (1 - fu) * ((1 - fv) * z00 + fv * z01) + fu * ((1 - fv) * z10 + fv * z11);
    *z += line_.z[iu] + fu * (line_.z[iu + 1] - line_.z[iu]);
    *z += (line_.banking[iu] + fu * (line_.banking[iu + 1] - line_.banking[iu])) * v;
    return true;
  }

 private:
  const tools::CrgRoad& road_;
  const tools::CrgReferenceLine& line_;
};

// Points at (t, s) inside cells of the road's grid (placed by the importer's
// reference line: the cell's bilinear patch in x, y), and OpenCRG's height there and
// its slopes (central differences 10 um apart). `per_cell` random points in each of
// `cells` random cells (all cells when cells is 0). `repair`: --repair crlf.
std::vector<RoadPoint> PointsBetweenNodes(const std::string& path, size_t cells, int per_cell, bool repair = false) {
  tools::CrgReadOptions read;
  read.restore_carriage_returns = repair;
  StatusOr<tools::CrgRoad> road = tools::ReadCrgFile(path, read);
  EXPECT_TRUE(road.ok()) << road.status().ToString();
  if (!road.ok()) return {};
  const tools::CrgReferenceLine line = tools::BuildReferenceLine(*road);
  const OpenCrgReference opencrg(*road, line);
  const int rows = road->rows, nv = int(road->v.size());
  std::mt19937 rng(14);
  std::uniform_real_distribution<double> unit(0.02, 0.98);
  std::vector<std::pair<int, int>> chosen;
  if (cells == 0) {
    for (int r = 0; r + 1 < rows; ++r) {
      for (int c = 0; c + 1 < nv; ++c) chosen.emplace_back(r, c);
    }
  } else {
    std::uniform_int_distribution<int> row(0, rows - 2), col(0, nv - 2);
    for (size_t k = 0; k < cells; ++k) chosen.emplace_back(row(rng), col(rng));
  }
  std::vector<RoadPoint> points;
  const double h = 1e-5;
  for (const auto& [r, c] : chosen) {
    // Corners: a = (r, c), b = (r + 1, c), cc = (r + 1, c + 1), d = (r, c + 1).
    const double ax = line.NodeX(size_t(r), road->v[size_t(c)]), ay = line.NodeY(size_t(r), road->v[size_t(c)]);
    const double bx = line.NodeX(size_t(r + 1), road->v[size_t(c)]), by = line.NodeY(size_t(r + 1), road->v[size_t(c)]);
    const double cx = line.NodeX(size_t(r + 1), road->v[size_t(c + 1)]);
    const double cy = line.NodeY(size_t(r + 1), road->v[size_t(c + 1)]);
    const double dx = line.NodeX(size_t(r), road->v[size_t(c + 1)]), dy = line.NodeY(size_t(r), road->v[size_t(c + 1)]);
    for (int k = 0; k < per_cell; ++k) {
      const double t = unit(rng), s = unit(rng);  // t along u, s along v
      const double wa = (1 - t) * (1 - s), wb = t * (1 - s), wc = t * s, wd = (1 - t) * s;
      RoadPoint p;
      p.x = wa * ax + wb * bx + wc * cx + wd * dx;
      p.y = wa * ay + wb * by + wc * cy + wd * dy;
      double e = 0, w = 0, nn = 0, so = 0;
      const bool on = opencrg.Height(p.x, p.y, &p.z) && opencrg.Height(p.x + h, p.y, &e) &&
                      opencrg.Height(p.x - h, p.y, &w) && opencrg.Height(p.x, p.y + h, &nn) &&
                      opencrg.Height(p.x, p.y - h, &so);
      EXPECT_TRUE(on) << "cell (" << r << ", " << c << ") at (" << p.x << ", " << p.y << ")";
      if (!on) continue;
      p.dzdx = (e - w) / (2 * h);
      p.dzdy = (nn - so) / (2 * h);
      points.push_back(p);
    }
  }
  return points;
}

// What a real server answers for points: undisturbed heights, and slopes from its normals.
struct Answers {
  std::vector<double> height, dzdx, dzdy;
};

// The undisturbed heights and slopes a real server answers for `points` on `terrain`.
Answers ServedHeights(const std::string& db, const std::string& terrain, const std::vector<RoadPoint>& points) {
  ServerOptions o;
  o.db_path = db;
  o.listen = "127.0.0.1:0";
  o.backend = Backend::kCpu;
  o.engine.max_query_points = 100000;
  auto server = Server::Start(o);
  EXPECT_TRUE(server.ok()) << server.status().ToString();
  if (!server.ok()) return {};
  Answers out;
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  auto stub = v1::Terrain::NewStub(
      grpc::CreateCustomChannel((*server)->address(), grpc::InsecureChannelCredentials(), args));
  for (size_t first = 0; first < points.size(); first += 100000) {
    v1::QueryRequest req;
    req.set_terrain(terrain);
    req.set_fields(v1::QUERY_FIELD_UNDISTURBED_HEIGHT | v1::QUERY_FIELD_NORMAL);
    for (size_t k = first; k < std::min(points.size(), first + 100000); ++k) {
      req.add_x(points[k].x);
      req.add_y(points[k].y);
    }
    v1::QueryResponse resp;
    grpc::ClientContext ctx;
    ctx.set_deadline(std::chrono::system_clock::now() + std::chrono::seconds(60));
    const grpc::Status s = stub->Query(&ctx, req, &resp);
    EXPECT_TRUE(s.ok()) << s.error_message();
    if (!s.ok()) break;
    out.height.insert(out.height.end(), resp.undisturbed_height().begin(), resp.undisturbed_height().end());
    for (int k = 0; k < resp.normal_z_size(); ++k) {
      out.dzdx.push_back(-double(resp.normal_x(k)) / resp.normal_z(k));
      out.dzdy.push_back(-double(resp.normal_y(k)) / resp.normal_z(k));
    }
  }
  (*server)->Shutdown();
  (*server)->Wait();
  return out;
}

// Whether the server answers each point's ground as filled (Query's ground_filled).
std::vector<bool> ServedFilled(const std::string& db, const std::string& terrain, const std::vector<RoadPoint>& points) {
  ServerOptions o;
  o.db_path = db;
  o.listen = "127.0.0.1:0";
  o.backend = Backend::kCpu;
  auto server = Server::Start(o);
  EXPECT_TRUE(server.ok()) << server.status().ToString();
  if (!server.ok()) return {};
  auto stub = v1::Terrain::NewStub(grpc::CreateChannel((*server)->address(), grpc::InsecureChannelCredentials()));
  v1::QueryRequest req;
  req.set_terrain(terrain);
  req.set_fields(v1::QUERY_FIELD_GROUND_FILLED);
  for (const RoadPoint& p : points) {
    req.add_x(p.x);
    req.add_y(p.y);
  }
  v1::QueryResponse resp;
  grpc::ClientContext ctx;
  const grpc::Status s = stub->Query(&ctx, req, &resp);
  EXPECT_TRUE(s.ok()) << s.error_message();
  (*server)->Shutdown();
  (*server)->Wait();
  return std::vector<bool>(resp.ground_filled().begin(), resp.ground_filled().end());
}

struct Deviation {
  double worst = 0;  // m
  size_t at = 0;     // index of the worst point
};

Deviation Compare(const std::vector<RoadPoint>& points, const Answers& served) {
  Deviation d;
  EXPECT_EQ(served.height.size(), points.size());
  for (size_t k = 0; k < std::min(points.size(), served.height.size()); ++k) {
    const double e = std::fabs(served.height[k] - points[k].z);
    if (e > d.worst) d = {e, k};
  }
  return d;
}

// The largest difference of the served slopes (from the normals) from OpenCRG's,
// relative to 1 + |OpenCRG's slope|.
Deviation CompareSlopes(const std::vector<RoadPoint>& points, const Answers& served) {
  Deviation d;
  EXPECT_EQ(served.dzdx.size(), points.size());
  for (size_t k = 0; k < std::min(points.size(), served.dzdx.size()); ++k) {
    const RoadPoint& p = points[k];
    const double e = std::max(std::fabs(served.dzdx[k] - p.dzdx) / (1 + std::fabs(p.dzdx)),
                              std::fabs(served.dzdy[k] - p.dzdy) / (1 + std::fabs(p.dzdy)));
    if (e > d.worst) d = {e, k};
  }
  return d;
}

// A straight LRFI road along x, 10 m long with cross sections every 0.5 m, 2 m wide
// with long sections every 0.5 m; the ground is level at 0 up to u = 4.5 m and at
// `step` m from u = 5 m on: a step of one cell.
void WriteSteppedRoad(const std::string& path, double step) {
  std::ofstream out(path);
  out << "$CT\nA straight road with a sharp step (vtim test)\n$ROAD_CRG\n"
      << "REFERENCE_LINE_START_U = 0.0\nREFERENCE_LINE_END_U = 10.0\nREFERENCE_LINE_INCREMENT = 0.5\n"
      << "REFERENCE_LINE_START_X = 100.0\nREFERENCE_LINE_START_Y = 200.0\nREFERENCE_LINE_START_PHI = 0.0\n"
      << "LONG_SECTION_V_RIGHT = -1.0\nLONG_SECTION_V_LEFT = 1.0\nLONG_SECTION_V_INCREMENT = 0.5\n"
      << "$KD_DEFINITION\n#:LRFI\n";
  for (int c = 1; c <= 5; ++c) out << "D:long section " << c << ",m\n";
  out << "$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$$\n";
  for (int r = 0; r <= 20; ++r) {
    char row[64];
    const double z = r * 0.5 >= 5.0 ? step : 0.0;
    for (int c = 0; c < 5; ++c) {
      std::snprintf(row, sizeof(row), "%10.4f", z);
      out << row;
    }
    out << "\n";
  }
}

TEST(ImportCrg, SharpStepIsServedAsOpenCrgEvaluatesIt) {
  TempDir dir;
  const std::string road = dir.File("step.crg"), db = dir.File("t.sqlite");
  WriteSteppedRoad(road, 0.2);
  const testing::CommandResult r = Import("crg --db " + db + " --terrain step --file " + road);
  ASSERT_EQ(r.code, 0) << r.output;
  const std::vector<RoadPoint> points = PointsBetweenNodes(road, 0, 4);
  ASSERT_FALSE(points.empty());
  const Deviation d = Compare(points, ServedHeights(db, "step", points));
  EXPECT_LT(d.worst, kOpenCrgTolerance) << "at (" << points[d.at].x << ", " << points[d.at].y
                                        << "), OpenCRG's height " << points[d.at].z;
  // Over the ramp itself the answer is the straight line between its ends, and the
  // level ground beside it stays level (no overshoot before or after the step).
  std::vector<RoadPoint> ramp;
  for (double x : {104.25, 104.4, 104.6, 104.75, 104.9, 105.1, 105.4}) {
    ramp.push_back({x, 200.3, x <= 104.5 ? 0.0 : (x >= 105.0 ? 0.2 : 0.2 * (x - 104.5) / 0.5)});
  }
  const Deviation rd = Compare(ramp, ServedHeights(db, "step", ramp));
  EXPECT_LT(rd.worst, 1e-5) << "at x = " << ramp[rd.at].x;
  // The road is measured ground; the margin around it (1 m by default) is filled.
  const std::vector<RoadPoint> where = {{105.0, 200.3}, {100.2, 199.2}, {109.8, 200.8},
                                        {99.2, 200.0},  {110.8, 200.0}, {105.0, 198.2}};
  EXPECT_EQ(ServedFilled(db, "step", where), (std::vector<bool>{false, false, false, true, true, true}));
}

// The largest differences from OpenCRG at points between the nodes of a real road,
// imported with `spacing` (0: the default, the road's smallest v spacing).
struct RoadDeviation {
  double height = INFINITY;  // m
  double slope = INFINITY;   // relative to 1 + |slope|
};
RoadDeviation RealRoadDeviation(const std::string& name, double spacing) {
  const std::string path = Crg(name);
  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  const bool large = name == "belgian_block.crg";  // a text-mode copy (docs/TOOLS.md)
  std::string command = "crg --db " + db + " --terrain road --file " + path + (large ? " --repair crlf" : "");
  if (spacing > 0) command += " --spacing " + std::to_string(spacing);
  const testing::CommandResult r = Import(command);
  EXPECT_EQ(r.code, 0) << name << ": " << r.output;
  if (r.code != 0) return {};
  const std::vector<RoadPoint> points = PointsBetweenNodes(path, large ? 20000 : 0, large ? 2 : 8, large);
  EXPECT_FALSE(points.empty()) << name;
  if (points.empty()) return {};
  const Answers served = ServedHeights(db, "road", points);
  const Deviation d = Compare(points, served), ds = CompareSlopes(points, served);
  std::printf("%s at %s: %zu points between the nodes, largest difference from OpenCRG %.3g mm at (%.4f, %.4f), "
              "in slope %.3g (relative)\n",
              name.c_str(), spacing > 0 ? (std::to_string(spacing) + " m").c_str() : "the default spacing",
              points.size(), d.worst * 1e3, points[d.at].x, points[d.at].y, ds.worst);
  return {d.worst, ds.worst};
}

// Every real road of the OpenCRG distribution, straight, banked, sloped, curved and
// the measured Belgian block: the server answers OpenCRG's heights between the nodes
// (within 1 mm) and OpenCRG's slopes (the normals come from the same evaluation).
TEST(ImportCrg, RealRoadsAreServedAsOpenCrgEvaluatesThem) {
  for (const std::string name : {"handmade_straight.crg", "handmade_banked.crg", "handmade_sloped.crg",
                                 "handmade_curved.crg", "handmade_curved_minimalist.crg", "belgian_block.crg"}) {
    if (!std::filesystem::exists(Crg(name))) GTEST_SKIP() << "no real data at " << Crg(name);
    const RoadDeviation d = RealRoadDeviation(name, 0);
    EXPECT_LT(d.height, kOpenCrgTolerance) << name;
    EXPECT_LT(d.slope, kSlopeTolerance) << name;
  }
}

// On the road the terrain's grid is not used: a curved road is OpenCRG's at a
// spacing twice and four times the default as well (it was 8.2 mm off at the
// default when the road was resampled onto the grid).
TEST(ImportCrg, ACurvedRoadIsOpenCrgsWhateverTheGridSpacing) {
  const std::string name = "handmade_curved.crg";
  if (!std::filesystem::exists(Crg(name))) GTEST_SKIP() << "no real data at " << Crg(name);
  for (double spacing : {0.5, 1.0}) {
    const RoadDeviation d = RealRoadDeviation(name, spacing);
    EXPECT_LT(d.height, kOpenCrgTolerance) << spacing;
    EXPECT_LT(d.slope, kSlopeTolerance) << spacing;
  }
}

}  // namespace
}  // namespace vtim
