#include "route.h"

#include <algorithm>
#include <cmath>

namespace vtim::drive {
namespace {

constexpr double kArrived = 0.05;      // m from a pass's end: arrived
constexpr double kStopped = 0.05;      // m/s: stopped
constexpr double kNearEnd = 0.5;       // m: stopped this near the end also counts as arrived
constexpr double kBrakeShare = 0.8;    // braking at this share of the ramp's acceleration
constexpr double kBehind = 1.0;        // m the projection may move back in one step
constexpr double kCrawl = 0.1;         // m/s: the slowest target before arriving

}  // namespace

Route::Route(const Path& path, RouteOptions options) : options_(options) {
  if (path.closed()) {
    passes_.push_back({path.Repeated(options.repeat), false});
  } else {
    const Path back = path.Reversed();
    for (int k = 0; k < options.repeat; ++k) passes_.push_back({k % 2 == 0 ? path : back, k % 2 == 1});
  }
}

Route::Command Route::Update(Point2 position, Point2 reference, double heading, double speed, double dt) {
  Command c;
  const Pass* p = &passes_[size_t(pass_)];
  const double lookahead = std::max(options_.lookahead_min, options_.lookahead_time * std::fabs(speed));
  s_ = p->path.Project(position, s_ - kBehind, s_ + std::max(5.0, 2 * lookahead));
  double remaining = p->path.length() - s_;
  const bool arrived = remaining < kArrived || (remaining < kNearEnd && std::fabs(speed) < kStopped);
  if (arrived) {
    if (pass_ + 1 >= passes()) {
      c.done = true;
      return c;
    }
    ++pass_;
    p = &passes_[size_t(pass_)];
    s_ = p->path.Project(position, -kBehind, std::max(5.0, 2 * lookahead));
    remaining = p->path.length() - s_;
    target_speed_ = 0;
    trim_ = 0;
    turn_ = 0;
  }
  // The CG's signed distance from the path (+: left of its direction).
  const Point2 on = p->path.At(s_);
  const double h = p->path.HeadingAt(s_);
  const double lateral = -(position.x - on.x) * std::sin(h) + (position.y - on.y) * std::cos(h);
  cross_track_ = std::fabs(lateral);
  // The speed: a ramp up to the cruise speed, and a braking curve to stop at the end.
  // Before it turns, a pass waits for the vehicle to stop (a change of gear).
  const bool wrong_way = p->reverse ? speed > kStopped : speed < -kStopped;
  const double braking = std::sqrt(2 * kBrakeShare * options_.acceleration * std::max(remaining, 0.0));
  target_speed_ = wrong_way ? 0 : std::min({options_.speed, target_speed_ + options_.acceleration * dt, braking});
  if (!wrong_way) target_speed_ = std::max(target_speed_, std::min(kCrawl, options_.speed));
  c.speed = p->reverse ? -target_speed_ : target_speed_;
  // The look-ahead runs from the reference point's place along the path (behind the
  // CG going forward, ahead of it in reverse).
  const double along = (reference.x - position.x) * std::cos(h) + (reference.y - position.y) * std::sin(h);
  const Point2 target = p->path.At(s_ + along + lookahead);
  const double pursuit = PurePursuitSteering(reference, heading, target, options_.wheelbase, p->reverse);
  // The trim: an integral of the CG's offset steers out what pure pursuit leaves, the
  // CG ahead of the reference point on a curve, understeer and side slopes (in reverse
  // the same correction needs the opposite steering).
  // What the trim holds on a curve is mostly the curve's (the CG's offset, understeer),
  // mirrored when the path turns the other way: it changes sign with the turn.
  const int turn = p->path.TurnAt(s_);
  if (turn != 0 && turn_ != 0 && turn != turn_) trim_ = -trim_;
  if (turn != 0) turn_ = turn;
  const double bound = options_.trim_limit / options_.trim_gain;
  trim_ = std::clamp(trim_ + lateral * dt, -bound, bound);
  c.steer = std::clamp(pursuit + (p->reverse ? 1 : -1) * options_.trim_gain * trim_, -options_.max_steer,
                       options_.max_steer);
  return c;
}

}  // namespace vtim::drive
