// vtim-import crg on damaged files: binary data that a text-mode copy shortened
// (a road the test writes, and the shared belgian_block.crg, which is such a copy),
// and text files with a cut, a bad header line, a short line or a NaN inside the
// road. Damaged input is refused with the file and line, and changes nothing.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "crg_reference_line.h"
#include "crg_resample.h"
#include "import/import_support.h"
#include "opencrg.h"
#include "support/temp_dir.h"

namespace vtim {
namespace {

using testing::CommandResult;
using testing::Import;
using testing::LoadTerrain;
using testing::StoredTerrain;
using testing::TempDir;

std::string ReadBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

std::string ReplaceAll(std::string s, const std::string& from, const std::string& to) {
  for (size_t p = 0; (p = s.find(from, p)) != std::string::npos; p += to.size()) s.replace(p, from.size(), to);
  return s;
}

size_t Count(const std::string& s, const std::string& what) {
  size_t n = 0;
  for (size_t p = 0; (p = s.find(what, p)) != std::string::npos; p += what.size()) ++n;
  return n;
}

// A straight KRBI road: 60 cross sections and 21 long sections 0.1 m apart. Its
// heights near 0.0337 m are float32 0x3D0A...., so the data is full of LF bytes; a
// few values are made to hold CR LF pairs, one of them as 0A 0D 0A, which a lost CR
// leaves ambiguous (0A 0A).
struct SyntheticRoad {
  std::vector<float> z;  // row-major
  std::string file;      // header and intact data
};

SyntheticRoad MakeRoad() {
  constexpr int kRows = 60, kSections = 21;
  SyntheticRoad road;
  std::ostringstream h;
  h << "$CT\nsynthetic road of the line-end repair test\n$\n$ROAD_CRG\nREFERENCE_LINE_START_U   = 0.0\n"
       "REFERENCE_LINE_END_U     = 5.9\nREFERENCE_LINE_INCREMENT = 0.1\nLONG_SECTION_V_RIGHT     = -1.0\n"
       "LONG_SECTION_V_LEFT      = 1.0\nLONG_SECTION_V_INCREMENT = 0.1\n$\n$KD_Definition\n#:KRBI\n";
  for (int c = 1; c <= kSections; ++c) h << "D:long section " << c << ",m\n";
  h << "$\n$$$$$$$$$$\n";
  road.file = h.str();
  for (int r = 0; r < kRows; ++r) {
    for (int c = 0; c < kSections; ++c) road.z.push_back(float(0.03375 + 0.0002 * std::sin(0.15 * r) + 0.0001 * std::cos(0.3 * c)));
  }
  auto set_bits = [&](size_t k, uint32_t bits) { std::memcpy(&road.z[k], &bits, 4); };
  for (size_t k : {100u, 333u, 555u, 777u, 999u}) {
    uint32_t bits;
    std::memcpy(&bits, &road.z[k], 4);
    set_bits(k, (bits & 0xFFFF0000u) | 0x0D0Au);
  }
  set_bits(1200, 0x3D0A0D0Au);
  for (float f : road.z) {
    uint32_t bits;
    std::memcpy(&bits, &f, 4);
    for (int k = 3; k >= 0; --k) road.file += char((bits >> (8 * k)) & 0xff);
  }
  return road;
}

TEST(ImportCrgDamage, BinaryDataThatLostItsCarriageReturnsIsRefusedOrRestoredExactly) {
  const SyntheticRoad road = MakeRoad();
  const size_t data_at = road.file.find("$$$$$$$$$$\n") + 11;
  const std::string data = road.file.substr(data_at);
  const size_t pairs = Count(data, "\r\n");
  ASSERT_GE(pairs, 6u);
  TempDir dir;
  const std::string crg = dir.File("copied.crg"), db = dir.File("t.sqlite");
  std::ofstream(crg, std::ios::binary) << road.file.substr(0, data_at) + ReplaceAll(data, "\r\n", "\n");
  testing::CommandResult r = Import("crg --db " + db + " --terrain road --file " + crg);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(crg + ": the data after line"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find(std::to_string(data.size() - pairs) + " bytes"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("--repair crlf"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(db));

  r = Import("crg --db " + db + " --terrain road --file " + crg + " --repair crlf");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("restored " + std::to_string(pairs) + " CR bytes"), std::string::npos) << r.output;
  const StoredTerrain t = LoadTerrain(db, "road");
  ASSERT_TRUE(t.ok);
  for (int row = 0; row < 60; ++row) {
    for (int c = 0; c < 21; ++c) {
      int i, j;
      ASSERT_TRUE(t.NodeAt(0.1 * row, -1.0 + 0.1 * c, &i, &j));
      EXPECT_EQ(float(t.NodeZ(i, j)), road.z[size_t(row) * 21 + c]) << "cross section " << row << ", section " << c;
    }
  }
}

TEST(ImportCrgDamage, SharedBelgianBlockIsATextModeCopyThatRestoresToItsHeader) {
  const std::string path = std::string(VTIM_SHARED_DATA_DIR) + "/opencrg/belgian_block.crg";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no real data at " << path;
  const std::string file = ReadBytes(path);
  // The header, read the simple way: "key = value" lines, "D:" channels.
  std::map<std::string, double> key;
  size_t channels = 0, data_at = 0;
  std::istringstream header(file);
  for (std::string line; std::getline(header, line);) {
    if (line.rfind("$$", 0) == 0) {
      data_at = size_t(header.tellg());
      break;
    }
    channels += line.rfind("D:", 0) == 0;
    const size_t eq = line.find('=');
    if (eq != std::string::npos && line.rfind("D:", 0) != 0) key[line.substr(0, line.find(' '))] = std::stod(line.substr(eq + 1));
  }
  const double du = key.at("reference_line_increment");
  const size_t rows = size_t(std::lround((key.at("reference_line_end_u") - key.at("reference_line_start_u")) / du)) + 1;
  const size_t expected = (rows * channels * 4 + 79) / 80 * 80;  // KRBI: float32 in 80-byte records
  size_t data = file.size() - data_at, line_ends = 0;
  while (file[file.size() - 1 - line_ends] == '\n' || file[file.size() - 1 - line_ends] == '\r') ++line_ends;
  ASSERT_LT(data - line_ends, expected) << "the shared copy is short";

  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  testing::CommandResult r = Import("crg --db " + db + " --terrain block --file " + path);
  EXPECT_EQ(r.code, 1);
  EXPECT_NE(r.output.find(path + ": the data after line"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("has " + std::to_string(data) + " bytes"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("fill " + std::to_string(expected)), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(db));

  r = Import("crg --db " + db + " --terrain block --file " + path + " --repair crlf --margin 0.1");
  ASSERT_EQ(r.code, 0) << r.output;
  EXPECT_NE(r.output.find("restored " + std::to_string(expected - (data - line_ends)) + " CR bytes"),
            std::string::npos) << r.output;
  // The heading channel, integrated over every cross section, ends where the
  // header says: every number of the data is aligned again.
  double end_x = 0, end_y = 0, end_phi = 0;
  ASSERT_EQ(std::sscanf(r.output.c_str() + r.output.find("end ("), "end (%lf, %lf) heading %lf", &end_x, &end_y,
                        &end_phi), 3) << r.output;
  EXPECT_NEAR(end_x, key.at("reference_line_end_x"), 1e-6);
  EXPECT_NEAR(end_y, key.at("reference_line_end_y"), 1e-6);
  EXPECT_NEAR(end_phi, key.at("reference_line_end_phi"), 1e-6);
  // The road's area in grid nodes: its length times its width.
  const double spacing = key.at("long_section_v_increment");
  const double area = (rows - 1) * du * (key.at("long_section_v_left") - key.at("long_section_v_right"));
  double lo = 0, hi = 0, on_road = 0;
  ASSERT_EQ(std::sscanf(r.output.c_str() + r.output.find("road heights "), "road heights %lf to %lf m; %lf", &lo, &hi,
                        &on_road), 3) << r.output;
  EXPECT_NEAR(on_road, area / (spacing * spacing), 0.01 * area / (spacing * spacing));
  // The stored heights lie within the road's and reach to a few mm of its extremes
  // (the grid's nodes are not the road's, which turns by 0.35 rad).
  const StoredTerrain t = LoadTerrain(db, "block");
  ASSERT_TRUE(t.ok);
  EXPECT_GE(t.info.min_height, lo - 1e-6);
  EXPECT_LT(t.info.min_height, lo + 3e-3);
  EXPECT_LE(t.info.max_height, hi + 1e-6) << r.output;
  EXPECT_GT(t.info.max_height, hi - 3e-3);
  // The first numbers of the data precede any damage: decoded as they stand, the
  // heights of its first cross sections lie within the reported range.
  for (size_t k = 1; k < channels * 20; ++k) {
    if (k % channels == 0) continue;  // the heading column
    uint32_t bits = 0;
    for (int b = 0; b < 4; ++b) bits = (bits << 8) | uint8_t(file[data_at + 4 * k + size_t(b)]);
    float z;
    std::memcpy(&z, &bits, 4);
    if (std::isnan(z)) continue;
    EXPECT_GE(z, lo - 1e-6) << k;
    EXPECT_LE(z, hi + 1e-6) << k;
  }
}

TEST(ImportCrgDamage, ACutOrBadTextFileNamesItsLineAndChangesNothing) {
  const std::string path = std::string(VTIM_SHARED_DATA_DIR) + "/opencrg/handmade_straight.crg";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no real data at " << path;
  std::vector<std::string> lines;
  {
    std::ifstream in(path);
    for (std::string l; std::getline(in, l);) lines.push_back(l);
  }
  size_t sep = 0, increment = 0, left = 0;
  for (size_t k = 0; k < lines.size(); ++k) {
    if (lines[k].rfind("$$$$", 0) == 0 && !sep) sep = k;
    if (lines[k].rfind("REFERENCE_LINE_INCREMENT", 0) == 0) increment = k;
    if (lines[k].rfind("LONG_SECTION_V_LEFT", 0) == 0) left = k;
  }
  const size_t rows = lines.size() - sep - 1;
  ASSERT_GT(rows, 5u);
  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  ASSERT_EQ(Import("crg --db " + db + " --terrain good --file " + path).code, 0);
  const StoredTerrain before = LoadTerrain(db, "good");

  struct Case {
    std::string name;
    std::vector<std::string> lines;
    std::string error;  // after "FILE:"
  };
  std::vector<Case> cases;
  cases.push_back({"cut", {lines.begin(), lines.end() - 3}, ""});
  cases.back().error = std::to_string(lines.size() - 3) + ": the data ends after " + std::to_string(rows - 3) +
                       " of " + std::to_string(rows) + " cross sections";
  cases.push_back({"bad_number", lines, std::to_string(increment + 1) +
                                            ": REFERENCE_LINE_INCREMENT = '1,0' is not a number"});
  cases.back().lines[increment] = "REFERENCE_LINE_INCREMENT = 1,0";
  cases.push_back({"no_equals", lines, std::to_string(left + 1) + ": expected KEY = VALUE"});
  cases.back().lines[left] = "LONG_SECTION_V_LEFT 1.50";
  cases.push_back({"short_line", lines, std::to_string(sep + 6) + ": cross section 4: the line holds 35 characters"});
  cases.back().lines[sep + 5].resize(35);
  cases.push_back({"inner_nan", lines, std::to_string(sep + 4) + ": cross section 2: NaN at v = "});
  cases.back().lines[sep + 3].replace(30, 10, " *missing*");
  for (const Case& c : cases) {
    const std::string bad = dir.File(c.name + ".crg");
    {
      std::ofstream out(bad);
      for (const std::string& l : c.lines) out << l << "\n";
    }
    testing::CommandResult r = Import("crg --db " + db + " --terrain bad --file " + bad);
    EXPECT_EQ(r.code, 1) << c.name;
    EXPECT_NE(r.output.find(bad + ":" + c.error), std::string::npos) << c.name << ": " << r.output;
    const std::string fresh = dir.File(c.name + ".sqlite");
    EXPECT_EQ(Import("crg --db " + fresh + " --terrain bad --file " + bad).code, 1);
    EXPECT_FALSE(std::filesystem::exists(fresh)) << "a failed first import leaves no database";
    EXPECT_FALSE(std::filesystem::exists(fresh + ".lock")) << "nor its writer lock";
  }
  std::unique_ptr<Store> store = testing::Open(db);
  std::vector<TerrainInfo> terrains;
  ASSERT_TRUE(store->ListTerrains(&terrains).ok());
  ASSERT_EQ(terrains.size(), 1u);
  EXPECT_EQ(terrains[0].name, "good");
  EXPECT_EQ(LoadTerrain(db, "good").rasters.height, before.rasters.height);
}

// Found by opencrg_fuzzer (tests/fuzz/regressions/opencrg_fuzzer/
// height_overflows_float.crg, binary heights near 1e300): a road height beyond what a
// terrain can store was imported as an infinite float32 height.
TEST(ImportCrgDamage, AHeightBeyondAHundredKilometresIsRefused) {
  const std::string path = std::string(VTIM_SHARED_DATA_DIR) + "/opencrg/handmade_straight.crg";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no real data at " << path;
  std::vector<std::string> lines;
  {
    std::ifstream in(path);
    for (std::string l; std::getline(in, l);) lines.push_back(l);
  }
  size_t sep = 0;
  while (sep < lines.size() && lines[sep].rfind("$$$$", 0) != 0) ++sep;
  ASSERT_LT(sep + 3, lines.size());
  lines[sep + 3].replace(30, 10, "1.0000D+99");  // a long section's height, 1e99 m
  TempDir dir;
  const std::string bad = dir.File("high.crg"), db = dir.File("t.sqlite");
  {
    std::ofstream out(bad);
    for (const std::string& l : lines) out << l << "\n";
  }
  CommandResult r = Import("crg --db " + db + " --terrain high --file " + bad);
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find(bad + ": cross section 2, long section"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("beyond +-100 km"), std::string::npos) << r.output;
}

// Found by opencrg_fuzzer (tests/fuzz/regressions/opencrg_fuzzer/
// section_number_beyond_int.crg): "long section 8.9e35" is a whole number >= 1, and
// its conversion to int was undefined (INT_MIN on x86: a road 4e9 m wide).
TEST(ImportCrgDamage, ALongSectionNumberedBeyondIntIsRefused) {
  TempDir dir;
  const std::string bad = dir.File("numbered.crg"), db = dir.File("t.sqlite");
  std::ofstream(bad) << "$ROAD_CRG\nREFERENCE_LINE_INCREMENT = 1.0\nLONG_SECTION_V_RIGHT = -1.0\n"
                        "LONG_SECTION_V_LEFT = 1.0\n$\n$KD_Definition\n#:LRFI\nD:long section 1,m\n"
                        "D:long section 8.9e35,m\n$\n$$$$\n0.00000000 0.0000000\n0.00000000 0.0000000\n";
  CommandResult r = Import("crg --db " + db + " --terrain numbered --file " + bad);
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find(bad + ":9: long section 'long section 8.9e35' is numbered beyond 2147483647"),
            std::string::npos)
      << r.output;
}

// Found by opencrg_fuzzer (tests/fuzz/regressions/opencrg_fuzzer/
// duplicate_banking_channel.crg): a second "reference line banking" channel doubled
// the banking values, two a cross section.
TEST(ImportCrgDamage, ASecondReferenceLineChannelOfOneKindIsRefused) {
  TempDir dir;
  const std::string bad = dir.File("twice.crg"), db = dir.File("t.sqlite");
  std::ofstream(bad) << "$ROAD_CRG\nREFERENCE_LINE_INCREMENT = 1.0\nLONG_SECTION_V_RIGHT = -1.0\n"
                        "LONG_SECTION_V_LEFT = 1.0\n$\n$KD_Definition\n#:LRFI\nD:reference line banking,m/m\n"
                        "D:long section 1,m\nD:long section 2,m\nD:reference line banking,m/m\n$\n$$$$\n"
                        "0.0 0.0 0.0 0.0\n0.0 0.0 0.0 0.0\n";
  CommandResult r = Import("crg --db " + db + " --terrain twice --file " + bad);
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find(bad + ":11: a second channel 'reference line banking' (the first is on line 8)"),
            std::string::npos)
      << r.output;
}

}  // namespace
}  // namespace vtim

namespace vtim {
namespace {

using testing::CommandResult;
using testing::Import;
using testing::TempDir;

// Found by opencrg_fuzzer (tests/fuzz/regressions/opencrg_fuzzer/binary_infinite_height.crg):
// a binary (KRBI) value of +infinity among the heights passed the reader, which
// treats only NaN as missing; it is now refused naming the cross section.
TEST(ImportCrgDamage, AnInfiniteBinaryHeightIsRefusedNamingItsCrossSection) {
  const std::string bad = (std::filesystem::path(VTIM_TESTS_DIR) /
                           "fuzz/regressions/opencrg_fuzzer/binary_infinite_height.crg").string();
  ASSERT_TRUE(std::filesystem::exists(bad)) << bad;
  TempDir dir;
  const std::string db = dir.File("t.sqlite");
  CommandResult r = Import("crg --db " + db + " --terrain inf --file " + bad);
  EXPECT_EQ(r.code, 1) << r.output;
  EXPECT_NE(r.output.find("an infinite height at v = "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("cross section"), std::string::npos) << r.output;
  EXPECT_FALSE(std::filesystem::exists(db)) << "a failed import removes the file it created";
}

// Found by opencrg_fuzzer: long sections 1e117 m apart (a spacing far wider than
// the road is long) gave a grid of one node across, which no terrain can be.
TEST(ImportCrgDamage, ARoadNarrowerThanOneSpacingStillMakesAGridOfTwoNodesEachWay) {
  const std::string path = (std::filesystem::path(VTIM_TESTS_DIR) /
                            "fuzz/regressions/opencrg_fuzzer/grid_narrower_than_one_spacing.crg").string();
  std::ifstream in(path, std::ios::binary);
  ASSERT_TRUE(in) << path;
  const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  int resampled = 0;
  for (bool repair : {false, true}) {
    tools::CrgReadOptions options;
    options.restore_carriage_returns = repair;
    StatusOr<tools::CrgRoad> road = tools::ParseCrg(path, file, options);
    if (!road.ok()) continue;
    const tools::CrgReferenceLine line = tools::BuildReferenceLine(*road);
    TerrainInfo info;
    std::string report;
    StatusOr<TerrainRasters> r = tools::RastersFromCrg(*road, line, tools::CrgGridOptions(), &info, &report);
    if (!r.ok()) continue;
    ++resampled;
    EXPECT_GE(info.grid.nodes_x, 2);
    EXPECT_GE(info.grid.nodes_y, 2);
    EXPECT_EQ(r->height.size(), size_t(info.grid.nodes_x) * size_t(info.grid.nodes_y));
  }
  EXPECT_GT(resampled, 0) << "the file is read and resampled in at least one mode";
}

}  // namespace
}  // namespace vtim
