// vtim-import crg, then a real server on loopback over the database it wrote: the
// heights the server answers between the road's nodes against OpenCRG's evaluation,
// bilinear in (u, v) within each cell of the road's grid. The reference here is the
// test's own: the road's nodes (positions and heights, from the importer's reader and
// reference line, whose node values crg_import_test checks against the files), and
// inside a cell the bilinear patch of its four corners.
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

std::string Crg(const std::string& name) { return std::string(VTIM_SHARED_DATA_DIR) + "/opencrg/" + name; }

// A point of the road between its nodes, and OpenCRG's height there.
struct RoadPoint {
  double x = 0, y = 0, z = 0;
};

// Points at (t, s) inside cells of the road's grid: world position and height from
// the bilinear patch of the cell's four corners. `per_cell` random points in each of
// `cells` random cells (all cells when cells is 0). `repair`: --repair crlf.
std::vector<RoadPoint> PointsBetweenNodes(const std::string& path, size_t cells, int per_cell, bool repair = false) {
  tools::CrgReadOptions read;
  read.restore_carriage_returns = repair;
  StatusOr<tools::CrgRoad> road = tools::ReadCrgFile(path, read);
  EXPECT_TRUE(road.ok()) << road.status().ToString();
  if (!road.ok()) return {};
  const tools::CrgReferenceLine line = tools::BuildReferenceLine(*road);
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
  for (const auto& [r, c] : chosen) {
    // Corners: a = (r, c), b = (r + 1, c), cc = (r + 1, c + 1), d = (r, c + 1).
    const double ax = line.NodeX(size_t(r), road->v[size_t(c)]), ay = line.NodeY(size_t(r), road->v[size_t(c)]);
    const double bx = line.NodeX(size_t(r + 1), road->v[size_t(c)]), by = line.NodeY(size_t(r + 1), road->v[size_t(c)]);
    const double cx = line.NodeX(size_t(r + 1), road->v[size_t(c + 1)]);
    const double cy = line.NodeY(size_t(r + 1), road->v[size_t(c + 1)]);
    const double dx = line.NodeX(size_t(r), road->v[size_t(c + 1)]), dy = line.NodeY(size_t(r), road->v[size_t(c + 1)]);
    const double za = tools::CrgNodeHeight(*road, line, r, c), zb = tools::CrgNodeHeight(*road, line, r + 1, c);
    const double zc = tools::CrgNodeHeight(*road, line, r + 1, c + 1), zd = tools::CrgNodeHeight(*road, line, r, c + 1);
    for (int k = 0; k < per_cell; ++k) {
      const double t = unit(rng), s = unit(rng);  // t along u, s along v
      const double wa = (1 - t) * (1 - s), wb = t * (1 - s), wc = t * s, wd = (1 - t) * s;
      points.push_back({wa * ax + wb * bx + wc * cx + wd * dx, wa * ay + wb * by + wc * cy + wd * dy,
                        wa * za + wb * zb + wc * zc + wd * zd});
    }
  }
  return points;
}

