// The two halves of reading an OpenCRG file (opencrg.h): the header, parsed into
// CrgParsedHeader, and the road data after the '$$$$' line, decoded into a CrgRoad.
// Internal to the importer; plain functions, not synchronised.
#pragma once

#include <map>
#include <optional>
#include <string>
#include <vector>

#include "opencrg.h"

namespace vtim::tools {

// One "D:" channel of $KD_Definition, in file order (= column order of the data).
struct CrgChannel {
  enum class Kind { kLongSection, kPhi, kSlope, kBanking, kX, kY, kU, kOther };
  Kind kind = Kind::kOther;
  std::string name;
  int line = 0;            // header line of the definition
  bool v_explicit = false; // "long section at v = X,m"
  double v = 0;            // X, m
  int number = 0;          // "long section N,m" (v from the $ROAD_CRG v range)
};

struct CrgParsedHeader {
  CrgHeader road;
  std::map<std::string, int> key_lines;  // $ROAD_CRG key (upper case) -> line
  std::string format = "KRBI";           // OpenCRG's default when "#:" is absent
  int format_line = 0;
  std::vector<CrgChannel> channels;
  std::optional<double> u_line_start, u_line_increment;  // from "U:name,unit,start,increment"
  int separator_line = 0;                // the '$$$$' line
  size_t data_offset = 0;                // first byte after it
  std::vector<std::string> notes;        // ignored sections and keys
};

// Parses the header of `file` (the whole file's bytes). Errors name path:line.
Status ParseCrgHeader(const std::string& path, const std::string& file, CrgParsedHeader* header);

// Decodes the data after the header into road->z and the reference-line channels,
// checks them and fills edge NaNs. REQUIRES: road->path, format, header set.
Status ReadCrgData(const std::string& file, const CrgParsedHeader& header, const CrgReadOptions& options,
                   CrgRoad* road);

// Text helpers shared by both halves.
std::string CrgTrim(const std::string& s);
std::string CrgUpper(std::string s);
// A whole string as a number; Fortran's D exponent ("1.0D+02") is accepted.
bool CrgParseNumber(const std::string& text, double* out);

}  // namespace vtim::tools
