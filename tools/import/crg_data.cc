#include "crg_data.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "crg_line_ends.h"

namespace vtim::tools {

std::string CrgTrim(const std::string& s) {
  const size_t a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  const size_t b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

std::string CrgUpper(std::string s) {
  for (char& c : s) c = char(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

bool CrgParseNumber(const std::string& text, double* out) {
  std::string t = CrgTrim(text);
  for (char& c : t) {
    if (c == 'D' || c == 'd') c = 'e';
  }
  if (t.empty()) return false;
  char* end = nullptr;
  const double v = std::strtod(t.c_str(), &end);
  if (*end != '\0' || !std::isfinite(v)) return false;
  *out = v;
  return true;
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr size_t kRecordBytes = 80;  // OpenCRG data record

std::string At(const std::string& path, int line) { return path + ":" + std::to_string(line); }

// The v position of every long section, sorted; col[k] is the channel of v[k].
Status LongSections(const CrgRoad& road, const CrgParsedHeader& h, std::vector<double>* v, std::vector<int>* col) {
  std::vector<std::pair<double, int>> sections;
  const CrgChannel* first = nullptr;
  int count = 0;
  for (const CrgChannel& c : h.channels) count += c.kind == CrgChannel::Kind::kLongSection;
  for (size_t k = 0; k < h.channels.size(); ++k) {
    const CrgChannel& c = h.channels[k];
    if (c.kind != CrgChannel::Kind::kLongSection) continue;
    if (!first) first = &c;
    if (c.v_explicit != first->v_explicit) {
      return Status::InvalidArgument(At(road.path, c.line) + ": long sections mix 'at v = X' and numbers (line " +
                                     std::to_string(first->line) + ")");
    }
    double pos = c.v;
    if (!c.v_explicit) {
      const CrgHeader& r = h.road;
      if (!r.v_right || !r.v_left) {
        return Status::InvalidArgument(At(road.path, c.line) +
                                       ": numbered long sections need LONG_SECTION_V_RIGHT and _LEFT in $ROAD_CRG");
      }
      const double inc = r.v_increment ? *r.v_increment : (*r.v_left - *r.v_right) / std::max(1, count - 1);
      const double n = (*r.v_left - *r.v_right) / inc + 1;
      if (!(inc > 0) || std::fabs(n - count) > 1e-6) {
        const int line = h.key_lines.count("LONG_SECTION_V_INCREMENT") ? h.key_lines.at("LONG_SECTION_V_INCREMENT")
                                                                       : h.key_lines.at("LONG_SECTION_V_LEFT");
        return Status::InvalidArgument(At(road.path, line) + ": the v range " + std::to_string(*r.v_right) + " to " +
                                       std::to_string(*r.v_left) + " m needs " + std::to_string(n) +
                                       " long sections, $KD_Definition defines " + std::to_string(count));
      }
      if (c.number > count) {
        return Status::InvalidArgument(At(road.path, c.line) + ": long section " + std::to_string(c.number) +
                                       " of " + std::to_string(count));
      }
      pos = *r.v_right + (c.number - 1) * inc;
    }
    sections.emplace_back(pos, int(k));
  }
  if (sections.size() < 2) {
    return Status::InvalidArgument(road.path + ": $KD_Definition defines " + std::to_string(sections.size()) +
                                   " long sections; a road needs at least 2");
  }
  std::sort(sections.begin(), sections.end());
  for (size_t k = 1; k < sections.size(); ++k) {
    if (sections[k].first - sections[k - 1].first < 1e-6) {
      return Status::InvalidArgument(At(road.path, h.channels[sections[k].second].line) +
                                     ": two long sections at v = " + std::to_string(sections[k].first) + " m");
    }
  }
  for (const auto& [pos, k] : sections) {
    v->push_back(pos);
    col->push_back(k);
  }
  return Status::Ok();
}

// Text data (LRFI, LDFI): every cross section starts a new line; a line holds at
// most 8 (10-character) or 4 (20-character) numbers; a field holding '*' is NaN.
Status DecodeText(const std::string& file, const CrgParsedHeader& h, const CrgRoad& road, size_t channels,
                  int expected_rows, std::vector<double>* values, std::vector<int>* row_lines) {
  const size_t width = road.format[1] == 'R' ? 10 : 20, per_line = kRecordBytes / width;
  size_t pos = h.data_offset;
  int line_no = h.separator_line;
  auto next_line = [&](std::string* line) {
    while (pos < file.size()) {
      size_t end = file.find('\n', pos);
      if (end == std::string::npos) end = file.size();
      *line = file.substr(pos, end - pos);
      pos = std::min(file.size(), end + 1);
      ++line_no;
      if (!line->empty() && line->back() == '\r') line->pop_back();
      if (!CrgTrim(*line).empty()) return true;
    }
    return false;
  };
  std::string line;
  for (int row = 0; expected_rows < 0 || row < expected_rows; ++row) {
    for (size_t done = 0; done < channels;) {
      if (!next_line(&line)) {
        if (done == 0 && expected_rows < 0) return Status::Ok();
        std::string m = At(road.path, line_no) + ": the data ends ";
        if (done > 0) m += "inside cross section " + std::to_string(row) + " (" + std::to_string(done) + " of " +
                           std::to_string(channels) + " values)";
        else m += "after " + std::to_string(row) + " of " + std::to_string(expected_rows) + " cross sections";
        if (expected_rows >= 0) m += " (REFERENCE_LINE_END_U needs " + std::to_string(expected_rows) + ")";
        return Status::InvalidArgument(m);
      }
      if (done == 0) row_lines->push_back(line_no);
      const size_t count = std::min(per_line, channels - done);
      if (line.size() < count * width) {
        return Status::InvalidArgument(At(road.path, line_no) + ": cross section " + std::to_string(row) +
                                       ": the line holds " + std::to_string(line.size()) + " characters, " +
                                       std::to_string(count) + " values of " + std::to_string(width) + " need " +
                                       std::to_string(count * width));
      }
      if (!CrgTrim(line.substr(count * width)).empty()) {
        return Status::InvalidArgument(At(road.path, line_no) + ": more than the " + std::to_string(count) +
                                       " values the channels leave for this line");
      }
      for (size_t k = 0; k < count; ++k) {
        const std::string field = line.substr(k * width, width);
        double v = kNaN;
        if (field.find('*') == std::string::npos && !CrgParseNumber(field, &v)) {
          return Status::InvalidArgument(At(road.path, line_no) + ": value " + std::to_string(k + 1) + " ('" +
                                         field + "') is not a number");
        }
        values->push_back(v);
      }
      done += count;
    }
  }
  if (next_line(&line)) {
    return Status::InvalidArgument(At(road.path, line_no) + ": more cross sections than REFERENCE_LINE_END_U allows (" +
                                   std::to_string(expected_rows) + ")");
  }
  return Status::Ok();
}

// Binary data (KRBI, KDBI): big-endian numbers filling 80-byte records, the last
// record padded with NaN.
Status DecodeBinary(const std::string& file, const CrgParsedHeader& h, const CrgReadOptions& options, CrgRoad* road,
                    size_t channels, int rows, std::vector<double>* values) {
  const size_t size = road->format[1] == 'R' ? 4 : 8;
  const size_t count = size_t(rows) * channels;
  const size_t expected = (count * size + kRecordBytes - 1) / kRecordBytes * kRecordBytes;
  std::string data = file.substr(h.data_offset);
  const std::string after = "the data after line " + std::to_string(h.separator_line);
  if (data.size() < expected) {
    const size_t lf = size_t(std::count(data.begin(), data.end(), '\n'));
    const bool crlf = data.find("\r\n") != std::string::npos;
    if (!options.restore_carriage_returns) {
      std::string m = road->path + ": " + after + " has " + std::to_string(data.size()) + " bytes; " +
                      std::to_string(rows) + " cross sections of " + std::to_string(channels) + " " +
                      road->format + " values fill " + std::to_string(expected) + " (" +
                      std::to_string(expected / kRecordBytes) + " records of 80 bytes)";
      if (lf > 0 && !crlf) {
        m += "; it holds " + std::to_string(lf) + " LF bytes and no CR LF pair, as a text-mode copy leaves binary "
             "data: fetch the file again in binary mode, or pass --repair crlf to put the CR bytes back";
      }
      return Status::InvalidArgument(m);
    }
    LineEndRepair repair;
    StatusOr<std::string> fixed = RestoreCarriageReturns(data, expected, int(size), channels, &repair);
    if (!fixed.ok()) return fixed.status().WithContext(road->path + ": " + after);
    data = std::move(fixed).value();
    road->restored_carriage_returns = repair.restored;
    road->ambiguous_restorations = repair.ambiguous;
  }
  if (data.size() > expected) {
    const std::string tail = data.substr(expected);
    road->notes.push_back(std::to_string(tail.size()) + " bytes after the last data record ignored" +
                          (tail.find_first_not_of("\r\n") == std::string::npos ? " (line ends)" : ""));
  }
  size_t padding_numbers = 0;
  for (size_t k = 0; k < expected / size; ++k) {
    const double v = DecodeBigEndian(data.data() + k * size, int(size));
    if (k < count) values->push_back(v);
    else padding_numbers += !std::isnan(v);
  }
  if (padding_numbers) {
    road->notes.push_back(std::to_string(padding_numbers) + " numbers (not NaN) in the padding of the last record");
  }
  return Status::Ok();
}

// Fills a cross section's edge NaNs from its nearest valid value; refuses NaNs
// between valid values and cross sections without any.
Status FillEdgeNaNs(CrgRoad* road, const std::string& where_row, int row) {
  const size_t nv = road->v.size();
  double* z = road->z.data() + size_t(row) * nv;
  size_t a = 0;
  while (a < nv && std::isnan(z[a])) ++a;
  if (a == nv) return Status::InvalidArgument(where_row + ": every value is NaN (OpenCRG needs one valid value)");
  size_t b = nv - 1;
  while (std::isnan(z[b])) --b;
  for (size_t k = 0; k < nv; ++k) {
    if (std::isinf(z[k])) {  // binary data only: the text reader refuses it on its line
      return Status::InvalidArgument(where_row + ": an infinite height at v = " + std::to_string(road->v[k]) + " m");
    }
  }
  for (size_t k = a; k <= b; ++k) {
    if (std::isnan(z[k])) {
      return Status::InvalidArgument(where_row + ": NaN at v = " + std::to_string(road->v[k]) +
                                     " m between valid values (OpenCRG allows NaN only at the edges)");
    }
  }
  for (size_t k = 0; k < a; ++k) z[k] = z[a];
  for (size_t k = b + 1; k < nv; ++k) z[k] = z[b];
  road->nan_filled += a + (nv - 1 - b);
  return Status::Ok();
}

}  // namespace

Status ReadCrgData(const std::string& file, const CrgParsedHeader& h, const CrgReadOptions& options, CrgRoad* road) {
  std::vector<int> col;
  VTIM_RETURN_IF_ERROR(LongSections(*road, h, &road->v, &col));
  const CrgHeader& r = h.road;
  road->u_start = r.start_u ? *r.start_u : h.u_line_start.value_or(0.0);
  road->u_increment = r.u_increment ? *r.u_increment : h.u_line_increment.value_or(0.01);
  if (!r.u_increment && !h.u_line_increment) road->notes.push_back("no REFERENCE_LINE_INCREMENT: OpenCRG's 0.01 m");
  if (!(road->u_increment > 0)) {
    return Status::InvalidArgument(road->path + ": REFERENCE_LINE_INCREMENT must be > 0 m");
  }
  int expected_rows = -1;
  if (r.end_u) {
    const double n = (*r.end_u - road->u_start) / road->u_increment;
    if (!(n >= 1) || std::fabs(n - std::round(n)) > 1e-3 || n > 1e8) {
      return Status::InvalidArgument(At(road->path, h.key_lines.at("REFERENCE_LINE_END_U")) +
                                     ": REFERENCE_LINE_END_U is not a whole number (>= 1) of increments from the start");
    }
    expected_rows = int(std::round(n)) + 1;
  }
  const size_t channels = h.channels.size();
  std::vector<double> values;
  std::vector<int> row_lines;
  if (road->format[2] == 'F') {
    VTIM_RETURN_IF_ERROR(DecodeText(file, h, *road, channels, expected_rows, &values, &row_lines));
  } else {
    if (expected_rows < 0) {
      return Status::InvalidArgument(road->path + ": binary data needs REFERENCE_LINE_END_U to know its size");
    }
    VTIM_RETURN_IF_ERROR(DecodeBinary(file, h, options, road, channels, expected_rows, &values));
  }
  road->rows = int(values.size() / channels);
  if (road->rows < 2) {
    return Status::InvalidArgument(road->path + ": " + std::to_string(road->rows) +
                                   " cross sections; a road needs at least 2");
  }
  auto where = [&](int row) {
    if (!row_lines.empty()) return At(road->path, row_lines[size_t(row)]) + ": cross section " + std::to_string(row);
    return road->path + ": cross section " + std::to_string(row) + " (u = " +
           std::to_string(road->u_start + row * road->u_increment) + " m)";
  };
  const size_t nv = road->v.size();
  road->z.resize(size_t(road->rows) * nv);
  for (int row = 0; row < road->rows; ++row) {
    for (size_t k = 0; k < nv; ++k) road->z[size_t(row) * nv + k] = values[size_t(row) * channels + size_t(col[k])];
    VTIM_RETURN_IF_ERROR(FillEdgeNaNs(road, where(row), row));
  }
  // The reference-line channels; a NaN there is an error, except the unused first
  // heading and first slope.
  for (size_t k = 0; k < channels; ++k) {
    const CrgChannel& c = h.channels[k];
    using K = CrgChannel::Kind;
    std::vector<double>* out = c.kind == K::kPhi ? &road->phi : c.kind == K::kSlope ? &road->slope
                               : c.kind == K::kBanking ? &road->banking : c.kind == K::kX ? &road->x
                               : c.kind == K::kY ? &road->y : nullptr;
    if (c.kind == K::kOther || c.kind == K::kU) {
      road->notes.push_back("channel '" + c.name + "' (line " + std::to_string(c.line) + ") ignored");
    }
    if (!out) continue;
    for (int row = 0; row < road->rows; ++row) {
      double v = values[size_t(row) * channels + k];
      if (row == 0 && c.kind == K::kPhi) v = r.start_phi;
      if (row == 0 && c.kind == K::kSlope) v = 0;
      if (!std::isfinite(v)) {
        return Status::InvalidArgument(where(row) + ": channel '" + c.name + "' is " + (std::isnan(v) ? "NaN" : "infinite"));
      }
      out->push_back(v);
    }
  }
  if (road->x.empty() != road->y.empty()) {
    return Status::InvalidArgument(road->path + ": the reference line needs both x and y channels, or neither");
  }
  if (!road->x.empty()) {  // explicit points: u is the distance along them
    double total = 0, lo = 1e300, hi = 0;
    for (int row = 1; row < road->rows; ++row) {
      const double d = std::hypot(road->x[row] - road->x[row - 1], road->y[row] - road->y[row - 1]);
      total += d;
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
    if (!(lo > 1e-6) || (hi - lo) / lo > 3e-2) {
      return Status::InvalidArgument(road->path + ": the reference line's x, y points are not evenly spaced (" +
                                     std::to_string(lo) + " to " + std::to_string(hi) + " m apart)");
    }
    road->u_increment = total / (road->rows - 1);
  }
  return Status::Ok();
}

}  // namespace vtim::tools
