// The command-line manners every vtim program shares (tools/cli/, docs/TOOLS.md,
// "Command-line manners"): every program and every command answers --help, -h and
// --version on stdout with exit status 0; an unknown option, a missing value and a
// bad number are refused with exit status 2 and a message on stderr that names the
// option and points at --help. The real binaries run as a user runs them.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>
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

Outcome RunTool(const std::vector<std::string>& argv, const TempDir& dir) {
  static int n = 0;
  ChildProcess p(argv, dir.path().string(), "run" + std::to_string(n++));
  Outcome o;
  o.code = p.Wait();
  o.out = p.Stdout();
  o.err = p.Stderr();
  return o;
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
        "--tokens", "--max-sessions", "--max-inflight-steps", "--shutdown-grace"}},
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
