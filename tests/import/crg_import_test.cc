// vtim-import crg on the OpenCRG distribution's road files in ../shared/data and on
// files the tests write in every format. The test reads the text files its own,
// simpler way and checks the stored terrain against closed-form facts: heights at
// the road's grid nodes, slope and banking, the integrated reference line.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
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

std::string Crg(const std::string& name) { return std::string(VTIM_SHARED_DATA_DIR) + "/opencrg/" + name; }

// A text OpenCRG file read by fixed rules that hold for the handmade files: header
// keys "KEY = number", "D:" channels, and after the "$$$$" line one row per line
// of 10-character fields ('*' for NaN).
struct TextCrg {
  std::vector<std::string> lines;
  std::map<std::string, double> key;    // upper-case $ROAD_CRG key -> value
  std::vector<std::string> channel;     // D: names, in column order
  std::vector<double> v;                // per column: v of a long section, NaN for others
  size_t separator = 0;                 // index of the "$$$$" line
  std::vector<std::vector<double>> rows;
  size_t nan_fields = 0;                // '*' fields of long sections

  int Column(const std::string& name) const {
    for (size_t c = 0; c < channel.size(); ++c) {
      if (channel[c] == name) return int(c);
    }
    return -1;
  }
  std::vector<int> Sections() const {  // long-section columns, in increasing v
    std::vector<int> s;
    for (size_t c = 0; c < v.size(); ++c) {
      if (!std::isnan(v[c])) s.push_back(int(c));
    }
    return s;
  }
  // The grid value of row r, column c, with edge NaNs taken from the nearest valid
  // value of the row (the documented fill).
  double Grid(size_t r, int c) const {
    if (!std::isnan(rows[r][size_t(c)])) return rows[r][size_t(c)];
    const std::vector<int> s = Sections();
    int best = -1;
    for (int k : s) {
      const auto at = [&](int col) { return std::find(s.begin(), s.end(), col) - s.begin(); };
      if (!std::isnan(rows[r][size_t(k)]) && (best < 0 || std::abs(at(k) - at(c)) < std::abs(at(best) - at(c)))) best = k;
    }
    return rows[r][size_t(best)];
  }
};

TextCrg ReadTextCrg(const std::string& path) {
  TextCrg t;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);) t.lines.push_back(line);
  std::vector<std::string> sections;
  for (size_t k = 0; k < t.lines.size(); ++k) {
    std::string line = t.lines[k].substr(0, t.lines[k].find('!'));
    if (line.rfind("$$", 0) == 0) {
      t.separator = k;
      break;
    }
    if (line.rfind("D:", 0) == 0) {
      const std::string name = line.substr(2, line.rfind(',') - 2);
      t.channel.push_back(name);
      double v = NAN;
      if (name.find("at v =") != std::string::npos) v = std::stod(name.substr(name.find('=') + 1));
      else if (name.rfind("long section ", 0) == 0) sections.push_back(name), v = -1e300;
      t.v.push_back(v);
      continue;
    }
    const size_t eq = line.find('=');
    if (eq != std::string::npos && std::isupper(static_cast<unsigned char>(line[0]))) {
      std::string key = line.substr(0, eq);
      key.erase(key.find_last_not_of(' ') + 1);
      t.key[key] = std::stod(line.substr(eq + 1));
    }
  }
  for (size_t c = 0; c < t.v.size(); ++c) {  // numbered sections: from the header's v range
    if (t.v[c] == -1e300) {
      const int n = std::stoi(t.channel[c].substr(13));
      t.v[c] = t.key.at("LONG_SECTION_V_RIGHT") + (n - 1) * t.key.at("LONG_SECTION_V_INCREMENT");
    }
  }
  for (size_t k = t.separator + 1; k < t.lines.size(); ++k) {
    if (t.lines[k].find_first_not_of(" \r") == std::string::npos) continue;
    std::vector<double> row;
    for (size_t c = 0; c < t.channel.size(); ++c) {
      const std::string f = t.lines[k].substr(10 * c, 10);
      const bool nan = f.find('*') != std::string::npos;
      row.push_back(nan ? NAN : std::stod(f));
      t.nan_fields += nan && !std::isnan(t.v[c]);
    }
    t.rows.push_back(row);
  }
  return t;
}

