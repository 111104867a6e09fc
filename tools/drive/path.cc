#include "path.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "geometry.h"
#include "vtim/cli/input_file.h"

namespace vtim::drive {
namespace {

constexpr double kArcSpacing = 0.25;  // m between the points of a circle's polyline

// One loop of radius r around `centre`, from angle a0, turning `direction` (+1:
// counter-clockwise, -1: clockwise).
void AddLoop(Point2 centre, double r, double a0, int direction, std::vector<Point2>* out) {
  const int n = std::max(72, int(std::ceil(2 * kPi * r / kArcSpacing)));
  for (int k = 1; k <= n; ++k) {
    const double a = a0 + direction * 2 * kPi * k / n;
    out->push_back({centre.x + r * std::cos(a), centre.y + r * std::sin(a)});
  }
}

StatusOr<double> ShapeNumber(const std::string& shape, const std::string& text, double lo, double hi,
                             const char* unit_name) {
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (text.empty() || *end != '\0' || !std::isfinite(v) || v < lo || v > hi) {
    std::ostringstream m;
    m << "--path " << shape << ": " << unit_name << " must be a number in [" << lo << ", " << hi << "] m";
    return Status::InvalidArgument(m.str());
  }
  return v;
}

}  // namespace

Path::Path(std::vector<Point2> points) : points_(std::move(points)) {
  s_.push_back(0);
  for (size_t i = 1; i < points_.size(); ++i) {
    s_.push_back(s_.back() + std::hypot(points_[i].x - points_[i - 1].x, points_[i].y - points_[i - 1].y));
  }
}

StatusOr<Path> Path::FromShape(const std::string& shape, Point2 start, double heading) {
  const size_t colon = shape.find(':');
  const std::string kind = shape.substr(0, colon), value = colon == std::string::npos ? "" : shape.substr(colon + 1);
  const double c = std::cos(heading), s = std::sin(heading);
  if (kind == "line") {
    StatusOr<double> length = ShapeNumber(shape, value, 0.1, 100000, "LENGTH");
    if (!length.ok()) return length.status();
    return Path({start, {start.x + *length * c, start.y + *length * s}});
  }
  if (kind == "circle" || kind == "eight") {
    StatusOr<double> r = ShapeNumber(shape, value, 1, 10000, "RADIUS");
    if (!r.ok()) return r.status();
    std::vector<Point2> points{start};
    // The left loop's centre is to the left of the start, the right loop's to its right.
    AddLoop({start.x - *r * s, start.y + *r * c}, *r, heading - kPi / 2, +1, &points);
    if (kind == "eight") AddLoop({start.x + *r * s, start.y - *r * c}, *r, heading + kPi / 2, -1, &points);
    points.back() = start;
    return Path(points);
  }
  return Status::InvalidArgument("--path '" + shape + "' is not line:LENGTH, circle:RADIUS or eight:RADIUS");
}

StatusOr<Path> Path::FromCsv(const std::string& file) {
  std::ifstream in(file);
  if (!in) {
    const std::string why = cli::WhyCannotRead(file);
    return Status::NotFound("--path-csv " + (why.empty() ? file + ": cannot be opened" : why));
  }
  std::vector<Point2> points;
  std::string line;
  int number = 0;
  bool first_row = true;  // the first line that is not a comment may be a header
  while (std::getline(in, line)) {
    ++number;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    const size_t text = line.find_first_not_of(" \t");
    if (text == std::string::npos || line[text] == '#') continue;
    std::replace(line.begin(), line.end(), ',', ' ');
    std::istringstream row(line);
    Point2 p;
    std::string rest;
    const bool header = first_row;
    first_row = false;
    if (!(row >> p.x >> p.y) || (row >> rest) || !std::isfinite(p.x) || !std::isfinite(p.y)) {
      if (header) continue;
      return Status::InvalidArgument("--path-csv " + file + ":" + std::to_string(number) +
                                     ": expected two numbers, x,y (m)");
    }
    if (!points.empty() && std::hypot(p.x - points.back().x, p.y - points.back().y) < 1e-6) continue;
    points.push_back(p);
  }
  if (points.size() < 2) return Status::InvalidArgument("--path-csv " + file + ": needs at least two distinct points");
  return Path(points);
}

bool Path::closed() const {
  return points_.size() > 2 && std::hypot(points_.back().x - points_.front().x, points_.back().y - points_.front().y) < 1.0;
}

size_t Path::Segment(double s) const {
  if (s <= 0) return 0;
  if (s >= s_.back()) return points_.size() - 2;
  const size_t i = size_t(std::upper_bound(s_.begin(), s_.end(), s) - s_.begin());
  return std::min(i - 1, points_.size() - 2);
}

Point2 Path::At(double s) const {
  const size_t i = Segment(s);
  const Point2 a = points_[i], b = points_[i + 1];
  const double t = (s - s_[i]) / (s_[i + 1] - s_[i]);
  return {a.x + t * (b.x - a.x), a.y + t * (b.y - a.y)};
}

double Path::HeadingAt(double s) const {
  const size_t i = Segment(s);
  return std::atan2(points_[i + 1].y - points_[i].y, points_[i + 1].x - points_[i].x);
}

int Path::TurnAt(double s) const {
  if (s < 0 || s >= length()) return 0;
  const size_t i = Segment(s);
  if (i + 2 >= points_.size()) return 0;
  const double a = HeadingAt(s_[i]), b = std::atan2(points_[i + 2].y - points_[i + 1].y, points_[i + 2].x - points_[i + 1].x);
  const double turn = std::remainder(b - a, 2 * kPi);
  return turn > 1e-4 ? 1 : turn < -1e-4 ? -1 : 0;
}

double Path::Project(Point2 p, double lo, double hi) const {
  double best_s = std::clamp(lo, 0.0, length()), best_d = 1e300;
  for (size_t i = Segment(lo); i + 1 < points_.size() && s_[i] <= hi; ++i) {
    const Point2 a = points_[i], b = points_[i + 1];
    const double dx = b.x - a.x, dy = b.y - a.y, len = s_[i + 1] - s_[i];
    const double t = std::clamp(((p.x - a.x) * dx + (p.y - a.y) * dy) / (len * len), 0.0, 1.0);
    const double s = std::clamp(s_[i] + t * len, std::max(lo, 0.0), std::min(hi, length()));
    const Point2 q = At(s);
    const double d = std::hypot(p.x - q.x, p.y - q.y);
    if (d < best_d) {
      best_d = d;
      best_s = s;
    }
  }
  // Before the start and beyond the end, the extensions of the first and last
  // segments (the vehicle starts behind its path or overshoots its end).
  if (lo <= 0) {
    const double h = HeadingAt(0);
    const Point2 b = points_.front();
    const double behind = -((p.x - b.x) * std::cos(h) + (p.y - b.y) * std::sin(h));
    if (behind > 0) {
      const Point2 q = At(-behind);
      const double d = std::hypot(p.x - q.x, p.y - q.y);
      if (d < best_d) {
        best_d = d;
        best_s = -behind;
      }
    }
  }
  if (hi >= length()) {
    const double end = length();
    const double h = HeadingAt(end);
    const Point2 e = points_.back();
    const double ahead = (p.x - e.x) * std::cos(h) + (p.y - e.y) * std::sin(h);
    if (ahead > 0) {
      const Point2 q = At(end + ahead);
      if (std::hypot(p.x - q.x, p.y - q.y) < best_d) best_s = end + ahead;
    }
  }
  return best_s;
}

Path Path::Reversed() const { return Path(std::vector<Point2>(points_.rbegin(), points_.rend())); }

Path Path::Repeated(int times) const {
  std::vector<Point2> points = points_;
  for (int k = 1; k < times; ++k) {
    for (size_t i = 0; i < points_.size(); ++i) {
      const Point2 p = points_[i];
      if (std::hypot(p.x - points.back().x, p.y - points.back().y) > 1e-6) points.push_back(p);
    }
  }
  return Path(points);
}

double PurePursuitSteering(Point2 reference, double heading, Point2 target, double wheelbase, bool reverse) {
  const double travel = reverse ? heading + kPi : heading;
  const double dx = target.x - reference.x, dy = target.y - reference.y;
  const double distance = std::hypot(dx, dy);
  if (distance < 1e-6) return 0;
  const double alpha = std::atan2(dy, dx) - travel;
  // The arc's curvature, left-positive in the direction of travel: 2 sin(alpha) / d.
  const double curvature = 2 * std::sin(alpha) / distance;
  const double steer = std::atan(wheelbase * curvature);
  return reverse ? -steer : steer;
}

}  // namespace vtim::drive
