// docking-run's robot (SimulateScenario, simulator.h): the base's motion as a function of
// time, and wheel odometry integrated from it. Private to rackdet_sim.
#pragma once

#include <cstdint>
#include <random>
#include <vector>

#include "rackdet/core/types.h"
#include "sim/internal/sim_common.h"

namespace rackdet::internal {

/// One docking run of the base, continuous in time, in the frame T_world_target of the
/// target rack (x = its length, the direction of entry). The start lies 2.5-3.5 m from the
/// rack centre before its short side (-x), with a lateral offset (+-0.4 m) and a heading
/// error (+-15 deg); a cubic Hermite curve aligns the base with the rack's x axis 0.6 m
/// before the rack, then a straight line leads in under it to the lift pose (the base
/// origin within 1 cm of the rack centre, heading along +x). The speed rises from 5 cm/s at
/// 0.2 m/s^2 to a cruise of 0.3-0.4 m/s, falls at 0.1 m/s^2 to 0.15 m/s 0.1 m before the
/// rack's legs, at which the base enters, and to a stop (2 cm/s at the least) at the lift
/// pose. Immutable once built.
class DockingMotion {
 public:
  /// Draws the start, the lift pose and the cruise speed from `rng`.
  DockingMotion(const Pose2& T_world_target, double target_half_x, std::mt19937_64& rng);

  double arrival() const { return t_.back(); }  ///< [s] when the base reaches the lift pose
  /// T_world_base at time t [s]: the start before 0, the lift pose from arrival() on. Between
  /// two instants the base moves at most 0.4 m/s times their interval.
  Pose2 At(double t) const;

 private:
  Path path_;
  std::vector<double> t_;  ///< [s] the time at each pose of path_
};

/// Wheel odometry of one run: T_odom_base starts at the identity at t = 0 and integrates
/// the true motion of the base between consecutive samples (kRate), with a translation scale
/// error (1 + U(-0.03, 0.03)), a rotation scale error (1 + U(-0.02, 0.02)) and a yaw-rate
/// bias (U(-0.2, 0.2) deg/s while the base moves: wheels that stand still report nothing),
/// all drawn once from the rng. So the odometry drifts from the truth smoothly. Not
/// thread-safe; samples come in time order.
class WheelOdometry {
 public:
  static constexpr double kRate = 50.0;  ///< [Hz]

  explicit WheelOdometry(std::mt19937_64& rng);

  /// Appends to `out` the samples with stamps in (last stamp returned, t] (the first call:
  /// [0, t]), `motion` giving the true base pose.
  void SamplesUpTo(double t, const DockingMotion& motion, std::vector<OdomSample>* out);

 private:
  double translation_scale_ = 1.0;  ///< [-]
  double rotation_scale_ = 1.0;     ///< [-]
  double yaw_rate_bias_ = 0.0;      ///< [rad/s]
  std::int64_t next_ = 0;           ///< index of the next sample (stamp next_ / kRate)
  Pose2 T_odom_base_;
  Pose2 T_world_base_;  ///< the truth at the last sample
};

}  // namespace rackdet::internal
