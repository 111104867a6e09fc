// Running the real vtim-inspect and reading what it wrote: its output, its PNGs
// (through libpng's own decoder) and the numbers of its reports.
#pragma once

#include <png.h>
#include <sys/wait.h>

#include <array>
#include <cctype>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

namespace vtim::testing {

struct CommandResult {
  int code = -1;
  std::string out, err;
};

// Runs vtim-inspect with `args` (a shell command line tail), capturing its output.
inline CommandResult Inspect(const std::string& args, const std::string& scratch_dir) {
  const std::string out = scratch_dir + "/stdout.txt", err = scratch_dir + "/stderr.txt";
  const int status = std::system((std::string(VTIM_INSPECT_BIN) + " " + args + " >" + out + " 2>" + err).c_str());
  CommandResult r;
  r.code = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  std::stringstream so, se;
  so << std::ifstream(out).rdbuf();
  se << std::ifstream(err).rdbuf();
  r.out = so.str();
  r.err = se.str();
  return r;
}

inline std::string ReadFile(const std::string& path) {
  std::stringstream s;
  s << std::ifstream(path, std::ios::binary).rdbuf();
  return s.str();
}

// --- PNG ---------------------------------------------------------------------------

struct Png {
  bool ok = false;
  int width = 0, height = 0;
  std::vector<uint8_t> rgb;
  std::array<int, 3> At(int x, int y) const {
    const size_t p = (size_t(y) * size_t(width) + size_t(x)) * 3;
    return {rgb[p], rgb[p + 1], rgb[p + 2]};
  }
};

// Reads a PNG through libpng's own decoder (it checks signature and CRCs).
inline Png ReadPng(const std::string& path) {
  Png p;
  png_image image;
  std::memset(&image, 0, sizeof(image));
  image.version = PNG_IMAGE_VERSION;
  if (!png_image_begin_read_from_file(&image, path.c_str())) return p;
  image.format = PNG_FORMAT_RGB;
  p.width = int(image.width);
  p.height = int(image.height);
  p.rgb.resize(PNG_IMAGE_SIZE(image));
  p.ok = png_image_finish_read(&image, nullptr, p.rgb.data(), 0, nullptr) != 0;
  return p;
}

// The numbers after `key` in text, skipping those glued to a word or a unit (the 2 of
// "m^2"), e.g. NumbersAfter("wrote a.png: 616 x 426 px", ".png: ", 2) = {616, 426}.
inline std::vector<double> NumbersAfter(const std::string& text, const std::string& key, int count) {
  std::vector<double> out;
  size_t at = text.find(key);
  if (at == std::string::npos) return out;
  at += key.size();
  auto starts = [&](size_t i) {
    const char c = text[i];
    const bool digit = std::isdigit(static_cast<unsigned char>(c)) ||
                       (c == '-' && i + 1 < text.size() && std::isdigit(static_cast<unsigned char>(text[i + 1])));
    if (!digit) return false;
    if (i == 0) return true;
    const char before = text[i - 1];
    return before == ' ' || before == '(' || before == '[' || before == ',' || before == '"' || before == '=' ||
           before == ':' || before == '\n';
  };
  while (int(out.size()) < count && at < text.size()) {
    if (!starts(at)) {
      ++at;
      continue;
    }
    size_t used = 0;
    out.push_back(std::stod(text.substr(at), &used));
    at += used;
  }
  return out;
}

}  // namespace vtim::testing