// The undisturbed heights a real server answers for `points` on `terrain`.
std::vector<double> ServedHeights(const std::string& db, const std::string& terrain,
                                  const std::vector<RoadPoint>& points) {
  ServerOptions o;
  o.db_path = db;
  o.listen = "127.0.0.1:0";
  o.backend = Backend::kCpu;
  o.engine.max_query_points = 100000;
  auto server = Server::Start(o);
  EXPECT_TRUE(server.ok()) << server.status().ToString();
  if (!server.ok()) return {};
  grpc::ChannelArguments args;
  args.SetMaxReceiveMessageSize(64 << 20);
  auto stub = v1::Terrain::NewStub(
      grpc::CreateCustomChannel((*server)->address(), grpc::InsecureChannelCredentials(), args));
  std::vector<double> heights;
  for (size_t first = 0; first < points.size(); first += 100000) {
    v1::QueryRequest req;
    req.set_terrain(terrain);
    req.set_fields(v1::QUERY_FIELD_UNDISTURBED_HEIGHT);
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
    heights.insert(heights.end(), resp.undisturbed_height().begin(), resp.undisturbed_height().end());
  }
  (*server)->Shutdown();
  (*server)->Wait();
  return heights;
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

Deviation Compare(const std::vector<RoadPoint>& points, const std::vector<double>& served) {
  Deviation d;
  EXPECT_EQ(served.size(), points.size());
  for (size_t k = 0; k < std::min(points.size(), served.size()); ++k) {
    const double e = std::fabs(served[k] - points[k].z);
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

// The largest difference from OpenCRG at points between the nodes of a real road,
// imported with `spacing` (0: the default, the road's smallest v spacing).
double RealRoadDeviation(const std::string& name, double spacing) {
  const std::string path = Crg(name);
  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  const bool large = name == "belgian_block.crg";  // a text-mode copy (docs/TOOLS.md)
  std::string command = "crg --db " + db + " --terrain road --file " + path + (large ? " --repair crlf" : "");
  if (spacing > 0) command += " --spacing " + std::to_string(spacing);
  const testing::CommandResult r = Import(command);
  EXPECT_EQ(r.code, 0) << name << ": " << r.output;
  if (r.code != 0) return INFINITY;
  const std::vector<RoadPoint> points = PointsBetweenNodes(path, large ? 20000 : 0, large ? 2 : 8, large);
  EXPECT_FALSE(points.empty()) << name;
  const Deviation d = Compare(points, ServedHeights(db, "road", points));
  std::printf("%s at %s: %zu points between the nodes, largest difference from OpenCRG %.3g mm at (%.4f, %.4f)\n",
              name.c_str(), spacing > 0 ? (std::to_string(spacing) + " m").c_str() : "the default spacing",
              points.size(), d.worst * 1e3, points.empty() ? 0.0 : points[d.at].x, points.empty() ? 0.0 : points[d.at].y);
  return d.worst;
}

// The smallest v spacing of a road: vtim-import crg's default grid spacing.
double DefaultSpacing(const std::string& name) {
  tools::CrgReadOptions read;
  read.restore_carriage_returns = name == "belgian_block.crg";
  StatusOr<tools::CrgRoad> road = tools::ReadCrgFile(Crg(name), read);
  EXPECT_TRUE(road.ok()) << road.status().ToString();
  double s = INFINITY;
  for (size_t c = 0; road.ok() && c + 1 < road->v.size(); ++c) s = std::min(s, road->v[c + 1] - road->v[c]);
  return s;
}

// Straight roads whose nodes fall on the grid's nodes (their reference line along an
// axis, u and v increments equal): served as OpenCRG evaluates them.
TEST(ImportCrg, RealStraightRoadsAreServedAsOpenCrgEvaluatesThem) {
  for (const std::string name : {"handmade_straight.crg", "handmade_banked.crg", "handmade_sloped.crg"}) {
    if (!std::filesystem::exists(Crg(name))) GTEST_SKIP() << "no real data at " << Crg(name);
    EXPECT_LT(RealRoadDeviation(name, 0), kOpenCrgTolerance) << name;
  }
}

// A curved road is resampled onto the terrain's axis-aligned grid, so between the
// grid's nodes it is not OpenCRG's bilinear patch of the road's own cells; the
// difference shrinks with the spacing (about in proportion: the road's slopes jump
// at its cell edges, which the resampled grid smooths over one of its cells).
TEST(ImportCrg, RealCurvedRoadsComeCloserToOpenCrgWithASmallerSpacing) {
  for (const std::string name : {"handmade_curved.crg", "handmade_curved_minimalist.crg", "belgian_block.crg"}) {
    if (!std::filesystem::exists(Crg(name))) GTEST_SKIP() << "no real data at " << Crg(name);
    const double h = DefaultSpacing(name);
    const double coarse = RealRoadDeviation(name, 0), fine = RealRoadDeviation(name, h / 2);
    EXPECT_LT(fine, 0.75 * coarse) << name;
  }
}

}  // namespace
}  // namespace vtim