// The first two numbers after `label` in `text`, as in "end (x, y)".
bool NumbersAfter(const std::string& text, const std::string& label, double* a, double* b) {
  const size_t p = text.find(label);
  if (p == std::string::npos) return false;
  return std::sscanf(text.c_str() + p + label.size(), "%lf, %lf", a, b) == 2;
}

TEST(ImportCrg, StraightRoadNodesHoldTheFileHeights) {
  const std::string path = Crg("handmade_straight.crg");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no real data at " << path;
  const TextCrg file = ReadTextCrg(path);
  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  testing::CommandResult r = Import("crg --db " + db + " --terrain straight --file " + path + " --margin 1");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("filled " + std::to_string(file.nan_fields) + " NaN values"), std::string::npos) << r.output;
  EXPECT_GT(file.nan_fields, 0u);
  const StoredTerrain t = LoadTerrain(db, "straight");
  ASSERT_TRUE(t.ok);
  const double v_inc = file.key.at("LONG_SECTION_V_INCREMENT"), u_inc = file.key.at("REFERENCE_LINE_INCREMENT");
  EXPECT_DOUBLE_EQ(t.info.grid.spacing, v_inc) << "the default spacing is the road's v increment";
  EXPECT_DOUBLE_EQ(t.info.grid.origin_x, file.key.at("REFERENCE_LINE_START_X") - 1.0);
  EXPECT_DOUBLE_EQ(t.info.grid.origin_y, file.key.at("LONG_SECTION_V_RIGHT") - 1.0);
  for (size_t row = 0; row < file.rows.size(); ++row) {
    for (int c : file.Sections()) {
      int i, j;
      ASSERT_TRUE(t.NodeAt(row * u_inc, file.v[size_t(c)], &i, &j)) << row << " " << c;
      EXPECT_NEAR(t.NodeZ(i, j), file.Grid(row, c), 1e-7) << "cross section " << row << ", v " << file.v[size_t(c)];
    }
  }
  // The margin is level with the nearest road node: two spacings (1 m) on each side.
  const int nx = t.info.grid.nodes_x, ny = t.info.grid.nodes_y;
  for (int i = 0; i < nx; ++i) {
    EXPECT_EQ(t.NodeZ(i, 0), t.NodeZ(i, 2)) << i;
    EXPECT_EQ(t.NodeZ(i, ny - 1), t.NodeZ(i, ny - 3)) << i;
  }
  for (int j = 0; j < ny; ++j) EXPECT_EQ(t.NodeZ(0, j), t.NodeZ(2, j)) << j;
}

TEST(ImportCrg, SlopedRoadRisesByItsSlopeChannel) {
  const std::string path = Crg("handmade_sloped.crg");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no real data at " << path;
  const TextCrg file = ReadTextCrg(path);
  const int slope = file.Column("reference line slope");
  ASSERT_GE(slope, 0) << "the header defines a slope channel";
  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  testing::CommandResult r = Import("crg --db " + db + " --terrain sloped --file " + path);
  ASSERT_EQ(r.code, 0) << r.output;
  const StoredTerrain t = LoadTerrain(db, "sloped");
  ASSERT_TRUE(t.ok);
  const double du = file.key.at("REFERENCE_LINE_INCREMENT");
  double z_line = 0, rise = 0;  // the reference line's height: the sum of slope * du
  for (size_t row = 0; row < file.rows.size(); ++row) {
    if (row > 0) z_line += file.rows[row][size_t(slope)] * du;
    rise = std::max(rise, z_line);
    for (int c : file.Sections()) {
      int i, j;
      ASSERT_TRUE(t.NodeAt(row * du, file.v[size_t(c)], &i, &j));
      EXPECT_NEAR(t.NodeZ(i, j), file.Grid(row, c) + z_line, 1e-6) << "cross section " << row;
    }
    if (row == 0) continue;
    // Half-way between two cross sections on the reference line: the mean of both.
    int i, j, i0, i1;
    const int on_line = file.Column("long section at v =  0.000");
    ASSERT_TRUE(t.NodeAt((row - 0.5) * du, 0.0, &i, &j) && t.NodeAt((row - 1) * du, 0, &i0, &j) &&
                t.NodeAt(row * du, 0, &i1, &j));
    EXPECT_NEAR(t.NodeZ(i, j), 0.5 * (t.NodeZ(i0, j) + t.NodeZ(i1, j)), 1e-6);
    // The rise from the previous cross section, less the grid's, is the slope.
    EXPECT_NEAR((t.NodeZ(i1, j) - t.NodeZ(i0, j)) - (file.Grid(row, on_line) - file.Grid(row - 1, on_line)),
                file.rows[row][size_t(slope)] * du, 1e-6);
  }
  EXPECT_GT(rise, 1.0) << "the sloped file climbs";
}

