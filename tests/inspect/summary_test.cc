// vtim-inspect summary, and what every command does with bad input, a locked file and
// the database file itself: totals checked against an independent sum over the soil
// tiles and against what the engine reported for its steps.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>

#include "inspect_fixture.h"

namespace vtim {
namespace {

// The numbers of one summary line ("  rut depth: max 0.01 m at (100.05, 50.05), ...").
std::vector<double> Line(const std::string& out, const std::string& label, int count) {
  return NumbersAfter(out, "  " + label + ":", count);
}

TEST_F(InspectTest, SummaryAgreesWithADirectSumOverTheSoilTiles) {
  const CommandResult r = Run("summary --db " + db_ + " --terrain demo");
  ASSERT_EQ(r.code, 0) << r.err;
  const RawState raw = ReadRawState(db_, "demo");
  const double area = raw.spacing * raw.spacing;
  int touched = 0;
  double rut_sum = 0, sinkage = 0, berm = 0, removed = 0, energy = 0;
  for (const testing::RawColumn& c : raw.columns) {
    sinkage += c.sinkage * area;
    berm += c.berm * area;
    removed += c.removed * area;
    energy += c.vertical_energy + c.horizontal_energy;
    if (!c.touched) continue;
    ++touched;
    rut_sum += std::max(0.0, -c.change);
  }
  ASSERT_GT(touched, 0);
  const testing::RawColumn deepest = raw.Deepest();
  EXPECT_NE(r.out.find(std::to_string(raw.tiles) + " soil tiles with state"), std::string::npos) << r.out;
  const std::vector<double> t = Line(r.out, "touched area", 2);
  ASSERT_EQ(t.size(), 2u) << r.out;
  EXPECT_NEAR(t[0], touched * area, Near(touched * area));
  EXPECT_EQ(t[1], touched);
  const std::vector<double> rut = Line(r.out, "rut depth", 4);
  ASSERT_EQ(rut.size(), 4u) << r.out;
  EXPECT_NEAR(rut[0], -deepest.change, Near(deepest.change));
  EXPECT_NEAR(rut[1], deepest.x, 1e-6);
  EXPECT_NEAR(rut[2], deepest.y, 1e-6);
  EXPECT_NEAR(rut[3], rut_sum / touched, Near(rut_sum / touched));
  EXPECT_NEAR(Line(r.out, "displaced volume", 1).at(0), sinkage, Near(sinkage));
  const std::vector<double> b = Line(r.out, "berm volume", 2);
  EXPECT_NEAR(b.at(0), berm, Near(berm));
  EXPECT_NEAR(b.at(1), removed, Near(removed));
  EXPECT_NEAR(Line(r.out, "energy spent", 1).at(0), energy, Near(energy));
}

TEST_F(InspectTest, DisplacedVolumeAndEnergyAreWhatTheLoadsCompactedAndSpent) {
  const CommandResult r = Run("summary --db " + db_ + " --terrain demo");
  ASSERT_EQ(r.code, 0) << r.err;
  // The engine's own account of its steps, summed over the steps.
  EXPECT_NEAR(Line(r.out, "displaced volume", 1).at(0), current_.compacted_volume, Near(current_.compacted_volume));
  EXPECT_NEAR(Line(r.out, "energy spent", 1).at(0), current_.energy, Near(current_.energy));
  // Bulldozing moves soil, it does not make any: what left the ruts is in the berms.
  const std::vector<double> b = Line(r.out, "berm volume", 2);
  ASSERT_GT(b.at(1), 0.0) << "the bulldozing steps moved soil";
  EXPECT_NEAR(b.at(0), b.at(1), 1e-3 * b.at(1));
  // The rut is under the loads and no deeper than the soil could settle.
  const std::vector<double> rut = Line(r.out, "rut depth", 3);
  EXPECT_LT(std::fabs(rut.at(1) - kRut2X), 0.5 + kPatch);
  EXPECT_LT(std::fabs(rut.at(2) - kRut2Y), kPatch / 2);
  EXPECT_GT(rut.at(0), 1e-3);
  EXPECT_LT(rut.at(0), 0.1);
  // Mass is conserved: the compacted soil holds rho0 times the volume it lost.
  const RawState raw = ReadRawState(db_, "demo");
  double expected_mass = 0;
  for (const testing::RawColumn& c : raw.columns) {
    for (size_t k = 0; k < c.density.size(); ++k) {
      if (c.density[k] > c.initial[k]) {
        expected_mass +=
            double(c.initial[k]) * raw.h0[k] * (1 - double(c.initial[k]) / c.density[k]) * raw.spacing * raw.spacing;
      }
    }
  }
  const std::vector<double> compacted = Line(r.out, "compacted soil", 4);  // m^3, nodes, kg/m^3, kg
  ASSERT_EQ(compacted.size(), 4u) << r.out;
  EXPECT_GT(compacted[2], 0.0) << "density change";
  EXPECT_NEAR(compacted[3], expected_mass, Near(expected_mass));
}

TEST_F(InspectTest, ASnapshotShowsTheStateItNamed) {
  const CommandResult first = Run("summary --db " + db_ + " --terrain demo --snapshot first");
  ASSERT_EQ(first.code, 0) << first.err;
  const RawState raw = ReadRawState(db_, "demo", "first");
  EXPECT_NEAR(Line(first.out, "rut depth", 1).at(0), -raw.Deepest().change, Near(raw.Deepest().change));
  EXPECT_NEAR(Line(first.out, "displaced volume", 1).at(0), first_.compacted_volume, Near(first_.compacted_volume));
  EXPECT_LT(std::fabs(Line(first.out, "rut depth", 2).at(1) - kRut1X), kPatch / 2) << "only the first rut";
  const CommandResult pristine = Run("summary --db " + db_ + " --terrain demo --snapshot pristine");
  ASSERT_EQ(pristine.code, 0) << pristine.err;
  EXPECT_EQ(Line(pristine.out, "touched area", 2).at(1), 0);
  EXPECT_EQ(Line(pristine.out, "energy spent", 1).at(0), 0);
  // Without --terrain, every terrain; the gully's own numbers are its own.
  const CommandResult all = Run("summary --db " + db_);
  ASSERT_EQ(all.code, 0) << all.err;
  const size_t at = all.out.find("terrain 'gully' (EPSG:26913)");
  ASSERT_NE(at, std::string::npos) << all.out;
  EXPECT_NEAR(Line(all.out.substr(at), "displaced volume", 1).at(0), gully_applied_.compacted_volume,
              Near(gully_applied_.compacted_volume));
}

struct Refusal {
  std::string args;
  int code;
  std::vector<std::string> words;
};

TEST_F(InspectTest, BadInputIsRefusedNamingTheOptionAndTheBound) {
  const std::string db = " --db " + db_;
  const std::string out = Out("refused.png");
  const Refusal cases[] = {
      {"summary" + db + " --terrain mars", 1, {"--terrain 'mars'", "'demo'", "'gully'"}},
      {"map" + db + " --terrain demo --layer dz --snapshot never --out " + out, 1, {"--snapshot 'never'", "'first'"}},
      {"map" + db + " --terrain demo --layer slope --out " + out, 2, {"--layer 'slope'", "dz, berm"}},
      {"map" + db + " --terrain demo --layer dz --bbox 390,290,410,310 --out " + out,
       1,
       {"--bbox 390,290,410,310", "x in [0, 400], y in [0, 300]"}},
      {"map" + db + " --terrain demo --layer dz --bbox 10,10,5,20 --out " + out, 2, {"--bbox", "x0 < x1"}},
      {"map" + db + " --terrain demo --layer density --depth 0.7 --out " + out, 1, {"--depth 0.7", "[0, 0.6)"}},
      {"map" + db + " --terrain demo --layer dz --px 0.0001 --out " + out, 2, {"--px 0.0001", "16777216"}},
      {"map" + db + " --terrain demo --layer dz --colour red --out " + out, 2, {"unknown option '--colour'", "--z-factor"}},
      {"map" + db + " --terrain demo --layer dz --z-factor 10 --out " + out, 2, {"--z-factor", "relief only"}},
      {"map" + db + " --terrain demo --layer dz", 2, {"--out is required"}},
      {"map" + db + " --terrain demo --layer dz --snapshot pristine --out " + out, 1, {"no disturbed soil", "--bbox"}},
      {"profile" + db + " --terrain demo --from 10,10 --to 500,10 --out " + Out("refused"),
       1,
       {"--to 500,10", "x in [0, 400]"}},
      {"profile" + db + " --terrain demo --from 10 --to 20,10 --out " + Out("refused"), 2, {"--from '10'", "x,y"}},
      {"diff" + db + " --terrain demo --a first --b later --layer dz --out " + out, 1, {"--b 'later'", "'first'"}},
      {"diff" + db + " --terrain demo --a first --b current --layer relief --out " + out, 2, {"--layer relief"}},
      {"export" + db + " --terrain demo --layer dz --format shp --out " + out, 2, {"--format 'shp'"}},
      {"export" + db + " --terrain demo --format vtk --layer dz --out " + out, 2, {"--layer 'dz' is not density"}},
      {"summary --db " + Out("nowhere.sqlite"), 1, {"nowhere.sqlite", "no such database file"}},
      {"survey" + db, 2, {"unknown command 'survey'"}},
  };
  for (const Refusal& c : cases) {
    std::filesystem::remove(out);
    const CommandResult r = Run(c.args);
    EXPECT_EQ(r.code, c.code) << c.args << "\n" << r.err;
    for (const std::string& w : c.words) EXPECT_NE(r.err.find(w), std::string::npos) << c.args << "\n" << r.err;
    EXPECT_FALSE(std::filesystem::exists(out)) << c.args << ": no output on failure";
  }
}

TEST_F(InspectTest, ALockedFileIsAClearErrorWithinASecondOrTwo) {
  const std::string copy = Out("locked.sqlite");
  std::filesystem::copy_file(db_, copy, std::filesystem::copy_options::overwrite_existing);
  sqlite3* holder = nullptr;
  ASSERT_EQ(sqlite3_open(copy.c_str(), &holder), SQLITE_OK);
  ASSERT_EQ(sqlite3_exec(holder, "PRAGMA locking_mode = EXCLUSIVE; BEGIN EXCLUSIVE;", nullptr, nullptr, nullptr),
            SQLITE_OK);
  const auto start = std::chrono::steady_clock::now();
  const CommandResult r = Run("summary --db " + copy);
  const double waited = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  sqlite3_exec(holder, "ROLLBACK", nullptr, nullptr, nullptr);
  sqlite3_close(holder);
  EXPECT_EQ(r.code, 1) << r.out;
  EXPECT_NE(r.err.find("--db " + copy), std::string::npos) << r.err;
  EXPECT_NE(r.err.find("locked"), std::string::npos) << r.err;
  EXPECT_LT(waited, 4.0);
  EXPECT_EQ(Run("summary --db " + copy).code, 0) << "readable again once the lock is gone";
}

TEST_F(InspectTest, TheToolNeverWritesTheDatabase) {
  namespace fs = std::filesystem;
  const std::string bytes = testing::ReadFile(db_);
  const auto mtime = fs::last_write_time(db_);
  const std::string box = " --bbox 98,48,106,52";
  for (const std::string& args :
       {"summary --db " + db_, "map --db " + db_ + " --terrain demo --layer relief" + box + " --out " + Out("w.png"),
        "profile --db " + db_ + " --terrain demo --from 99,50 --to 101,50 --out " + Out("w"),
        "diff --db " + db_ + " --terrain demo --a pristine --b current --layer dz --out " + Out("w.png"),
        "export --db " + db_ + " --terrain demo --layer dz --format geotiff --out " + Out("w.tif"),
        "export --db " + db_ + " --terrain demo --format vtk --out " + Out("w.vti")}) {
    ASSERT_EQ(Run(args).code, 0) << args;
    EXPECT_EQ(testing::ReadFile(db_), bytes) << args;
    EXPECT_EQ(fs::last_write_time(db_), mtime) << args;
    // A reader of a WAL file may create an empty FILE-wal (and FILE-shm) beside it.
    if (fs::exists(db_ + "-wal")) {
      EXPECT_EQ(fs::file_size(db_ + "-wal"), 0u) << args;
    }
  }
}

}  // namespace
}  // namespace vtim
