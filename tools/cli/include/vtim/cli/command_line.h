// One command-line grammar for every vtim program (vtim-import, vtim-inspect,
// vtim-lab, vtim-drive, vtim-server), on CLI11:
//   - every program and every command answers --help and -h: its usage on stdout, exit 0;
//   - every program and every command answers --version: "vtim-import 0.1.0" (the
//     version of CMake's project(), compiled in here and nowhere else), exit 0;
//   - an unknown option or command, a missing value, a value that is not a number or is
//     out of its bounds is one message on stderr, "TOOL [COMMAND]: what is wrong", that
//     names the option, then a line pointing at --help; the exit status is kUsageError.
// A repeated option keeps its last value. docs/TOOLS.md, "Command-line manners".
// Thread safety: none; build and parse an App on one thread.
#pragma once

#include <CLI/CLI.hpp>
#include <map>
#include <memory>
#include <string>

namespace vtim::cli {

// The exit status of a bad command line, the same in every program.
constexpr int kUsageError = 2;

// vtim's version, "MAJOR.MINOR.PATCH", from CMake's project(VERSION ...).
const char* Version();

// An App named `tool` with -h/--help and --version (on it and, through fallthrough, on
// every command added later) and `footer` under its help and its commands' help (say
// there what the exit statuses mean).
std::unique_ptr<CLI::App> NewApp(const std::string& tool, const std::string& description, const std::string& footer);

// A command of `app` (vtim-import dem), its help the same as the program's.
CLI::App* AddCommand(CLI::App* app, const std::string& name, const std::string& description);

// Parses argv into `app`. Returns -1 when the program goes on; otherwise the status the
// program exits with after what was printed: 0 after --help or --version (on stdout),
// kUsageError after a command-line error (on stderr).
int Parse(CLI::App* app, int argc, char** argv);

// The options given to `command` (the App itself or one of its commands) on the
// command line: long name without "--" -> its last value ("" for a flag).
std::map<std::string, std::string> GivenOptions(const CLI::App& command);

// The name a message of `app` starts with: "vtim-inspect map" once map is chosen.
std::string CommandName(const CLI::App& app);

// Validators (CLI::Option::check) whose message names the value and its bound; CLI11
// puts the option's name in front: "--band: 'x' is not an integer in [1, 65535]".
// An integer in [lo, hi].
CLI::Validator Integer(long lo, long hi);
// A finite number in [lo, hi]; `unit` follows the bound in the message ("m/s").
CLI::Validator Number(double lo, double hi, const std::string& unit = "");
// A finite number > 0.
CLI::Validator Positive(const std::string& unit = "");
// Any finite number.
CLI::Validator Finite();

}  // namespace vtim::cli
