// Reading ASAM OpenCRG road files (OpenCRG 1.x, docs/TOOLS.md, "crg"):
// the text header ($CT, $ROAD_CRG, $KD_Definition, ...) and the road data in the
// four formats the standard names: LRFI and LDFI (text, 10- or 20-character
// numbers, each cross section starting a new line) and KRBI and KDBI (binary
// big-endian float32 or float64, 80-byte records filled one after the other, the
// last one padded with NaN). Every error names the file and the line (header, text
// data) or the byte offset and cross section (binary data).
//
// Plain functions on values; not synchronised.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "vtim/base/status.h"

namespace vtim::tools {

// The $ROAD_CRG parameters vtim uses (metres, radians, m/m). Absent keys keep the
// OpenCRG defaults written here; the optional ones are only checked against.
struct CrgHeader {
  std::optional<double> start_u, end_u, u_increment;  // REFERENCE_LINE_START_U, _END_U, _INCREMENT
  double start_x = 0, start_y = 0;                    // REFERENCE_LINE_START_X, _Y
  double start_phi = 0;                               // REFERENCE_LINE_START_PHI, heading, rad
  double start_z = 0;                                 // REFERENCE_LINE_START_Z
  double start_slope = 0;                             // REFERENCE_LINE_START_S, used without a slope channel
  double start_banking = 0;                           // REFERENCE_LINE_START_B, used without a banking channel
  std::optional<double> end_x, end_y, end_phi, end_z; // compared with the integrated reference line
  std::optional<double> v_right, v_left, v_increment; // LONG_SECTION_V_RIGHT, _LEFT, _INCREMENT
};

// A road as read from the file. Cross section r lies at u = u_start + r * u_increment;
// long section c at v = v[c] (positive to the left of the reference line).
struct CrgRoad {
  std::string path;
  std::string format;          // "LRFI", "LDFI", "KRBI" or "KDBI"
  CrgHeader header;
  double u_start = 0;          // m
  double u_increment = 0;      // m, > 0
  int rows = 0;                // cross sections, >= 2
  std::vector<double> v;       // m, strictly increasing, >= 2 values
  std::vector<double> z;       // m, rows * v.size(), row-major; edge NaNs filled (below)
  // Reference-line channels, one value per cross section, empty when the file has
  // none. phi[r] (r >= 1) is the heading from cross section r - 1 to r; phi[0] is
  // the header's start heading (the file's first value is unused, as OpenCRG says).
  std::vector<double> phi, slope, banking, x, y;

  size_t nan_filled = 0;       // NaNs at the edges of cross sections, filled from
                               // the nearest valid value of their cross section
  size_t restored_carriage_returns = 0;  // see CrgReadOptions
  size_t ambiguous_restorations = 0;     // of those, chosen by smoothness
  std::vector<std::string> notes;        // what was read but not used, one line each

  double Z(int row, int col) const { return z[size_t(row) * v.size() + col]; }
  double u_end() const { return u_start + (rows - 1) * u_increment; }
};

struct CrgReadOptions {
  // Binary data that a text-mode copy has damaged (every CR LF byte pair turned into
  // LF, so the data is short and misaligned) is refused unless this is set. When it
  // is, the lost CR bytes are put back (crg_line_ends.h); the file's data must then
  // fill its records exactly. Costs one pass over the data per restored byte.
  bool restore_carriage_returns = false;
};

// Reads and checks `path`. NaNs may only stand at the edges of a cross section
// (OpenCRG's rule); they are filled from the nearest valid value of their cross
// section (OpenCRG's default NaN handling) and counted in nan_filled.
StatusOr<CrgRoad> ReadCrgFile(const std::string& path, const CrgReadOptions& options = {});
// The same from the file's bytes; `path` only names the file in errors.
StatusOr<CrgRoad> ParseCrg(const std::string& path, const std::string& file, const CrgReadOptions& options = {});

// Lines for the import report: format, sizes, v range, NaNs, notes.
std::string DescribeCrgRoad(const CrgRoad& road);

}  // namespace vtim::tools
