// Route: where the driver is on its path and what it asks for next, the target speed
// and the steering (pure pursuit with an integral trim on the CG's offset). --repeat N drives a closed path (a loop: circle, eight, a CSV
// whose last point is within 1 m of its first) N laps without stopping; an open path
// (line, other CSV) N passes back and forth: odd passes forward, even passes backward
// in reverse gear along the same waypoints, so every pass runs in the same track. The
// vehicle stops at the end of each open pass and at the end of the route.
// Thread safety: none; one simulation loop owns it.
#pragma once

#include <vector>

#include "path.h"

namespace vtim::drive {

struct RouteOptions {
  int repeat = 1;                 // passes or laps, >= 1
  double speed = 3.0;             // m/s, the cruise speed (> 0)
  double acceleration = 2.0;      // m/s^2, the ramp up; braking uses 0.8 of it
  double lookahead_min = 3.0;     // m, the shortest pure-pursuit look-ahead, from the reference point
  double lookahead_time = 0.8;    // s, look-ahead per m/s of speed
  double wheelbase = 2.7;         // m, the bicycle model's
  double max_steer = 0.6;         // rad
  // Integral trim of the steering on the CG's distance from the path: rad per m s,
  // and its largest steering angle (rad). 0.05: an offset halves in a few seconds
  // without exciting the vehicle's yaw.
  double trim_gain = 0.05;
  double trim_limit = 0.15;
};

class Route {
 public:
  Route(const Path& path, RouteOptions options);

  struct Command {
    double speed = 0;   // m/s, target along the chassis x (negative in reverse)
    double steer = 0;   // rad, the bicycle-model steering angle asked for
    bool done = false;  // the route's end is reached
  };
  // One step: the CG's world xy (progress along the path and the distance from it
  // are the CG's), the steering's reference point (the unsteered axles' centre, world
  // xy), the chassis heading (rad) and its forward speed (m/s).
  Command Update(Point2 position, Point2 reference, double heading, double speed, double dt);

  int pass() const { return pass_; }        // 0-based
  int passes() const { return int(passes_.size()); }
  bool reverse() const { return passes_[size_t(pass_)].reverse; }
  double progress() const { return s_; }    // m of the CG along the present pass (< 0 before its start)
  double pass_length() const { return passes_[size_t(pass_)].path.length(); }
  // The CG's distance from the present pass's path (extended at its ends), m, of the last Update.
  double cross_track() const { return cross_track_; }

 private:
  struct Pass {
    Path path;
    bool reverse;
  };
  std::vector<Pass> passes_;
  RouteOptions options_;
  int pass_ = 0;
  double s_ = 0;             // m, the projection's arc length on the present pass
  double target_speed_ = 0;  // m/s, magnitude, the ramp's state
  double cross_track_ = 0;
  double trim_ = 0;          // m s, the integral of the CG's signed offset on this pass
  int turn_ = 0;             // the way the path turned where it last turned (+1 left, -1 right)
};

}  // namespace vtim::drive
