#include "sim/internal/docking_run.h"

#include <algorithm>
#include <cmath>

namespace rackdet::internal {

namespace {

constexpr double kCruiseMax = 0.4;    // [m/s]
constexpr double kSpeedStart = 0.05;  // [m/s]
constexpr double kSpeedUnder = 0.15;  // [m/s] from 0.1 m before the rack's legs on
constexpr double kSpeedMin = 0.02;    // [m/s] the last centimetres
constexpr double kAccel = 0.2;        // [m/s^2]
constexpr double kBrake = 0.1;        // [m/s^2]

}  // namespace

DockingMotion::DockingMotion(const Pose2& T_world_target, double target_half_x,
                             std::mt19937_64& rng) {
  const double distance = Uniform(rng, 2.5, 3.5);  // base origin to the rack centre
  const double lateral = Uniform(rng, -0.4, 0.4);
  const double heading = DegToRad(Uniform(rng, -15.0, 15.0));
  const Point2 end(Uniform(rng, -0.01, 0.01), Uniform(rng, -0.01, 0.01));
  const double cruise = Uniform(rng, 0.3, kCruiseMax);

  // Aligned with the rack's axis 0.6 m before its legs, then straight in.
  const double pre_x = -(target_half_x + 0.6);
  const Point2 p0(-std::sqrt(distance * distance - lateral * lateral), lateral);
  const Point2 p1(pre_x, end.y());
  const double chord = (p1 - p0).norm();
  AppendHermite(T_world_target, p0, chord * Point2(std::cos(heading), std::sin(heading)), p1,
                chord * Point2(1.0, 0.0), 400, &path_);
  for (double x = pre_x + 0.01; x < end.x(); x += 0.01)
    path_.Append(T_world_target * Pose2(x, end.y(), 0.0));
  path_.Append(T_world_target * Pose2(end.x(), end.y(), 0.0));

  // The time at each pose: the speed is a function of the arc length (accelerate, cruise,
  // brake), integrated by the trapezoid rule on 1/v. Between two poses the base then moves
  // at a constant speed no higher than the larger of theirs, never above the cruise.
  const double length = path_.length();
  const double under = target_half_x + 0.1;  // [m] the slow stretch before the end
  const auto speed = [&](double s) {
    const double rest = std::max(0.0, length - s);
    const double up = std::sqrt(kSpeedStart * kSpeedStart + 2.0 * kAccel * s);
    const double in = rest > under
                          ? std::sqrt(kSpeedUnder * kSpeedUnder + 2.0 * kBrake * (rest - under))
                          : kSpeedUnder;
    const double stop = std::max(kSpeedMin, std::sqrt(2.0 * kBrake * rest));
    return std::min({cruise, up, in, stop});
  };
  t_.reserve(path_.s.size());
  t_.push_back(0.0);
  for (std::size_t i = 1; i < path_.s.size(); ++i) {
    const double ds = path_.s[i] - path_.s[i - 1];
    t_.push_back(t_.back() + ds * 0.5 * (1.0 / speed(path_.s[i - 1]) + 1.0 / speed(path_.s[i])));
  }
}

Pose2 DockingMotion::At(double t) const {
  if (t <= 0.0) return path_.poses.front();
  if (t >= t_.back()) return path_.poses.back();
  const std::size_t k =
      static_cast<std::size_t>(std::upper_bound(t_.begin(), t_.end(), t) - t_.begin());
  const double f = (t - t_[k - 1]) / (t_[k] - t_[k - 1]);
  return path_.At(path_.s[k - 1] + f * (path_.s[k] - path_.s[k - 1]));
}

WheelOdometry::WheelOdometry(std::mt19937_64& rng) {
  translation_scale_ = 1.0 + Uniform(rng, -0.03, 0.03);
  rotation_scale_ = 1.0 + Uniform(rng, -0.02, 0.02);
  yaw_rate_bias_ = DegToRad(Uniform(rng, -0.2, 0.2));
}

void WheelOdometry::SamplesUpTo(double t, const DockingMotion& motion,
                                std::vector<OdomSample>* out) {
  constexpr double kPeriod = 1.0 / kRate;
  for (;; ++next_) {
    // The same product as the scans' stamps (index * period): a 50 Hz sensor's scans and
    // the samples share their stamps exactly.
    const double stamp = static_cast<double>(next_) * kPeriod;
    if (stamp > t) break;
    const Pose2 T_world_base = motion.At(stamp);
    const bool moving = T_world_base.x != T_world_base_.x || T_world_base.y != T_world_base_.y ||
                        T_world_base.yaw != T_world_base_.yaw;
    if (next_ > 0 && moving) {
      const Pose2 d = T_world_base_.Inverse() * T_world_base;  // the true motion, base frame
      T_odom_base_ = T_odom_base_ * Pose2(translation_scale_ * d.x, translation_scale_ * d.y,
                                          rotation_scale_ * d.yaw + yaw_rate_bias_ * kPeriod);
    }
    T_world_base_ = T_world_base;
    out->push_back({stamp, T_odom_base_});
  }
}

}  // namespace rackdet::internal