TEST(ImportCrg, BankedRoadTiltsByItsBankingChannel) {
  const std::string path = Crg("handmade_banked.crg");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no real data at " << path;
  const TextCrg file = ReadTextCrg(path);
  const int bank = file.Column("reference line banking");
  ASSERT_GE(bank, 0);
  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  testing::CommandResult r = Import("crg --db " + db + " --terrain banked --file " + path);
  ASSERT_EQ(r.code, 0) << r.output;
  const StoredTerrain t = LoadTerrain(db, "banked");
  ASSERT_TRUE(t.ok);
  const double du = file.key.at("REFERENCE_LINE_INCREMENT");
  const std::vector<int> s = file.Sections();
  double steepest = 0;
  for (size_t row = 0; row < file.rows.size(); ++row) {
    const double b = file.rows[row][size_t(bank)];
    steepest = std::max(steepest, std::fabs(b));
    for (int c : s) {
      int i, j;
      ASSERT_TRUE(t.NodeAt(row * du, file.v[size_t(c)], &i, &j));
      EXPECT_NEAR(t.NodeZ(i, j), file.Grid(row, c) + b * file.v[size_t(c)], 1e-6) << "cross section " << row;
    }
    // The cross slope from the right edge to the left, less the grid's, is the banking.
    int ir, jr, il, jl;
    ASSERT_TRUE(t.NodeAt(row * du, file.v[size_t(s.front())], &ir, &jr) &&
                t.NodeAt(row * du, file.v[size_t(s.back())], &il, &jl));
    const double width = file.v[size_t(s.back())] - file.v[size_t(s.front())];
    EXPECT_NEAR((t.NodeZ(il, jl) - t.NodeZ(ir, jr) - (file.Grid(row, s.back()) - file.Grid(row, s.front()))) / width,
                b, 1e-6);
  }
  EXPECT_GT(steepest, 0.1) << "the banked file tilts";
}

TEST(ImportCrg, CurvedRoadEndsWhereItsHeadingsLead) {
  const std::string path = Crg("handmade_curved.crg");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no real data at " << path;
  const TextCrg file = ReadTextCrg(path);
  const int phi = file.Column("reference line phi");
  ASSERT_GE(phi, 0);
  // Each heading after the first leads one increment from the previous point.
  const double du = file.key.at("REFERENCE_LINE_INCREMENT");
  std::vector<double> px{0}, py{0};
  for (size_t row = 1; row < file.rows.size(); ++row) {
    px.push_back(px.back() + du * std::cos(file.rows[row][size_t(phi)]));
    py.push_back(py.back() + du * std::sin(file.rows[row][size_t(phi)]));
  }
  EXPECT_GT(py.back(), 1.0) << "the curved file bends";
  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  testing::CommandResult r = Import("crg --db " + db + " --terrain curved --file " + path + " --spacing 0.05");
  ASSERT_EQ(r.code, 0) << r.output;
  double end_x = 0, end_y = 0;
  ASSERT_TRUE(NumbersAfter(r.output, "end (", &end_x, &end_y)) << r.output;
  EXPECT_NEAR(end_x, px.back(), 1e-6);
  EXPECT_NEAR(end_y, py.back(), 1e-6);
  // On the reference line the surface is the file's v = 0 long section; the grid's
  // own interpolation between nodes 5 cm apart stays within 1 mm of it.
  const StoredTerrain t = LoadTerrain(db, "curved");
  ASSERT_TRUE(t.ok);
  const int on_line = file.Column("long section at v =  0.000");
  const TerrainGrid& g = t.info.grid;
  for (size_t row = 0; row < px.size(); ++row) {
    const double fi = (px[row] - g.origin_x) / g.spacing, fj = (py[row] - g.origin_y) / g.spacing;
    const int i = int(fi), j = int(fj);
    const double a = fi - i, b = fj - j;
    const double z = (1 - a) * (1 - b) * t.NodeZ(i, j) + a * (1 - b) * t.NodeZ(i + 1, j) +
                     a * b * t.NodeZ(i + 1, j + 1) + (1 - a) * b * t.NodeZ(i, j + 1);
    EXPECT_NEAR(z, file.Grid(row, on_line), 1e-3) << "cross section " << row;
  }
  // The minimalist file is the same road without comments: the same terrain.
  const std::string minimalist = Crg("handmade_curved_minimalist.crg");
  r = Import("crg --db " + db + " --terrain minimalist --file " + minimalist + " --spacing 0.05");
  ASSERT_EQ(r.code, 0) << r.output;
  const StoredTerrain m = LoadTerrain(db, "minimalist");
  EXPECT_EQ(m.info.grid.nodes_x, g.nodes_x);
  EXPECT_EQ(m.info.grid.nodes_y, g.nodes_y);
  EXPECT_EQ(m.rasters.height, t.rasters.height);
}

