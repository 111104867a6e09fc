// The options of a vtim-inspect command as parsed by vtim/cli/command_line.h, and the
// parsers of their values. Every error names the option, what it got and what it
// needs ("--bbox '1,2,3': expected x0,y0,x1,y1 (4 numbers, m)"). Not synchronised.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "vtim/base/status.h"

namespace vtim::inspect {

using Args = std::map<std::string, std::string>;  // key without "--" -> value

// A rectangle in world coordinates, m.
struct WorldBox {
  double x0 = 0, y0 = 0, x1 = 0, y1 = 0;
};

Status Require(const Args& args, const char* key);
// The value of `key`, or `fallback` when it is absent.
std::string Get(const Args& args, const char* key, const std::string& fallback);

// A finite number; with bounds, in [lo, hi]; positive: > 0.
StatusOr<double> ParseNumber(const std::string& key, const std::string& text);
StatusOr<double> ParsePositive(const std::string& key, const std::string& text);
// "x,y", world m.
StatusOr<WorldBox> ParsePoint(const std::string& key, const std::string& text);  // x0, y0 set
// "x0,y0,x1,y1" with x0 < x1 and y0 < y1, world m.
StatusOr<WorldBox> ParseBox(const std::string& key, const std::string& text);

}  // namespace vtim::inspect
