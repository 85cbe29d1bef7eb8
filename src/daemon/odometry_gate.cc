#include "daemon/odometry_gate.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace rackdet::daemon {

namespace {

std::string Number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

}  // namespace

std::string OdometryGate::Check(const OdomSample& odom, const TrackingConfig& limits) {
  const Pose2& p = odom.T_odom_base;
  if (!std::isfinite(odom.stamp) || !std::isfinite(p.x) || !std::isfinite(p.y) ||
      !std::isfinite(p.yaw)) {
    return "not finite";
  }
  if (last_) {
    if (odom.stamp < last_->stamp) {
      return "stamp " + Number(odom.stamp) + " s is before the previous sample's (" +
             Number(last_->stamp) + " s)";
    }
    // The tracker's rule: a motion over at least 1 ms, so that two samples with one stamp
    // are a jump only when they are far apart.
    const double dt = std::max(odom.stamp - last_->stamp, 1e-3);  // [s]
    const Pose2& q = last_->T_odom_base;
    const double distance = std::hypot(p.x - q.x, p.y - q.y);  // [m]
    const double turn = std::abs(AngleDiff(p.yaw, q.yaw));     // [rad]
    std::string jump;
    if (distance > limits.odom_max_speed * dt) {
      jump = "a jump: " + Number(distance) + " m in " + Number(dt) +
             " s is faster than odom_max_speed " + Number(limits.odom_max_speed) + " m/s";
    } else if (turn > limits.odom_max_yaw_rate * dt) {
      jump = "a jump: " + Number(turn) + " rad in " + Number(dt) +
             " s is faster than odom_max_yaw_rate " + Number(limits.odom_max_yaw_rate) + " rad/s";
    }
    if (!jump.empty()) {
      if (++consecutive_jumps_ >= kJumpsToReanchor) {
        last_ = odom;
        consecutive_jumps_ = 0;
        jump += " (" + std::to_string(kJumpsToReanchor) +
                " in a row: taken as an odometry reset, the next samples follow from this one)";
      }
      return jump;
    }
  }
  consecutive_jumps_ = 0;
  last_ = odom;
  return "";
}

}  // namespace rackdet::daemon
