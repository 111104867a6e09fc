#include "args.h"

#include <cmath>
#include <cstdlib>
#include <sstream>
#include <vector>

namespace vtim::inspect {
namespace {

// Comma-separated finite numbers; false when one is not a number.
bool SplitNumbers(const std::string& text, std::vector<double>* out) {
  out->clear();
  std::stringstream in(text);
  std::string item;
  while (std::getline(in, item, ',')) {
    char* end = nullptr;
    const double v = std::strtod(item.c_str(), &end);
    if (item.empty() || *end != '\0' || !std::isfinite(v)) return false;
    out->push_back(v);
  }
  return !text.empty() && text.back() != ',';
}

}  // namespace

Status Require(const Args& args, const char* key) {
  if (!args.count(key)) return Status::InvalidArgument(std::string("--") + key + " is required");
  return Status::Ok();
}

std::string Get(const Args& args, const char* key, const std::string& fallback) {
  auto it = args.find(key);
  return it == args.end() ? fallback : it->second;
}

StatusOr<double> ParseNumber(const std::string& key, const std::string& text) {
  std::vector<double> v;
  if (!SplitNumbers(text, &v) || v.size() != 1) {
    return Status::InvalidArgument("--" + key + " '" + text + "' is not a number");
  }
  return v[0];
}

StatusOr<double> ParsePositive(const std::string& key, const std::string& text) {
  StatusOr<double> v = ParseNumber(key, text);
  if (v.ok() && !(*v > 0)) return Status::InvalidArgument("--" + key + " " + text + " must be > 0 m");
  return v;
}

StatusOr<WorldBox> ParsePoint(const std::string& key, const std::string& text) {
  std::vector<double> v;
  if (!SplitNumbers(text, &v) || v.size() != 2) {
    return Status::InvalidArgument("--" + key + " '" + text + "': expected x,y (2 numbers, world m)");
  }
  WorldBox b;
  b.x0 = b.x1 = v[0];
  b.y0 = b.y1 = v[1];
  return b;
}

StatusOr<WorldBox> ParseBox(const std::string& key, const std::string& text) {
  std::vector<double> v;
  if (!SplitNumbers(text, &v) || v.size() != 4) {
    return Status::InvalidArgument("--" + key + " '" + text + "': expected x0,y0,x1,y1 (4 numbers, world m)");
  }
  if (!(v[0] < v[2] && v[1] < v[3])) {
    return Status::InvalidArgument("--" + key + " '" + text + "': needs x0 < x1 and y0 < y1");
  }
  return WorldBox{v[0], v[1], v[2], v[3]};
}

}  // namespace vtim::inspect
