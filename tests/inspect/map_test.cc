// vtim-inspect map, profile and diff: PNGs read back through libpng, their colours at
// the places the engine loaded and far from them, the profile's CSV.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "inspect_fixture.h"

namespace vtim {
namespace {

// Image pixel at the centre of raster pixel (i, j) of a map (layout from the tool's report).
struct MapGeometry {
  int width = 0, height = 0, nx = 0, ny = 0, scale = 0, left = 0, top = 0;
  double px = 0, x0 = 0, y0 = 0, x1 = 0, y1 = 0;
  bool Parse(const std::string& out) {
    const std::vector<double> size = NumbersAfter(out, ".png: ", 2);
    const std::vector<double> map = NumbersAfter(out, "map of ", 10);
    if (size.size() != 2 || map.size() != 10) return false;
    width = int(size[0]);
    height = int(size[1]);
    nx = int(map[0]);
    ny = int(map[1]);
    px = map[2];
    x0 = map[3];
    y0 = map[4];
    x1 = map[5];
    y1 = map[6];
    scale = int(map[7]);
    left = int(map[8]);
    top = int(map[9]);
    return true;
  }
  // The image pixel at the centre of the raster pixel holding world (x, y).
  std::pair<int, int> PixelOf(double x, double y) const {
    const int i = int(std::floor((x - x0) / px)), j = int(std::floor((y - y0) / px));
    return {left + i * scale + scale / 2, top + (ny - 1 - j) * scale + scale / 2};
  }
};

void ExpectColour(const testing::Png& png, std::pair<int, int> at, std::array<int, 3> rgb, int tolerance,
                  const std::string& what) {
  const std::array<int, 3> got = png.At(at.first, at.second);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(got[size_t(c)], rgb[size_t(c)], tolerance) << what << " at image (" << at.first << ", " << at.second
                                                           << "): " << got[0] << ", " << got[1] << ", " << got[2];
  }
}

constexpr std::array<int, 3> kNeutral{247, 247, 247}, kLow{33, 102, 172}, kHigh{128, 0, 38};

TEST_F(InspectTest, ADzMapIsAPngOfItsStatedSizeWithTheRutInTheExtremeColour) {
  const std::string png_path = Out("dz.png");
  const CommandResult r =
      Run("map --db " + db_ + " --terrain demo --layer dz --bbox 98,48,106,52 --px 0.1 --out " + png_path);
  ASSERT_EQ(r.code, 0) << r.err;
  MapGeometry m;
  ASSERT_TRUE(m.Parse(r.out)) << r.out;
  EXPECT_EQ(m.nx, 80);
  EXPECT_EQ(m.ny, 40);
  const testing::Png png = ReadPng(png_path);
  ASSERT_TRUE(png.ok);
  EXPECT_EQ(png.width, m.width);
  EXPECT_EQ(png.height, m.height);
  EXPECT_EQ(m.width, m.left + m.nx * m.scale + 104) << "the documented layout";
  EXPECT_EQ(m.height, m.top + m.ny * m.scale + 44);
  const RawState raw = ReadRawState(db_, "demo");
  const testing::RawColumn deepest = raw.Deepest();
  ExpectColour(png, m.PixelOf(deepest.x, deepest.y), kLow, 3, "deepest column");
  ExpectColour(png, m.PixelOf(102.05, 51.55), kNeutral, 0, "between the ruts, far from both");
  ExpectColour(png, m.PixelOf(98.05, 48.05), kNeutral, 0, "the box's corner");
  // The frame and the tick labels are drawn outside the map area, in black.
  EXPECT_EQ(png.At(m.left - 1, m.top + 5), (std::array<int, 3>{0, 0, 0}));
  int dark = 0;
  for (int y = m.top + m.ny * m.scale + 6; y < m.top + m.ny * m.scale + 14; ++y) {
    for (int x = m.left; x < m.left + m.nx * m.scale; ++x) dark += png.At(x, y)[0] == 0 ? 1 : 0;
  }
  EXPECT_GT(dark, 40) << "digits under the x axis";
}

TEST_F(InspectTest, EveryLayerMapsTheLoadedPlaceApartFromTheUntouchedGround) {
  const RawState raw = ReadRawState(db_, "demo");
  const testing::RawColumn deepest = raw.Deepest();
  const std::string box = " --bbox 98,48,106,52";
  for (const std::string layer : {"berm", "energy", "density --depth 0.12"}) {
    const std::string png_path = Out("layer.png");
    const CommandResult r = Run("map --db " + db_ + " --terrain demo --layer " + layer + box + " --out " + png_path);
    ASSERT_EQ(r.code, 0) << layer << ": " << r.err;
    MapGeometry m;
    ASSERT_TRUE(m.Parse(r.out)) << r.out;
    const testing::Png png = ReadPng(png_path);
    ASSERT_TRUE(png.ok);
    EXPECT_EQ(png.width, m.width);
    EXPECT_EQ(png.height, m.height);
    ExpectColour(png, m.PixelOf(102.05, 51.55), kNeutral, 0, layer + " far away");
    if (layer == "berm") {
      // The highest berm column is drawn in the scale's top colour.
      const testing::RawColumn* top = &raw.columns[0];
      for (const testing::RawColumn& c : raw.columns) top = c.berm > top->berm ? &c : top;
      ASSERT_GT(top->berm, 0.0f);
      ExpectColour(png, m.PixelOf(top->x, top->y), kHigh, 3, "highest berm");
      EXPECT_GT(top->x, kRut2X) << "heaped ahead of the loads, to the east";
    } else {
      EXPECT_NE(png.At(m.PixelOf(deepest.x, deepest.y).first, m.PixelOf(deepest.x, deepest.y).second), kNeutral)
          << layer << " at the rut";
    }
  }
  // Relief: the shaded surface differs from the pristine one at the ruts, and only there.
  const CommandResult now = Run("map --db " + db_ + " --terrain demo --layer relief" + box + " --out " + Out("r1.png"));
  const CommandResult before =
      Run("map --db " + db_ + " --terrain demo --layer relief --snapshot pristine" + box + " --out " + Out("r0.png"));
  ASSERT_EQ(now.code, 0) << now.err;
  ASSERT_EQ(before.code, 0) << before.err;
  MapGeometry m;
  ASSERT_TRUE(m.Parse(now.out));
  const testing::Png a = ReadPng(Out("r0.png")), b = ReadPng(Out("r1.png"));
  ASSERT_TRUE(a.ok && b.ok);
  ASSERT_EQ(a.width, b.width);
  const auto rim = m.PixelOf(deepest.x - 0.2, deepest.y);  // the rut's west wall
  EXPECT_NE(a.At(rim.first, rim.second), b.At(rim.first, rim.second)) << "the rut's wall is shaded";
  const auto far = m.PixelOf(102.05, 51.55);
  EXPECT_EQ(a.At(far.first, far.second), b.At(far.first, far.second));
}

TEST_F(InspectTest, TheDefaultBoxIsTheTouchedColumnsAndAMetreAround) {
  const CommandResult r = Run("map --db " + db_ + " --terrain demo --layer dz --out " + Out("default.png"));
  ASSERT_EQ(r.code, 0) << r.err;
  MapGeometry m;
  ASSERT_TRUE(m.Parse(r.out)) << r.out;
  const RawState raw = ReadRawState(db_, "demo");
  int i0 = 1 << 30, i1 = -1, j0 = 1 << 30, j1 = -1;
  for (const testing::RawColumn& c : raw.columns) {
    if (!c.touched) continue;
    i0 = std::min(i0, c.I);
    i1 = std::max(i1, c.I);
    j0 = std::min(j0, c.J);
    j1 = std::max(j1, c.J);
  }
  EXPECT_NEAR(m.x0, i0 * raw.spacing - 1.0, 1e-9);
  EXPECT_NEAR(m.y0, j0 * raw.spacing - 1.0, 1e-9);
  EXPECT_NEAR(m.x1, (i1 + 1) * raw.spacing + 1.0, 1e-9);
  EXPECT_NEAR(m.y1, (j1 + 1) * raw.spacing + 1.0, 1e-9);
  EXPECT_EQ(m.px, raw.spacing);
  EXPECT_EQ(ReadPng(Out("default.png")).width, m.width);
}

std::vector<std::vector<std::string>> ReadCsv(const std::string& path) {
  std::vector<std::vector<std::string>> rows;
  std::ifstream f(path);
  std::string line;
  while (std::getline(f, line)) {
    std::vector<std::string> row;
    std::stringstream in(line);
    std::string cell;
    while (std::getline(in, cell, ',')) row.push_back(cell);
    rows.push_back(row);
  }
  return rows;
}

TEST_F(InspectTest, AProfileFindsTheRutWhereTheLoadsWereAndNoChangeAwayFromIt) {
  const CommandResult r =
      Run("profile --db " + db_ + " --terrain demo --from 98.5,50.03 --to 101.5,50.03 --step 0.02 --out " + Out("p"));
  ASSERT_EQ(r.code, 0) << r.err;
  const auto rows = ReadCsv(Out("p.csv"));
  ASSERT_EQ(rows.size(), 1u + 151u);
  const RawState raw = ReadRawState(db_, "demo");
  const size_t layers = raw.h0.size();
  ASSERT_EQ(rows[0].size(), 6 + 2 * layers);
  EXPECT_EQ(rows[0][3], "before_m");
  EXPECT_EQ(rows[0][6], "density_0.025m");
  size_t deepest = 1;
  int untouched = 0;
  for (size_t k = 1; k < rows.size(); ++k) {
    ASSERT_EQ(rows[k].size(), rows[0].size());
    if (std::stod(rows[k][5]) < std::stod(rows[deepest][5])) deepest = k;
    EXPECT_NEAR(std::stod(rows[k][4]) - std::stod(rows[k][3]), std::stod(rows[k][5]), 2e-6);
    // Before == after wherever no disturbed column is within a column's reach.
    const double x = std::stod(rows[k][1]);
    bool near_touched = false;
    for (const testing::RawColumn& c : raw.columns) {
      near_touched = near_touched || (c.touched && std::fabs(c.x - x) < 1.5 * raw.spacing &&
                                      std::fabs(c.y - 50.03) < 1.5 * raw.spacing);
    }
    if (!near_touched) {
      EXPECT_EQ(rows[k][3], rows[k][4]) << "at x = " << x;
      ++untouched;
    }
  }
  EXPECT_GT(untouched, 100) << "most of the line is away from the rut";
  const double x = std::stod(rows[deepest][1]);
  EXPECT_LT(std::fabs(x - kRut1X), kPatch / 2) << "the deepest point is in the rut";
  EXPECT_LT(std::stod(rows[deepest][5]), -1e-3);
  EXPECT_GT(std::stod(rows[deepest][6 + layers]), 0.0) << "the top layer under the rut is denser";
  EXPECT_EQ(std::stod(rows[1][6 + layers]), 0.0) << "and untouched at the start";
  // The density column is the stored state of the column under the sample.
  const testing::RawColumn* under = raw.At(int(std::floor(x / raw.spacing)), int(std::floor(50.03 / raw.spacing)));
  ASSERT_NE(under, nullptr);
  EXPECT_NEAR(std::stod(rows[deepest][6]), under->density[0], 1e-3);
  const testing::Png png = ReadPng(Out("p.png"));
  ASSERT_TRUE(png.ok);
  const std::vector<double> size = NumbersAfter(r.out, "p.png: ", 2);
  ASSERT_EQ(size.size(), 2u) << r.out;
  EXPECT_EQ(png.width, int(size[0]));
  EXPECT_EQ(png.height, int(size[1]));
}

TEST_F(InspectTest, ADiffShowsOnlyWhatChangedBetweenTwoSnapshots) {
  const std::string png_path = Out("diff.png");
  const CommandResult r = Run("diff --db " + db_ +
                              " --terrain demo --a first --b current --layer dz --bbox 98,48,106,52 --out " + png_path);
  ASSERT_EQ(r.code, 0) << r.err;
  MapGeometry m;
  ASSERT_TRUE(m.Parse(r.out)) << r.out;
  const testing::Png png = ReadPng(png_path);
  ASSERT_TRUE(png.ok);
  EXPECT_EQ(png.width, m.width);
  const testing::RawColumn first = ReadRawState(db_, "demo", "first").Deepest();
  ExpectColour(png, m.PixelOf(first.x, first.y), kNeutral, 0, "the first rut, made before the snapshot");
  // The second rut is new: its deepest column is the most negative difference.
  const RawState now = ReadRawState(db_, "demo");
  const testing::RawColumn* second = nullptr;
  for (const testing::RawColumn& c : now.columns) {
    if (c.x > 102 && (!second || c.change < second->change)) second = &c;
  }
  ASSERT_NE(second, nullptr);
  ExpectColour(png, m.PixelOf(second->x, second->y), kLow, 3, "the second rut");
  const CommandResult same =
      Run("diff --db " + db_ + " --terrain demo --a current --b current --layer energy --bbox 98,48,106,52 --out " +
          Out("same.png"));
  ASSERT_EQ(same.code, 0) << same.err;
  EXPECT_NE(same.out.find("from 0 to 0 J/m^2"), std::string::npos) << same.out;
}

}  // namespace
}  // namespace vtim
