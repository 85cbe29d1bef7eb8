#include "daemon/odometry_gate.h"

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
    const double dt = odom.stamp - last_->stamp;
    if (dt < 0.0) {
      return "stamp " + Number(odom.stamp) + " s is before the previous sample's (" +
             Number(last_->stamp) + " s)";
    }
    const Pose2& q = last_->T_odom_base;
    const double distance = std::hypot(p.x - q.x, p.y - q.y);  // [m]
    const double turn = std::abs(WrapAngle(p.yaw - q.yaw));    // [rad]
    if (distance > limits.odom_max_speed * dt) {
      return "a jump: " + Number(distance) + " m in " + Number(dt) +
             " s is faster than odom_max_speed " + Number(limits.odom_max_speed) + " m/s";
    }
    if (turn > limits.odom_max_yaw_rate * dt) {
      return "a jump: " + Number(turn) + " rad in " + Number(dt) +
             " s is faster than odom_max_yaw_rate " + Number(limits.odom_max_yaw_rate) + " rad/s";
    }
  }
  last_ = odom;
  return "";
}

}  // namespace rackdet::daemon
