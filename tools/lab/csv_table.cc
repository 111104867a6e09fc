#include "csv_table.h"

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "vtim/cli/input_file.h"

namespace vtim::lab {
namespace {

std::vector<std::string> Split(const std::string& line) {
  std::vector<std::string> out;
  std::string cell;
  std::stringstream in(line);
  while (std::getline(in, cell, ',')) {
    const size_t a = cell.find_first_not_of(" \t\r"), b = cell.find_last_not_of(" \t\r");
    out.push_back(a == std::string::npos ? "" : cell.substr(a, b - a + 1));
  }
  if (!line.empty() && line.back() == ',') out.push_back("");
  return out;
}

}  // namespace

int CsvTable::Column(const std::string& name) const {
  for (size_t i = 0; i < columns.size(); ++i) {
    if (columns[i] == name) return int(i);
  }
  return -1;
}

StatusOr<CsvTable> ReadCsv(const std::string& path, const std::vector<std::string>& required) {
  std::ifstream in(path);
  if (!in) {
    const std::string why = cli::WhyCannotRead(path);
    return Status::NotFound(why.empty() ? path + ": cannot be opened" : why);
  }
  CsvTable t;
  t.path = path;
  std::string line;
  int number = 0;
  while (std::getline(in, line)) {
    ++number;
    if (line.find_first_not_of(" \t\r") == std::string::npos || line[0] == '#') continue;
    std::vector<std::string> cells = Split(line);
    if (t.columns.empty()) {
      t.columns = cells;
      for (const std::string& r : required) {
        if (t.Column(r) < 0) {
          std::string have;
          for (const std::string& c : t.columns) have += (have.empty() ? "" : ",") + c;
          return Status::InvalidArgument(path + ":" + std::to_string(number) + ": the header has no column '" + r +
                                         "' (it has " + have + ")");
        }
      }
      continue;
    }
    if (cells.size() != t.columns.size()) {
      return Status::InvalidArgument(path + ":" + std::to_string(number) + ": " + std::to_string(cells.size()) +
                                     " values, the header has " + std::to_string(t.columns.size()) + " columns");
    }
    std::vector<double> row;
    for (size_t c = 0; c < cells.size(); ++c) {
      char* end = nullptr;
      const double v = std::strtod(cells[c].c_str(), &end);
      if (cells[c].empty() || *end != '\0' || !std::isfinite(v)) {
        return Status::InvalidArgument(path + ":" + std::to_string(number) + ": column " + std::to_string(c + 1) + " (" +
                                       t.columns[c] + "): '" + cells[c] + "' is not a finite number");
      }
      row.push_back(v);
    }
    t.rows.push_back(std::move(row));
    t.lines.push_back(number);
  }
  if (t.columns.empty()) return Status::InvalidArgument(path + ": empty file (a header row is required)");
  return t;
}

}  // namespace vtim::lab
