// Paths of waypoints in the world's xy plane and pure-pursuit steering along them.
// A path is a polyline parametrised by arc length s; before its start and beyond its
// end it continues along its first and last segments, so a look-ahead point always
// exists. Shapes (--path): line:LENGTH ahead of the start pose; circle:RADIUS, one
// counter-clockwise loop starting and ending at the start pose; eight:RADIUS, a
// counter-clockwise loop then a clockwise one, tangent at the start. Or a CSV file of
// x,y rows (--path-csv).
// Thread safety: immutable after construction; pure functions.
#pragma once

#include <string>
#include <vector>

#include "vtim/base/status.h"

namespace vtim::drive {

struct Point2 {
  double x = 0, y = 0;
};

class Path {
 public:
  // REQUIRES: at least two points, no two consecutive equal.
  explicit Path(std::vector<Point2> points);

  // "line:L", "circle:R", "eight:R" from the start pose (heading rad from east). An
  // error names the shape and its bound (L in (0, 100000] m, R in [1, 10000] m).
  static StatusOr<Path> FromShape(const std::string& shape, Point2 start, double heading);
  // x,y per line (m, world), '#' comments and an optional header line; an error names
  // the file and line.
  static StatusOr<Path> FromCsv(const std::string& file);

  const std::vector<Point2>& points() const { return points_; }
  double length() const { return s_.back(); }
  // True when the last point lies within 1 m of the first (a loop).
  bool closed() const;
  // The point at arc length s (extrapolated beyond the ends).
  Point2 At(double s) const;
  // The heading (rad from east) of the path at arc length s.
  double HeadingAt(double s) const;
  // The way the path turns at the end of the segment holding s: +1 left, -1 right, 0
  // straight on (a turn of less than 1e-4 rad, and beyond the ends).
  int TurnAt(double s) const;
  // The arc length of the point of the path nearest to p among s in [lo, hi], the
  // extensions before the start (s < 0) and beyond the end included where [lo, hi]
  // reaches them.
  double Project(Point2 p, double lo, double hi) const;
  // The same points in the opposite order.
  Path Reversed() const;
  // This path `times` times end to end (for a loop: `times` laps).
  Path Repeated(int times) const;

 private:
  size_t Segment(double s) const;  // index i of the segment [i, i + 1] holding s

  std::vector<Point2> points_;
  std::vector<double> s_;  // arc length at each point
};

// Pure pursuit: the steering angle (rad, bicycle model, +: left) that puts the
// reference point (the unsteered axles' centre) on the circular arc through `target`
// that is tangent to the direction of travel. `heading` is the chassis's heading (rad);
// in reverse the arc is followed backwards and the sign of the steering flips.
double PurePursuitSteering(Point2 reference, double heading, Point2 target, double wheelbase, bool reverse);

}  // namespace vtim::drive
