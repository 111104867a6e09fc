#include "opencrg.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include "crg_data.h"
#include "input_file.h"

namespace vtim::tools {
namespace {

std::string At(const std::string& path, int line) { return path + ":" + std::to_string(line); }

// The $ROAD_CRG keys vtim reads; the rest are noted as ignored.
bool SetRoadKey(const std::string& key, double v, CrgHeader* h) {
  std::optional<double>* opt = nullptr;
  double* plain = nullptr;
  if (key == "REFERENCE_LINE_START_U") opt = &h->start_u;
  else if (key == "REFERENCE_LINE_END_U") opt = &h->end_u;
  else if (key == "REFERENCE_LINE_INCREMENT") opt = &h->u_increment;
  else if (key == "REFERENCE_LINE_START_X") plain = &h->start_x;
  else if (key == "REFERENCE_LINE_START_Y") plain = &h->start_y;
  else if (key == "REFERENCE_LINE_START_PHI") plain = &h->start_phi;
  else if (key == "REFERENCE_LINE_START_Z") plain = &h->start_z;
  else if (key == "REFERENCE_LINE_START_S") plain = &h->start_slope;
  else if (key == "REFERENCE_LINE_START_B") plain = &h->start_banking;
  else if (key == "REFERENCE_LINE_END_X") opt = &h->end_x;
  else if (key == "REFERENCE_LINE_END_Y") opt = &h->end_y;
  else if (key == "REFERENCE_LINE_END_PHI") opt = &h->end_phi;
  else if (key == "REFERENCE_LINE_END_Z") opt = &h->end_z;
  else if (key == "LONG_SECTION_V_RIGHT") opt = &h->v_right;
  else if (key == "LONG_SECTION_V_LEFT") opt = &h->v_left;
  else if (key == "LONG_SECTION_V_INCREMENT") opt = &h->v_increment;
  if (opt) *opt = v;
  if (plain) *plain = v;
  return opt || plain;
}

// A channel definition of $KD_Definition: "D:name,unit".
Status ParseChannel(const std::string& path, int line, const std::string& text, CrgChannel* c) {
  const size_t comma = text.rfind(',');
  if (comma == std::string::npos) {
    return Status::InvalidArgument(At(path, line) + ": channel '" + text + "' has no unit (expected D:NAME,UNIT)");
  }
  c->line = line;
  c->name = CrgTrim(text.substr(0, comma));
  const std::string unit = CrgTrim(text.substr(comma + 1));
  const std::string name = CrgUpper(c->name);
  std::string want = "m";
  if (name.rfind("LONG SECTION", 0) == 0) {
    c->kind = CrgChannel::Kind::kLongSection;
    std::string rest = CrgTrim(c->name.substr(12));
    if (CrgUpper(rest).rfind("AT V", 0) == 0) {
      const size_t eq = rest.find('=');
      if (eq == std::string::npos || !CrgParseNumber(rest.substr(eq + 1), &c->v)) {
        return Status::InvalidArgument(At(path, line) + ": long section '" + c->name + "' has no position v = NUMBER");
      }
      c->v_explicit = true;
    } else {
      double n = 0;
      if (!CrgParseNumber(rest, &n) || n < 1 || n != std::floor(n)) {
        return Status::InvalidArgument(At(path, line) + ": long section '" + c->name +
                                       "' is neither 'at v = NUMBER' nor a number 1, 2, ...");
      }
      if (n > double(std::numeric_limits<int>::max())) {  // beyond int: its conversion would be undefined
        return Status::InvalidArgument(At(path, line) + ": long section '" + c->name + "' is numbered beyond " +
                                       std::to_string(std::numeric_limits<int>::max()));
      }
      c->number = int(n);
    }
  } else if (name.rfind("REFERENCE LINE ", 0) == 0) {
    using K = CrgChannel::Kind;
    const std::string what = CrgTrim(name.substr(15));
    const struct {
      const char* name;
      K kind;
      const char* unit;
    } kReferenceChannels[] = {{"PHI", K::kPhi, "rad"}, {"SLOPE", K::kSlope, "m/m"}, {"BANKING", K::kBanking, "m/m"},
                              {"X", K::kX, "m"},       {"Y", K::kY, "m"},         {"U", K::kU, "m"}};
    c->kind = K::kOther;
    for (const auto& rc : kReferenceChannels) {
      if (what == rc.name) {
        c->kind = rc.kind;
        want = rc.unit;
      }
    }
  } else {
    c->kind = CrgChannel::Kind::kOther;
  }
  if (c->kind != CrgChannel::Kind::kOther && unit != want) {
    return Status::InvalidArgument(At(path, line) + ": channel '" + c->name + "' has unit '" + unit + "', expected '" +
                                   want + "'");
  }
  return Status::Ok();
}

enum class Section { kNone, kComment, kRoad, kData, kIgnored };

}  // namespace

Status ParseCrgHeader(const std::string& path, const std::string& file, CrgParsedHeader* h) {
  Section section = Section::kNone;
  std::vector<std::string> seen, ignored_keys;
  size_t pos = 0;
  int line_no = 0;
  while (pos < file.size()) {
    size_t end = file.find('\n', pos);
    const size_t next = end == std::string::npos ? file.size() : end + 1;
    if (end == std::string::npos) end = file.size();
    std::string line = file.substr(pos, end - pos);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    pos = next;
    ++line_no;
    if (line.rfind("$$", 0) == 0) {  // the separator before the data
      h->separator_line = line_no;
      h->data_offset = pos;
      if (!ignored_keys.empty()) {
        std::string n = "ignored $ROAD_CRG keys:";
        for (const std::string& k : ignored_keys) n += " " + k;
        h->notes.push_back(n);
      }
      return Status::Ok();
    }
    if (!line.empty() && line[0] == '$') {
      std::string keyword;
      for (size_t k = 1; k < line.size() && (std::isalnum(static_cast<unsigned char>(line[k])) || line[k] == '_'); ++k) {
        keyword += char(std::toupper(static_cast<unsigned char>(line[k])));
      }
      if (keyword.empty()) {
        section = Section::kNone;  // "$" or "$!comment" ends a section
        continue;
      }
      if (std::find(seen.begin(), seen.end(), keyword) != seen.end()) {
        return Status::InvalidArgument(At(path, line_no) + ": a second $" + keyword + " section");
      }
      seen.push_back(keyword);
      if (keyword == "CT") section = Section::kComment;
      else if (keyword == "ROAD_CRG") section = Section::kRoad;
      else if (keyword == "KD_DEFINITION") section = Section::kData;
      else if (keyword == "ROAD_CRG_FILE") {
        return Status::Unimplemented(At(path, line_no) + ": $ROAD_CRG_FILE (references to other files) is not supported");
      } else {
        section = Section::kIgnored;
        h->notes.push_back("ignored section $" + keyword + " (line " + std::to_string(line_no) +
                           "): vtim imports the data as stored");
      }
      continue;
    }
    if (section == Section::kComment) continue;
    if (!line.empty() && line[0] == '*') continue;  // comment record
    const size_t bang = line.find('!');
    const std::string text = CrgTrim(bang == std::string::npos ? line : line.substr(0, bang));
    if (text.empty()) continue;
    switch (section) {
      case Section::kComment:
      case Section::kIgnored:
        break;
      case Section::kNone:
        return Status::InvalidArgument(At(path, line_no) + ": '" + text + "' is outside any $ section");
      case Section::kRoad: {
        const size_t eq = text.find('=');
        if (eq == std::string::npos) {
          return Status::InvalidArgument(At(path, line_no) + ": expected KEY = VALUE in $ROAD_CRG, found '" + text + "'");
        }
        const std::string key = CrgUpper(CrgTrim(text.substr(0, eq)));
        const std::string value = CrgTrim(text.substr(eq + 1));
        double v = 0;
        if (!CrgParseNumber(value, &v)) {
          return Status::InvalidArgument(At(path, line_no) + ": " + key + " = '" + value + "' is not a number");
        }
        if (SetRoadKey(key, v, &h->road)) {
          h->key_lines[key] = line_no;
        } else {
          std::string lower = key;
          for (char& c : lower) c = char(std::tolower(static_cast<unsigned char>(c)));
          ignored_keys.push_back(lower);
        }
        break;
      }
      case Section::kData: {
        const std::string tag = CrgUpper(text.substr(0, 2));
        const std::string rest = text.substr(std::min<size_t>(2, text.size()));
        if (tag == "#:") {
          h->format = CrgUpper(CrgTrim(rest)).substr(0, 4);
          h->format_line = line_no;
          if (h->format != "LRFI" && h->format != "LDFI" && h->format != "KRBI" && h->format != "KDBI") {
            return Status::InvalidArgument(At(path, line_no) + ": data format '" + CrgTrim(rest) +
                                           "' is not one of OpenCRG's LRFI, LDFI, KRBI, KDBI");
          }
        } else if (tag == "U:") {  // "U:name,unit,start,increment": a virtual u channel
          std::vector<std::string> parts;
          std::stringstream in(rest);
          for (std::string p; std::getline(in, p, ',');) parts.push_back(CrgTrim(p));
          double a = 0, b = 0;
          if (parts.size() >= 4 && CrgParseNumber(parts[2], &a) && CrgParseNumber(parts[3], &b)) {
            h->u_line_start = a;
            h->u_line_increment = b;
          }
        } else if (tag == "D:") {
          CrgChannel c;
          VTIM_RETURN_IF_ERROR(ParseChannel(path, line_no, rest, &c));
          // A reference-line channel (heading, slope, banking, x, y, u) holds one value
          // a cross section; a second one of the same kind would double them.
          if (c.kind != CrgChannel::Kind::kLongSection && c.kind != CrgChannel::Kind::kOther) {
            for (const CrgChannel& earlier : h->channels) {
              if (earlier.kind == c.kind) {
                return Status::InvalidArgument(At(path, line_no) + ": a second channel '" + c.name +
                                               "' (the first is on line " + std::to_string(earlier.line) + ")");
              }
            }
          }
          h->channels.push_back(c);
        } else {
          return Status::InvalidArgument(At(path, line_no) + ": expected #:, U: or D: in $KD_Definition, found '" +
                                         text + "'");
        }
        break;
      }
    }
  }
  return Status::InvalidArgument(path + ": no '$$$$' line ends the header (not an OpenCRG file, or truncated)");
}

StatusOr<CrgRoad> ReadCrgFile(const std::string& path, const CrgReadOptions& options) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    VTIM_RETURN_IF_ERROR(WhyCannotRead(path));
    return Status::IOError(path + ": cannot be opened");
  }
  const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return ParseCrg(path, file, options);
}

