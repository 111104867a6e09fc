// CSV tables for vtim-lab: a header row of column names, then rows of numbers.
// The whole file is read and checked before anything is computed, so a bad file
// produces an error (file, line and column) and no partial output.
#pragma once

#include <string>
#include <vector>

#include "vtim/base/status.h"

namespace vtim::lab {

struct CsvTable {
  std::string path;
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;
  std::vector<int> lines;  // the file line of each row

  // Index of a column, or -1.
  int Column(const std::string& name) const;
};

// Reads `path`, requiring the named columns (others are allowed and ignored);
// values must be finite numbers. Errors read "P.csv:7: column 3 (depth): 'abc' is
// not a number".
StatusOr<CsvTable> ReadCsv(const std::string& path, const std::vector<std::string>& required);

}  // namespace vtim::lab