// The text file's rows written again in `format` (LRFI, LDFI, KRBI or KDBI).
void WriteInFormat(const TextCrg& file, const std::string& format, const std::string& path) {
  std::ofstream out(path, std::ios::binary);
  for (size_t k = 0; k <= file.separator; ++k) {
    out << (file.lines[k].rfind("#:", 0) == 0 ? "#:" + format : file.lines[k]) << "\n";
  }
  if (format[2] == 'F') {
    const int width = format[1] == 'R' ? 10 : 20, per_line = 80 / width;
    for (const std::vector<double>& row : file.rows) {
      for (size_t c = 0; c < row.size(); ++c) {
        char field[32];
        if (std::isnan(row[c])) std::snprintf(field, sizeof(field), "%*s", width, "*missing*");
        else std::snprintf(field, sizeof(field), "%*.*f", width, width - 3, row[c]);
        out << field << ((c + 1) % size_t(per_line) == 0 || c + 1 == row.size() ? "\n" : "");
      }
    }
    return;
  }
  std::string bytes;
  auto put = [&](double v) {
    uint64_t bits = 0;
    int n = format[1] == 'R' ? 4 : 8;
    if (n == 4) {
      const float f = float(v);
      uint32_t b;
      std::memcpy(&b, &f, 4);
      bits = b;
    } else {
      std::memcpy(&bits, &v, 8);
    }
    for (int k = n - 1; k >= 0; --k) bytes += char((bits >> (8 * k)) & 0xff);
  };
  for (const std::vector<double>& row : file.rows) {
    for (double v : row) put(v);
  }
  while (bytes.size() % 80) put(NAN);
  out << bytes;
}

TEST(ImportCrg, EveryFormatOfOneRoadGivesOneTerrain) {
  const std::string path = Crg("handmade_straight.crg");
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no real data at " << path;
  const TextCrg file = ReadTextCrg(path);
  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  ASSERT_EQ(Import("crg --db " + db + " --terrain lrfi --file " + path).code, 0);
  const StoredTerrain reference = LoadTerrain(db, "lrfi");
  for (const std::string format : {"LRFI", "LDFI", "KRBI", "KDBI"}) {
    const std::string copy = dir.File("straight_" + format + ".crg");
    WriteInFormat(file, format, copy);
    testing::CommandResult r = Import("crg --db " + db + " --terrain copy_" + format + " --file " + copy);
    ASSERT_EQ(r.code, 0) << format << ": " << r.output;
    EXPECT_NE(r.output.find("OpenCRG " + format), std::string::npos) << r.output;
    const StoredTerrain t = LoadTerrain(db, "copy_" + format);
    EXPECT_EQ(t.info.grid.nodes_x, reference.info.grid.nodes_x) << format;
    EXPECT_EQ(t.rasters.height, reference.rasters.height) << format;
  }
}

}  // namespace
}  // namespace vtim
