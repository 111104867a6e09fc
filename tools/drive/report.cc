#include "report.h"

#include <cmath>
#include <memory>

namespace vtim::drive {
namespace {

const char* const kWheelColumns[] = {"sinkage", "slip", "fx", "fy", "fz", "energy", "power", "x",
                                     "y", "z", "travel", "omega", "torque", "slip_ratio", "contacts"};

}  // namespace

std::vector<std::string> CsvColumns(size_t wheels) {
  std::vector<std::string> c{"t", "x", "y", "z", "roll", "pitch", "yaw", "speed"};
  for (size_t k = 1; k <= wheels; ++k) {
    for (const char* name : kWheelColumns) c.push_back("w" + std::to_string(k) + "_" + name);
  }
  return c;
}

StatusOr<std::unique_ptr<CsvLog>> CsvLog::Open(const std::string& file, size_t wheels) {
  std::FILE* f = std::fopen(file.c_str(), "w");
  if (!f) return Status::InvalidArgument("--csv " + file + ": cannot open the file for writing");
  const std::vector<std::string> columns = CsvColumns(wheels);
  for (size_t i = 0; i < columns.size(); ++i) std::fprintf(f, "%s%s", i ? "," : "", columns[i].c_str());
  std::fputc('\n', f);
  return std::unique_ptr<CsvLog>(new CsvLog(f, file));
}

CsvLog::~CsvLog() {
  if (file_) std::fclose(file_);
}

void CsvLog::Write(const StepRow& r) {
  std::fprintf(file_, "%.6f,%.5f,%.5f,%.5f,%.6f,%.6f,%.6f,%.5f", r.t, r.position.x, r.position.y, r.position.z,
               r.euler.x, r.euler.y, r.euler.z, r.speed);
  for (const WheelRow& w : r.wheels) {
    std::fprintf(file_, ",%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.5f,%.5f,%.5f,%.6g,%.6g,%.6g,%.6g,%u", w.sinkage, w.slip,
                 w.force.x, w.force.y, w.force.z, w.energy, w.power, w.center.x, w.center.y, w.center.z, w.travel,
                 w.omega, w.torque, w.slip_ratio, w.contacts);
  }
  std::fputc('\n', file_);
  ++rows_;
}

Status CsvLog::Close() {
  if (!file_) return Status::Ok();
  const bool failed = std::ferror(file_) != 0;
  const bool closed = std::fclose(file_) == 0;
  file_ = nullptr;
  if (failed || !closed) return Status::IOError("--csv " + name_ + ": writing the log failed");
  return Status::Ok();
}

std::string Joules(double j) {
  char b[64];
  const double a = std::fabs(j);
  if (a >= 1e6) std::snprintf(b, sizeof(b), "%.3f MJ", j / 1e6);
  else if (a >= 1e3) std::snprintf(b, sizeof(b), "%.3f kJ", j / 1e3);
  else std::snprintf(b, sizeof(b), "%.2f J", j);
  return b;
}

}  // namespace vtim::drive
