#include "crg_reference_line.h"

#include <cmath>
#include <sstream>

namespace vtim::tools {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kEndTolerance = 1e-3;  // m (and rad): a larger gap to the header's end values is reported

// The left unit normal of the direction (dx, dy).
void LeftNormal(double dx, double dy, double* nx, double* ny) {
  const double len = std::hypot(dx, dy);
  *nx = -dy / len;
  *ny = dx / len;
}

}  // namespace

CrgReferenceLine BuildReferenceLine(const CrgRoad& road) {
  const size_t n = size_t(road.rows);
  const double du = road.u_increment;
  const CrgHeader& h = road.header;
  CrgReferenceLine line;
  if (!road.x.empty()) {
    line.x = road.x;
    line.y = road.y;
  } else {
    line.x.assign(n, h.start_x);
    line.y.assign(n, h.start_y);
    for (size_t r = 1; r < n; ++r) {
      const double phi = road.phi.empty() ? h.start_phi : road.phi[r];
      line.x[r] = line.x[r - 1] + du * std::cos(phi);
      line.y[r] = line.y[r - 1] + du * std::sin(phi);
    }
  }
  line.miter_x.resize(n);
  line.miter_y.resize(n);
  for (size_t r = 0; r < n; ++r) {
    const size_t a = r == 0 ? 0 : r - 1, b = r + 1 == n ? r : r + 1;
    double mx, my;
    LeftNormal(line.x[b] - line.x[a], line.y[b] - line.y[a], &mx, &my);
    // The mean cosine to the segments either side (equal where they are equally long).
    double cos_sum = 0;
    int segments = 0;
    for (size_t s = r == 0 ? 0 : r - 1; s <= r && s + 1 < n; ++s) {
      double sx, sy;
      LeftNormal(line.x[s + 1] - line.x[s], line.y[s + 1] - line.y[s], &sx, &sy);
      cos_sum += mx * sx + my * sy;
      ++segments;
    }
    const double c = segments ? cos_sum / segments : 1.0;
    line.miter_x[r] = mx / c;
    line.miter_y[r] = my / c;
  }
  line.z.assign(n, h.start_z);
  for (size_t r = 1; r < n; ++r) {
    const double slope = road.slope.empty() ? h.start_slope : road.slope[r];
    line.z[r] = line.z[r - 1] + slope * du;
  }
  line.banking = road.banking.empty() ? std::vector<double>(n, h.start_banking) : road.banking;
  return line;
}

double CrgNodeHeight(const CrgRoad& road, const CrgReferenceLine& line, int row, int col) {
  return road.Z(row, col) + line.z[size_t(row)] + line.banking[size_t(row)] * road.v[size_t(col)];
}

std::string DescribeReferenceLine(const CrgRoad& road, const CrgReferenceLine& line) {
  const size_t last = line.x.size() - 1;
  const double end_phi = std::atan2(line.y[last] - line.y[last - 1], line.x[last] - line.x[last - 1]);
  std::ostringstream m;
  m.precision(12);
  m << "reference line: start (" << line.x[0] << ", " << line.y[0] << "), end (" << line.x[last] << ", "
    << line.y[last] << ") heading " << end_phi << " rad, z " << line.z[0] << " to " << line.z[last] << " m\n";
  const CrgHeader& h = road.header;
  if (h.end_x && h.end_y) {
    const double gap = std::hypot(*h.end_x - line.x[last], *h.end_y - line.y[last]);
    m.precision(3);
    m << "  " << (gap > kEndTolerance ? "WARNING: " : "") << "the end is " << gap
      << " m from REFERENCE_LINE_END_X, _Y\n";
  }
  if (h.end_phi) {
    double d = std::remainder(*h.end_phi - end_phi, 2 * kPi);
    if (std::fabs(d) > kEndTolerance) m << "  WARNING: the end heading is " << d << " rad from REFERENCE_LINE_END_PHI\n";
  }
  if (h.end_z && std::fabs(*h.end_z - line.z[last]) > kEndTolerance) {
    m << "  WARNING: the end z is " << *h.end_z - line.z[last] << " m from REFERENCE_LINE_END_Z\n";
  }
  return m.str();
}

}  // namespace vtim::tools
