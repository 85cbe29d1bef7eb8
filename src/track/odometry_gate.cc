#include "rackdet/track/odometry_gate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "rackdet/track/tracker.h"

namespace rackdet {

namespace {

std::string Number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace

OdometryGate::Verdict OdometryGate::Judge(const OdomSample& odom, const TrackingConfig& limits,
                                          bool* reanchored, std::string* reason) {
  if (reanchored) *reanchored = false;
  const Pose2& p = odom.T_odom_base;
  if (!std::isfinite(odom.stamp) || !std::isfinite(p.x) || !std::isfinite(p.y) ||
      !std::isfinite(p.yaw)) {
    if (reason) *reason = "not finite";
    return Verdict::kInvalid;
  }
  if (last_) {
    if (odom.stamp < last_->stamp) {
      if (reason) {
        *reason = "stamp " + Number(odom.stamp) + " s is before the previous sample's (" +
                  Number(last_->stamp) + " s)";
      }
      return Verdict::kBackwards;
    }
    const double dt = std::max(odom.stamp - last_->stamp, 1e-3);  // [s]
    const Pose2& q = last_->T_odom_base;
    const double distance = std::hypot(p.x - q.x, p.y - q.y);  // [m]
    const double turn = std::abs(AngleDiff(p.yaw, q.yaw));     // [rad]
    const bool fast = distance > limits.odom_max_speed * dt;
    if (fast || turn > limits.odom_max_yaw_rate * dt) {
      if (reason) {
        *reason = fast ? "a jump: " + Number(distance) + " m in " + Number(dt) +
                             " s is faster than odom_max_speed " +
                             Number(limits.odom_max_speed) + " m/s"
                       : "a jump: " + Number(turn) + " rad in " + Number(dt) +
                             " s is faster than odom_max_yaw_rate " +
                             Number(limits.odom_max_yaw_rate) + " rad/s";
      }
      if (++consecutive_jumps_ >= kJumpsToReanchor) {
        last_ = odom;
        consecutive_jumps_ = 0;
        if (reanchored) *reanchored = true;
        if (reason) {
          *reason += " (" + std::to_string(kJumpsToReanchor) +
                     " in a row: taken as an odometry reset, the next samples follow from this one)";
        }
      }
      return Verdict::kJump;
    }
  }
  consecutive_jumps_ = 0;
  last_ = odom;
  return Verdict::kAccepted;
}

std::string OdometryGate::Check(const OdomSample& odom, const TrackingConfig& limits) {
  std::string reason;
  Judge(odom, limits, nullptr, &reason);
  return reason;
}

}  // namespace rackdet