StatusOr<CrgRoad> ParseCrg(const std::string& path, const std::string& file, const CrgReadOptions& options) {
  if (file.empty()) return Status::InvalidArgument(path + ": the file is empty");
  CrgParsedHeader h;
  VTIM_RETURN_IF_ERROR(ParseCrgHeader(path, file, &h));
  CrgRoad road;
  road.path = path;
  road.header = h.road;
  road.format = h.format;
  road.notes = h.notes;
  VTIM_RETURN_IF_ERROR(ReadCrgData(file, h, options, &road));
  return road;
}

std::string DescribeCrgRoad(const CrgRoad& road) {
  std::ostringstream m;
  m.precision(10);
  const bool text = road.format[2] == 'F', single = road.format[1] == 'R';
  m << road.path << ": OpenCRG " << road.format << " (" << (text ? "text" : "binary") << ", "
    << (single ? "float32" : "float64") << "), " << road.rows << " cross sections, u " << road.u_start << " to "
    << road.u_end() << " m every " << road.u_increment << " m, " << road.v.size() << " long sections, v "
    << road.v.front() << " to " << road.v.back() << " m";
  std::vector<std::string> channels;
  if (!road.phi.empty()) channels.push_back("heading");
  if (!road.x.empty()) channels.push_back("x, y");
  if (!road.slope.empty()) channels.push_back("slope");
  if (!road.banking.empty()) channels.push_back("banking");
  if (!channels.empty()) {
    m << "; reference line";
    for (size_t k = 0; k < channels.size(); ++k) m << (k ? ", " : " ") << channels[k];
  }
  m << "\n";
  if (road.restored_carriage_returns) {
    m << "restored " << road.restored_carriage_returns
      << " CR bytes that a text-mode copy had removed from the binary data";
    if (road.ambiguous_restorations) m << " (" << road.ambiguous_restorations << " placed by smoothness)";
    m << "\n";
  }
  m << "filled " << road.nan_filled << " NaN values at the road's edges from the nearest valid value of their "
    << "cross section\n";
  for (const std::string& n : road.notes) m << n << "\n";
  return m.str();
}

}  // namespace vtim::tools
