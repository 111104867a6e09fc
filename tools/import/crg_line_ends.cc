#include "crg_line_ends.h"

#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

namespace vtim::tools {
namespace {

constexpr size_t kLookBack = 16;    // numbers before the first implausible one searched for the lost CR
constexpr size_t kLookAhead = 256;  // numbers read ahead to compare candidates
constexpr size_t kCompared = 4;     // numbers after the damage compared with the previous cross section

// The bytes of `data` with a CR inserted at `at` (npos: none).
class ShiftedBytes {
 public:
  ShiftedBytes(const std::string& data, size_t at) : data_(data), at_(at) {}
  size_t size() const { return data_.size() + (at_ == std::string::npos ? 0 : 1); }
  char operator[](size_t i) const {
    if (at_ == std::string::npos || i < at_) return data_[i];
    return i == at_ ? '\r' : data_[i - 1];
  }
  // Number k, or NaN past the end.
  double Number(size_t k, int bytes) const {
    if ((k + 1) * size_t(bytes) > size()) return std::numeric_limits<double>::quiet_NaN();
    char b[8];
    for (int i = 0; i < bytes; ++i) b[i] = (*this)[k * size_t(bytes) + size_t(i)];
    return DecodeBigEndian(b, bytes);
  }

 private:
  const std::string& data_;
  size_t at_;
};

}  // namespace

double DecodeBigEndian(const char* p, int value_bytes) {
  uint64_t bits = 0;
  for (int i = 0; i < value_bytes; ++i) bits = (bits << 8) | uint8_t(p[i]);
  if (value_bytes == 4) {
    const uint32_t b32 = uint32_t(bits);
    float f;
    std::memcpy(&f, &b32, 4);
    return f;
  }
  double d;
  std::memcpy(&d, &bits, 8);
  return d;
}

bool PlausibleRoadNumber(double v) {
  if (std::isnan(v)) return true;
  const double a = std::fabs(v);
  return a == 0 || (a >= 1e-6 && a <= 1e4);
}

StatusOr<std::string> RestoreCarriageReturns(const std::string& data, size_t expected_bytes, int value_bytes,
                                             size_t channels, LineEndRepair* repair) {
  const size_t size = size_t(value_bytes), count = expected_bytes / size;
  std::string buf = data;
  size_t first_candidate = 0;  // a CR goes after the previous restored one
  for (size_t k = 0; k < count;) {
    if ((k + 1) * size > buf.size()) {
      return Status::InvalidArgument("the data ends after " + std::to_string(k) + " of " + std::to_string(count) +
                                     " numbers even with " + std::to_string(repair->restored) +
                                     " CR bytes restored; the file is truncated, not only converted");
    }
    const ShiftedBytes as_is(buf, std::string::npos);
    const double x = as_is.Number(k, value_bytes);
    if (PlausibleRoadNumber(x)) {
      ++k;
      continue;
    }
    // Every candidate shifts the bytes after it alike, so candidates differ only
    // in the numbers between them: the one that reads plausibly furthest wins, and
    // among equals the smoothest.
    size_t best = std::string::npos, best_reach = 0, tied = 0;
    double best_roughness = std::numeric_limits<double>::infinity();
    const size_t lo = std::max(first_candidate, k > kLookBack ? (k - kLookBack) * size : 0);
    const size_t limit = std::min(count, k + kLookAhead);
    for (size_t q = lo; q < (k + 1) * size && q < buf.size(); ++q) {
      if (buf[q] != '\n' || (q > 0 && buf[q - 1] == '\r')) continue;
      const ShiftedBytes trial(buf, q);
      size_t reach = q / size;
      double roughness = 0;
      for (; reach < limit && (reach + 1) * size <= trial.size(); ++reach) {
        const double y = trial.Number(reach, value_bytes);
        if (!PlausibleRoadNumber(y)) break;
        if (reach <= k + kCompared) {
          const double before = reach >= channels ? trial.Number(reach - channels, value_bytes)
                                                  : (reach > 0 ? trial.Number(reach - 1, value_bytes) : y);
          if (!std::isnan(y) && !std::isnan(before)) roughness += std::fabs(y - before);
        }
      }
      if (reach <= k) continue;  // number k still reads wrong
      if (reach > best_reach || (reach == best_reach && roughness < best_roughness)) {
        tied = reach > best_reach ? 1 : tied + 1;
        best_reach = reach;
        best_roughness = roughness;
        best = q;
      } else if (reach == best_reach) {
        ++tied;
      }
    }
    if (best == std::string::npos) {
      return Status::InvalidArgument(
          "number " + std::to_string(k) + " (cross section " + std::to_string(k / channels) + ", channel " +
          std::to_string(k % channels + 1) + ", data byte " + std::to_string(k * size) + ") reads " +
          std::to_string(x) + ", which no road holds, and no LF byte before it restores the alignment: the data is "
          "damaged in another way than a text-mode copy");
    }
    buf.insert(best, 1, '\r');
    ++repair->restored;
    repair->ambiguous += tied > 1;
    first_candidate = best + 2;
    k = best / size;
  }
  const std::string tail = buf.substr(expected_bytes);
  if (tail.find_first_not_of("\r\n") != std::string::npos) {
    return Status::InvalidArgument("after restoring " + std::to_string(repair->restored) + " CR bytes, " +
                                   std::to_string(tail.size()) + " bytes remain beyond the last record");
  }
  buf.resize(expected_bytes);
  return buf;
}

}  // namespace vtim::tools
