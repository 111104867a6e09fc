// The paper's experiments (their trends) and vtim-lab's CSV commands, run as a user
// runs them.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "experiments.h"
#include "support/temp_dir.h"

namespace vtim::lab {
namespace {

using testing::TempDir;

struct CommandResult {
  int code = -1;
  std::string out, err;
};

CommandResult Lab(const std::string& args, const TempDir& dir) {
  const std::string out = dir.File("stdout.txt"), err = dir.File("stderr.txt");
  const int status = std::system((std::string(VTIM_LAB_BIN) + " " + args + " >" + out + " 2>" + err).c_str());
  CommandResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::ifstream o(out), e(err);
  std::stringstream so, se;
  so << o.rdbuf();
  se << e.rdbuf();
  r.out = so.str();
  r.err = se.str();
  return r;
}

TEST(PaperTable1, SlowerPassesCompactMoreWithTheSamePeakPowerMostlyFromTheFirstLoads) {
  std::vector<StrykerResult> r;
  for (double v : {1.5, 3.0, 6.0}) {
    StrykerOptions o;
    o.speed = v;
    r.push_back(RunStrykerPasses(o));
  }
  for (size_t i = 0; i + 1 < r.size(); ++i) {
    EXPECT_GT(r[i].displacement, r[i + 1].displacement) << "more displacement at the slower speed";
    EXPECT_GT(r[i].energy, r[i + 1].energy) << "more energy at the slower speed";
  }
  const double lo = std::min({r[0].peak_power, r[1].peak_power, r[2].peak_power});
  const double hi = std::max({r[0].peak_power, r[1].peak_power, r[2].peak_power});
  EXPECT_LT((hi - lo) / lo, 0.06) << "peak power within a few percent";
  for (const StrykerResult& x : r) {
    EXPECT_GT(x.energy_per_load[0] + x.energy_per_load[1], 0.6 * x.energy) << "most energy from the first two loads";
    // The energy of the history is the element's energy, and it never falls.
    for (size_t k = 1; k < x.history.size(); ++k) ASSERT_GE(x.history[k].energy, x.history[k - 1].energy);
  }
}

TEST(PaperTable2, TheRutIsAnEllipseWiderThanTheContactPatchAndShallowerThanThePush) {
  PushDownOptions o;
  o.grid = 0.02;
  o.element = 0.02;
  o.layers = 12;
  o.layer = 0.05;
  o.dt = 0.1;
  const PushDownResult r = RunWheelPushDown(o);
  ASSERT_EQ(r.steps.size(), 6u);
  for (size_t n = 1; n < r.steps.size(); ++n) {
    EXPECT_GT(r.steps[n].tire_force, r.steps[n - 1].tire_force);
    EXPECT_GE(r.steps[n].max_deformation, r.steps[n - 1].max_deformation);
  }
  const double deepest = r.steps.back().max_deformation;
  EXPECT_GT(deepest, 0.0);
  EXPECT_LT(deepest, 0.9 * 0.0254) << "the time constant keeps it below 0.9 in of the 1 in push";
  const int c = r.nx / 2;
  auto at = [&](int i, int j) { return r.deformation[size_t(j) * size_t(r.nx) + size_t(i)]; };
  EXPECT_NEAR(at(c, c), deepest, 0.05 * deepest) << "deepest under the wheel";
  // Stress spreading in the soil deforms more than the contact pressure alone would.
  EXPECT_GT(r.rut_area, 1.2 * r.direct_area);
  // Falling outward along both axes, and symmetric.
  int ex = 0, ey = 0;
  for (int k = 1; c + k < r.nx; ++k) {
    EXPECT_LE(at(c + k, c), at(c + k - 1, c) + 1e-9);
    EXPECT_LE(at(c, c + k), at(c, c + k - 1) + 1e-9);
    EXPECT_NEAR(at(c + k, c), at(c - k, c), 1e-3 * deepest + 1e-9);
    if (at(c + k, c) > 1e-5f) ex = k;
    if (at(c, c + k) > 1e-5f) ey = k;
  }
  ASSERT_GE(ex, 3);
  ASSERT_GE(ey, 3);
  // An ellipse, not a rectangle: toward the corner of its bounding box the rut is
  // shallower than at the same fractions along the axes.
  const int dx = int(0.75 * ex), dy = int(0.75 * ey);
  EXPECT_LT(at(c + dx, c + dy), 0.5 * std::min(at(c + dx, c), at(c, c + dy)));
}

TEST(VtimLab, StressOfAPointLoadIsBoussinesq) {
  TempDir dir;
  std::ofstream(dir.File("L.csv")) << "x,y,fz,fx,fy\n0,0,1000,0,0\n";
  std::ofstream(dir.File("P.csv")) << "x,y,depth\n0,0,0.1\n0.1,0,0.1\n";
  CommandResult r = Lab("stress --loads " + dir.File("L.csv") + " --points " + dir.File("P.csv"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream in(r.out);
  std::string header, row1, row2;
  std::getline(in, header);
  std::getline(in, row1);
  std::getline(in, row2);
  EXPECT_EQ(header, "x,y,depth,sigma_z");
  const double s1 = std::stod(row1.substr(row1.rfind(',') + 1)), s2 = std::stod(row2.substr(row2.rfind(',') + 1));
  EXPECT_NEAR(s1, 3 * 1000 / (2 * M_PI * 0.01), 1.0);
  EXPECT_NEAR(s2, 3 * 1000 / (2 * M_PI * 0.01) / std::pow(2.0, 2.5), 1.0);
  r = Lab("stress --loads " + dir.File("L.csv") + " --points " + dir.File("P.csv") + " --nu 5", dir);
  ASSERT_EQ(r.code, 0) << r.err;
}

TEST(VtimLab, ABadFileNamesLineAndColumnAndPrintsNothing) {
  TempDir dir;
  std::ofstream(dir.File("L.csv")) << "x,y,fz,fx,fy\n0,0,1000,0,0\n0.1,0.2,abc,0,0\n";
  std::ofstream(dir.File("P.csv")) << "x,y,depth\n0,0,0.1\n";
  CommandResult r = Lab("stress --loads " + dir.File("L.csv") + " --points " + dir.File("P.csv"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("L.csv:3: column 3 (fz)"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty()) << r.out;
  std::ofstream(dir.File("S.csv")) << "t,sigma\n0,0\n0.5,1e5\n0.4,0\n";
  r = Lab("node --soil CL --stress " + dir.File("S.csv"), dir);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.err.find("S.csv:4: column 1 (t) must increase"), std::string::npos) << r.err;
  EXPECT_TRUE(r.out.empty());
}

TEST(VtimLab, NodeFollowsAStressHistory) {
  TempDir dir;
  std::ofstream(dir.File("S.csv")) << "t,sigma\n0,0\n0.5,300000\n3,300000\n3.5,0\n6,0\n";
  CommandResult r = Lab("node --soil CL --stress " + dir.File("S.csv"), dir);
  ASSERT_EQ(r.code, 0) << r.err;
  std::istringstream in(r.out);
  std::string line;
  std::getline(in, line);
  EXPECT_EQ(line, "t,sigma,density,displacement,energy,power");
  std::vector<std::vector<double>> rows;
  while (std::getline(in, line)) {
    std::vector<double> v;
    std::stringstream cells(line);
    std::string cell;
    while (std::getline(cells, cell, ',')) v.push_back(std::stod(cell));
    rows.push_back(v);
  }
  ASSERT_EQ(rows.size(), 5u);
  EXPECT_GT(rows[2][2], rows[1][2]);           // compressed while loaded
  EXPECT_LT(rows[4][2], rows[2][2]);           // rebound after
  EXPECT_DOUBLE_EQ(rows[4][4], rows[3][4]);    // no energy in rebound
  EXPECT_EQ(rows[4][5], 0.0);
  EXPECT_GT(rows[2][5], 0.0);
}

TEST(VtimLab, Table2WritesPngMapsAndCsv) {
  TempDir dir;
  CommandResult r = Lab("paper-table2 --out " + dir.File("maps") + " --grid 0.03 --element 0.03 --dt 0.25", dir);
  ASSERT_EQ(r.code, 0) << r.err;
  EXPECT_NE(r.out.find("Step #,Max Tire Force [lb]"), std::string::npos);
  for (const char* name : {"table2-deformation.png", "table2-energy.png"}) {
    std::ifstream png(dir.File("maps") + "/" + name, std::ios::binary);
    ASSERT_TRUE(png) << name;
    unsigned char head[24];
    png.read(reinterpret_cast<char*>(head), 24);
    EXPECT_EQ(std::string(reinterpret_cast<char*>(head + 1), 3), "PNG");
    const int w = (head[16] << 24) | (head[17] << 16) | (head[18] << 8) | head[19];
    const int h = (head[20] << 24) | (head[21] << 16) | (head[22] << 8) | head[23];
    // 17 x 17 columns at 4 px, a frame, and the colour bar.
    EXPECT_EQ(h, 17 * 4 + 2);
    EXPECT_EQ(w, 17 * 4 + 2 + 8 + 24);
  }
  std::ifstream csv(dir.File("maps") + "/table2-maps.csv");
  std::string line;
  int rows = 0;
  while (std::getline(csv, line)) ++rows;
  EXPECT_EQ(rows, 17 * 17 + 1);
}

}  // namespace
}  // namespace vtim::lab
