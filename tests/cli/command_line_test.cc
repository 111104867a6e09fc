// The command-line manners every vtim program shares (tools/cli/, docs/TOOLS.md,
// "Command-line manners"): every program and every command answers --help, -h and
// --version on stdout with exit status 0; an unknown option, a missing value and a
// bad number are refused with exit status 2 and a message on stderr that names the
// option and points at --help. The real binaries run as a user runs them.
#include <gtest/gtest.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "support/process.h"
#include "support/temp_dir.h"
#include "vtim/cli/command_line.h"

namespace vtim {
namespace {

using testing::ChildProcess;
using testing::TempDir;

struct Outcome {
  int code = -1;
  std::string out, err;
};

// Runs a program to its end; one still running after a minute (a server that started
// where it should have refused) is killed and counts as exit status -1.
Outcome RunTool(const std::vector<std::string>& argv, const TempDir& dir) {
  static int n = 0;
  ChildProcess p(argv, dir.path().string(), "run" + std::to_string(n++));
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while (p.Running() && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  Outcome o;
  o.code = p.Running() ? -1 : p.Wait();
  o.out = p.Stdout();
  o.err = p.Stderr();
  return o;
}

std::string FileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

// A program, one of its commands ("" for a program without commands) and every option
// that command takes: its help must name them all (the names scripts use).
struct Command {
  const char* binary;
  const char* tool;
  std::string command;
  std::vector<std::string> options;
};

const std::vector<Command>& Commands() {
  static const std::vector<Command> commands = {
      {VTIM_IMPORT_BIN, "vtim-import", "demo", {"--db", "--terrain"}},
      {VTIM_IMPORT_BIN, "vtim-import", "dem",
       {"--db", "--terrain", "--file", "--band", "--epsg", "--assign-epsg", "--target-epsg", "--tile-cells", "--rci",
        "--uscs"}},
      {VTIM_IMPORT_BIN, "vtim-import", "xyz",
       {"--db", "--terrain", "--file", "--spacing", "--epsg", "--tile-cells", "--rci", "--uscs"}},
      {VTIM_IMPORT_BIN, "vtim-import", "rci", {"--db", "--terrain", "--file", "--value"}},
      {VTIM_IMPORT_BIN, "vtim-import", "uscs", {"--db", "--terrain", "--file", "--value"}},
      {VTIM_IMPORT_BIN, "vtim-import", "crg",
       {"--db", "--terrain", "--file", "--spacing", "--margin", "--epsg", "--tile-cells", "--rci", "--uscs",
        "--repair"}},
      {VTIM_IMPORT_BIN, "vtim-import", "soil-map",
       {"--db", "--terrain", "--file", "--uscs-field", "--rci-field", "--layer-crs"}},
      {VTIM_IMPORT_BIN, "vtim-import", "nurbs", {"--db", "--terrain", "--file"}},
      {VTIM_IMPORT_BIN, "vtim-import", "soil-grid", {"--db", "--terrain", "--spacing", "--layers"}},
      {VTIM_INSPECT_BIN, "vtim-inspect", "summary", {"--db", "--terrain", "--snapshot"}},
      {VTIM_INSPECT_BIN, "vtim-inspect", "map",
       {"--db", "--terrain", "--layer", "--depth", "--z-factor", "--snapshot", "--bbox", "--px", "--out"}},
      {VTIM_INSPECT_BIN, "vtim-inspect", "profile",
       {"--db", "--terrain", "--from", "--to", "--step", "--snapshot", "--out"}},
      {VTIM_INSPECT_BIN, "vtim-inspect", "diff",
       {"--db", "--terrain", "--a", "--b", "--layer", "--depth", "--bbox", "--px", "--out"}},
      {VTIM_INSPECT_BIN, "vtim-inspect", "export",
       {"--db", "--terrain", "--layer", "--depth", "--format", "--encoding", "--snapshot", "--bbox", "--px", "--out"}},
      {VTIM_INSPECT_BIN, "vtim-inspect", "serve", {"--db", "--listen"}},
      {VTIM_LAB_BIN, "vtim-lab", "stress", {"--loads", "--points", "--soil", "--nu"}},
      {VTIM_LAB_BIN, "vtim-lab", "node", {"--soil", "--stress", "--density", "--thickness", "--area"}},
      {VTIM_LAB_BIN, "vtim-lab", "paper-table1", {"--speeds", "--tau-c", "--depth", "--front-share"}},
      {VTIM_LAB_BIN, "vtim-lab", "paper-table2", {"--out", "--grid", "--element", "--hold", "--dt"}},
      {VTIM_DRIVE_BIN, "vtim-drive", "",
       {"--server", "--terrain", "--vehicle", "--speed", "--torque", "--duration", "--distance", "--path",
        "--path-csv", "--start", "--repeat", "--csv", "--csv-every", "--dt", "--unary", "--tire-grid", "--name",
        "--quiet", "--ca", "--token", "--token-file", "--client-cert", "--client-key"}},
      {VTIM_SERVER_BIN, "vtim-server", "",
       {"--db", "--listen", "--backend", "--cache-tiles", "--checkpoint-interval", "--soil-cache-tiles",
        "--device-soil-tiles", "--step-threads", "--batch-window-us", "--tls-cert", "--tls-key", "--tls-client-ca",
        "--tokens", "--max-sessions", "--max-inflight-steps", "--shutdown-grace", "--read-only", "--memory-budget-mb"}},
  };
  return commands;
}

std::vector<std::string> Argv(const Command& c, std::vector<std::string> args) {
  if (!c.command.empty()) args.insert(args.begin(), c.command);
  args.insert(args.begin(), c.binary);
  return args;
}

std::string Name(const Command& c) { return std::string(c.tool) + (c.command.empty() ? "" : " " + c.command); }

TEST(CommandLine, EveryCommandAnswersHelpAndHOnStdoutNamingItsOptions) {
  TempDir dir;
  for (const Command& c : Commands()) {
    for (const char* flag : {"--help", "-h"}) {
      const Outcome o = RunTool(Argv(c, {flag}), dir);
      EXPECT_EQ(o.code, 0) << Name(c) << " " << flag << "\n" << o.out << o.err;
      EXPECT_NE(o.out.find("Usage: " + Name(c)), std::string::npos) << Name(c) << " " << flag << "\n" << o.out;
      for (const std::string& option : c.options) {
        EXPECT_NE(o.out.find(option + " "), std::string::npos) << Name(c) << " " << flag << ": no " << option << "\n"
                                                               << o.out;
      }
      EXPECT_NE(o.out.find("Exit status:"), std::string::npos) << Name(c) << " " << flag << "\n" << o.out;
      std::istringstream lines(o.out);
      for (std::string line; std::getline(lines, line);) {
        EXPECT_LE(line.size(), 100u) << Name(c) << " " << flag << ": a help line wider than 100 columns\n" << line;
      }
      EXPECT_EQ(o.err, "") << Name(c) << " " << flag;
    }
  }
}

TEST(CommandLine, EveryProgramListsItsCommandsOnHelp) {
  TempDir dir;
  for (const Command& c : Commands()) {
    if (c.command.empty()) continue;
    const Outcome o = RunTool({c.binary, "--help"}, dir);
    EXPECT_EQ(o.code, 0) << c.tool << "\n" << o.err;
    EXPECT_NE(o.out.find("  " + c.command + " "), std::string::npos) << c.tool << ": no " << c.command << "\n" << o.out;
  }
}

TEST(CommandLine, EveryProgramAndCommandAnswersVersionWithTheProjectVersion) {
  TempDir dir;
  for (const Command& c : Commands()) {
    for (const std::vector<std::string>& argv :
         {std::vector<std::string>{c.binary, "--version"}, Argv(c, {"--version"})}) {
      const Outcome o = RunTool(argv, dir);
      EXPECT_EQ(o.code, 0) << Name(c) << " --version\n" << o.err;
      EXPECT_EQ(o.out, std::string(c.tool) + " " + VTIM_PROJECT_VERSION + "\n") << Name(c);
    }
  }
  EXPECT_STREQ(cli::Version(), VTIM_PROJECT_VERSION);
}

// One bad command line of each kind for each program: the option it names, and the
// arguments that come before it (what the command needs, so that only that is wrong).
struct Refusal {
  const char* binary;
  std::vector<std::string> args;
  std::string named;  // in the message
};

TEST(CommandLine, AnUnknownOptionAMissingValueAndABadNumberExitTwoNamingTheOption) {
  TempDir dir;
  const std::string db = dir.File("never.sqlite"), csv = dir.File("s.csv");
  const std::vector<Refusal> refusals = {
      {VTIM_IMPORT_BIN, {"dem", "--db", db, "--terrain", "t", "--file", "x.asc", "--colour", "red"}, "'--colour'"},
      {VTIM_IMPORT_BIN, {"dem", "--db", db, "--terrain", "t", "--file"}, "--file"},
      {VTIM_IMPORT_BIN, {"dem", "--db", db, "--terrain", "t", "--file", "x.asc", "--band", "two"}, "--band: 'two'"},
      {VTIM_IMPORT_BIN, {"xyz", "--db", db, "--terrain", "t", "--file", "x.csv", "--spacing", "-1"}, "--spacing: '-1'"},
      {VTIM_INSPECT_BIN, {"map", "--db", db, "--terrain", "t", "--layer", "dz", "--out", "m.png", "--colour", "red"},
       "'--colour'"},
      {VTIM_INSPECT_BIN, {"map", "--db", db, "--terrain", "t", "--layer", "dz", "--out"}, "--out"},
      {VTIM_INSPECT_BIN, {"map", "--db", db, "--terrain", "t", "--layer", "dz", "--px", "wide", "--out", "m.png"},
       "--px: 'wide'"},
      {VTIM_LAB_BIN, {"node", "--soil", "CL", "--stress", csv, "--colour", "red"}, "'--colour'"},
      {VTIM_LAB_BIN, {"node", "--soil", "CL", "--stress"}, "--stress"},
      {VTIM_LAB_BIN, {"node", "--soil", "CL", "--stress", csv, "--thickness", "thin"}, "--thickness: 'thin'"},
      {VTIM_DRIVE_BIN, {"--server", "127.0.0.1:1", "--colour", "red"}, "'--colour'"},
      {VTIM_DRIVE_BIN, {"--server", "127.0.0.1:1", "--dt"}, "--dt"},
      {VTIM_DRIVE_BIN, {"--server", "127.0.0.1:1", "--dt", "fast"}, "--dt fast"},
      {VTIM_SERVER_BIN, {"--db", db, "--colour", "red"}, "'--colour'"},
      {VTIM_SERVER_BIN, {"--db", db, "--listen"}, "--listen"},
      {VTIM_SERVER_BIN, {"--db", db, "--cache-tiles", "many"}, "--cache-tiles"},
      {VTIM_SERVER_BIN, {"--db", db, "--cache-tiles", "3"}, "--cache-tiles must be in [4, 4194304]"},
      {VTIM_SERVER_BIN, {"--db", db, "--max-sessions", "0"}, "--max-sessions must be in [1, 65536]"},
      {VTIM_SERVER_BIN, {"--db", db, "--shutdown-grace", "601"}, "--shutdown-grace must be in [0, 600] s"},
      {VTIM_SERVER_BIN, {"--db", db, "--backend", "gpu"}, "--backend must be auto, cpu or cuda"},
      {VTIM_SERVER_BIN, {"--db", db, "--memory-budget-mb", "15"}, "--memory-budget-mb must be in [16, 1073741824] MiB"},
      {VTIM_SERVER_BIN, {"--db", db, "--memory-budget-mb", "1073741825"}, "--memory-budget-mb must be in [16, 1073741824]"},
      {VTIM_SERVER_BIN, {"--db", db, "--read-only=maybe"}, "--read-only is a flag: it takes no value"},
      {VTIM_DRIVE_BIN, {"--server", "127.0.0.1:1", "--quiet=no"}, "--quiet is a flag: it takes no value"},
  };
  for (const Refusal& r : refusals) {
    std::vector<std::string> argv = r.args;
    argv.insert(argv.begin(), r.binary);
    std::string line;
    for (const std::string& a : argv) line += a + " ";
    const Outcome o = RunTool(argv, dir);
    EXPECT_EQ(o.code, cli::kUsageError) << line << "\n" << o.err;
    EXPECT_NE(o.err.find(r.named), std::string::npos) << line << "\n" << o.err;
    EXPECT_NE(o.err.find("--help lists the"), std::string::npos) << line << "\n" << o.err;
    EXPECT_FALSE(std::filesystem::exists(db)) << line << ": a refused command line wrote nothing";
  }
}

// Every file a program reads that is named on its command line: when it is not there,
// the message names it and says "no such file" (not the words of GDAL, SQLite or the
// stream library), the program exits with its status for it, and the database the
// command would have changed is left as it was.
TEST(CommandLine, AMissingInputFileIsSaidToBeNoSuchFileNamingIt) {
  TempDir dir;
  const std::string db = dir.File("demo.sqlite");
  ASSERT_EQ(RunTool({VTIM_IMPORT_BIN, "demo", "--db", db}, dir).code, 0);
  const std::string stored = FileBytes(db);
  const std::string csv = dir.File("p.csv"), loads = dir.File("l.csv");
  std::ofstream(csv) << "x,y,depth\n0,0,0.1\n";
  std::ofstream(loads) << "x,y,fz,fx,fy\n0,0,1000,0,0\n";
  const std::string missing = dir.File("nowhere/missing");  // a folder that is not there either
  const std::string gone = dir.File("missing.dat");
  struct Case {
    const char* binary;
    std::vector<std::string> args;
    int code;
    std::string words;
  };
  const std::vector<Case> cases = {
      {VTIM_IMPORT_BIN, {"dem", "--db", dir.File("new.sqlite"), "--terrain", "t", "--file", gone}, 1,
       gone + ": no such file"},
      {VTIM_IMPORT_BIN, {"dem", "--db", dir.File("new.sqlite"), "--terrain", "t", "--file", missing}, 1,
       missing + ": no such file"},
      {VTIM_IMPORT_BIN, {"crg", "--db", dir.File("new.sqlite"), "--terrain", "t", "--file", gone}, 1,
       gone + ": no such file"},
      {VTIM_IMPORT_BIN, {"xyz", "--db", dir.File("new.sqlite"), "--terrain", "t", "--spacing", "1", "--file", gone},
       1, gone + ": no such file"},
      {VTIM_IMPORT_BIN, {"rci", "--db", db, "--terrain", "demo", "--file", gone}, 1, gone + ": no such file"},
      {VTIM_IMPORT_BIN, {"uscs", "--db", db, "--terrain", "demo", "--file", gone}, 1, gone + ": no such file"},
      {VTIM_IMPORT_BIN, {"soil-map", "--db", db, "--terrain", "demo", "--file", gone, "--uscs-field", "U"}, 1,
       gone + ": no such file"},
      {VTIM_IMPORT_BIN, {"nurbs", "--db", db, "--terrain", "demo", "--file", gone}, 1, gone + ": no such file"},
      {VTIM_IMPORT_BIN, {"rci", "--db", gone, "--terrain", "demo", "--value", "50"}, 1, gone + ": no such"},
      {VTIM_INSPECT_BIN, {"summary", "--db", gone}, 1, gone + ": no such"},
      {VTIM_LAB_BIN, {"stress", "--loads", gone, "--points", csv}, 1, gone + ": no such file"},
      {VTIM_LAB_BIN, {"stress", "--loads", loads, "--points", gone}, 1, gone + ": no such file"},
      {VTIM_LAB_BIN, {"node", "--soil", "CL", "--stress", gone}, 1, gone + ": no such file"},
      // vtim-drive reads its files before it reaches a server (nothing listens on port 1).
      {VTIM_DRIVE_BIN, {"--server", "127.0.0.1:1", "--vehicle", gone}, 2, "--vehicle " + gone + ": no such file"},
      {VTIM_DRIVE_BIN, {"--server", "127.0.0.1:1", "--path-csv", gone}, 2, "--path-csv " + gone + ": no such file"},
      {VTIM_DRIVE_BIN, {"--server", "127.0.0.1:1", "--ca", gone}, 2, "--ca " + gone + ": no such file"},
      {VTIM_DRIVE_BIN, {"--server", "127.0.0.1:1", "--ca", csv, "--token-file", gone}, 2,
       "--token-file " + gone + ": no such file"},
      {VTIM_SERVER_BIN, {"--db", gone, "--listen", "127.0.0.1:0"}, 1, gone + ": no such"},
      {VTIM_SERVER_BIN, {"--db", db, "--listen", "127.0.0.1:0", "--tls-cert", gone, "--tls-key", csv}, 1,
       "--tls-cert " + gone + ": no such file"},
  };
  for (const Case& c : cases) {
    std::vector<std::string> argv = c.args;
    argv.insert(argv.begin(), c.binary);
    std::string line;
    for (const std::string& a : argv) line += a + " ";
    const Outcome o = RunTool(argv, dir);
    EXPECT_EQ(o.code, c.code) << line << "\n" << o.err;
    EXPECT_NE(o.err.find(c.words), std::string::npos) << line << "\n" << o.err;
    EXPECT_EQ(o.err.find("GDAL"), std::string::npos) << line << "\n" << o.err;
  }
  EXPECT_EQ(FileBytes(db), stored) << "a refused file changed nothing stored";
  EXPECT_FALSE(std::filesystem::exists(dir.File("new.sqlite"))) << "an import that failed removed what it created";
  EXPECT_FALSE(std::filesystem::exists(gone));
}

TEST(CommandLine, AProgramWithCommandsNamesAnUnknownOrMissingCommand) {
  TempDir dir;
  for (const char* binary : {VTIM_IMPORT_BIN, VTIM_INSPECT_BIN, VTIM_LAB_BIN}) {
    Outcome o = RunTool({binary, "survey"}, dir);
    EXPECT_EQ(o.code, cli::kUsageError) << binary << "\n" << o.err;
    EXPECT_NE(o.err.find("unknown command 'survey'"), std::string::npos) << binary << "\n" << o.err;
    o = RunTool({binary}, dir);
    EXPECT_EQ(o.code, cli::kUsageError) << binary << "\n" << o.err;
    EXPECT_NE(o.err.find("a command is required"), std::string::npos) << binary << "\n" << o.err;
    EXPECT_NE(o.err.find("--help lists the commands"), std::string::npos) << binary << "\n" << o.err;
  }
}

// docs/API.md's table of vtim-server's options and `vtim-server --help` name the same
// options: one added to the server's table of rows without its documentation, or
// documented but gone, fails here.
TEST(CommandLine, TheServerOptionsOfApiMdAreThoseOfItsHelp) {
  std::set<std::string> documented, helped;
  std::istringstream api(FileBytes(std::string(VTIM_SOURCE_DIR) + "/docs/API.md"));
  for (std::string line; std::getline(api, line);) {
    if (line.rfind("| `--", 0) != 0) continue;
    const size_t end = line.find_first_of(" `", 3);
    documented.insert(line.substr(3, end - 3));
  }
  TempDir dir;
  const Outcome o = RunTool({VTIM_SERVER_BIN, "--help"}, dir);
  ASSERT_EQ(o.code, 0) << o.err;
  std::istringstream help(o.out);
  for (std::string line; std::getline(help, line);) {
    if (line.rfind("  --", 0) != 0) continue;
    const std::string name = line.substr(2, line.find(' ', 2) - 2);
    if (name != "--version") helped.insert(name);
  }
  EXPECT_GE(documented.size(), 17u) << "the table was not found in docs/API.md";
  EXPECT_EQ(documented, helped);
}

TEST(CommandLine, ARepeatedOptionKeepsItsLastValue) {
  auto app = cli::NewApp("vtim-test", "a test", "Exit status: 0.");
  app->add_option("--terrain", "a terrain")->type_name("NAME");
  const std::string flag_help = "a flag";
  app->add_flag("--quiet", flag_help);
  app->parse("--quiet --terrain a --terrain b", false);
  const std::map<std::string, std::string> given = cli::GivenOptions(*app);
  ASSERT_EQ(given.size(), 2u);
  EXPECT_EQ(given.at("terrain"), "b") << "the last given";
  EXPECT_EQ(given.at("quiet"), "");
}

}  // namespace
}  // namespace vtim
