// Undoing a text-mode copy of binary OpenCRG data. A transfer that converts line
// ends (git's autocrlf, FTP's ASCII mode, a DOS-to-Unix filter) turns every CR LF
// byte pair of the binary data into LF: the data comes out short by one byte per
// pair, and every number after the first lost byte is misaligned. The shared copy
// of the OpenCRG distribution's belgian_block.crg is such a file (docs/TOOLS.md).
//
// The repair scans the numbers in order. Misaligned bytes of IEEE numbers are
// rarely plausible road data (PlausibleRoadNumber), so the first implausible number
// marks the damage: the lost CR stood before one of the LF bytes of the 16 numbers
// up to it. Each such LF is tried. All of them shift the bytes after them alike, so
// they differ only in the numbers between them: the one that keeps the numbers
// plausible furthest (looking up to 256 numbers on) is taken, and among equals the
// one whose numbers differ least from the previous cross section (the road is
// smooth at the scale of its grid). The result must then fill the records exactly,
// with nothing but line ends left over; anything else is refused.
//
// Plain functions; not synchronised.
#pragma once

#include <string>

#include "vtim/base/status.h"

namespace vtim::tools {

struct LineEndRepair {
  size_t restored = 0;   // CR bytes put back
  size_t ambiguous = 0;  // of those, where more than one LF made the data plausible
};

// Returns `data` with the lost CR bytes restored: exactly `expected_bytes` long
// (line-end bytes beyond them, such as a final LF, are dropped). `value_bytes` is
// 4 (float32) or 8 (float64); `channels` numbers make one cross section.
// REQUIRES: data.size() < expected_bytes.
StatusOr<std::string> RestoreCarriageReturns(const std::string& data, size_t expected_bytes, int value_bytes,
                                             size_t channels, LineEndRepair* repair);

// The big-endian IEEE float32 (value_bytes 4) or float64 (8) at p, as a double.
double DecodeBigEndian(const char* p, int value_bytes);

// A number road data can hold: NaN, 0, or a magnitude from 1e-6 to 1e4 (m, rad or
// m/m). Misaligned bytes of float32 numbers land outside this about 6 times in 7,
// of float64 numbers almost always.
bool PlausibleRoadNumber(double v);

}  // namespace vtim::tools
