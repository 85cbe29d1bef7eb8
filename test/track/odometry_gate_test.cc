// OdometryGate: its reasons, and (the daemon's loop keeps one to reply at once) the same
// verdict, sample by sample, as Tracker::AddOdometry.
#include "rackdet/track/odometry_gate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <memory>
#include <string>
#include <vector>

#include "rackdet/formats/detector_io.h"
#include "rackdet/track/tracker.h"

namespace rackdet {
namespace {

OdomSample Odom(double stamp, double x, double y, double yaw) {
  OdomSample o;
  o.stamp = stamp;
  o.T_odom_base = Pose2(x, y, yaw);
  return o;
}

TEST(OdometryGateTest, ReasonsNameTheRuleAndTheLimit) {
  const TrackingConfig limits;  // 3 m/s, 6 rad/s
  OdometryGate gate;
  EXPECT_EQ(gate.Check(Odom(10.0, 0.0, 0.0, 0.0), limits), "");
  EXPECT_EQ(gate.Check(Odom(10.1, 0.2, 0.0, 0.1), limits), "");
  EXPECT_NE(gate.Check(Odom(10.05, 0.2, 0.0, 0.1), limits).find("before the previous"),
            std::string::npos);
  EXPECT_NE(gate.Check(Odom(10.2, 5.0, 0.0, 0.1), limits).find("odom_max_speed 3 m/s"),
            std::string::npos);
  EXPECT_NE(gate.Check(Odom(10.2, 0.2, 0.0, 2.0), limits).find("odom_max_yaw_rate 6 rad/s"),
            std::string::npos);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  EXPECT_EQ(gate.Check(Odom(10.2, nan, 0.0, 0.0), limits), "not finite");
  // The rejected samples changed nothing: the next is judged against 10.1's.
  EXPECT_EQ(gate.Check(Odom(10.2, 0.4, 0.0, 0.2), limits), "");
  gate.Reset();
  EXPECT_EQ(gate.Check(Odom(1.0, 100.0, 0.0, 0.0), limits), "") << "a reset gate has no past";
}

TEST(OdometryGateTest, AgreesWithTheTrackerSampleBySample) {
  const std::string models = std::string(RACKDET_SOURCE_DIR) + "/models";
  if (AvailableRacks(models).empty()) GTEST_SKIP() << "no trained models in " << models;
  const auto detector = LoadDetector(models, {}, DetectorConfig{});
  TrackingConfig limits;
  limits.odom_max_speed = 2.0;
  limits.odom_max_yaw_rate = 3.0;
  Tracker tracker(*detector, limits, Pose2(0.3, 0.0, 0.0));
  OdometryGate gate;
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<OdomSample> samples = {
      Odom(5.00, 1.0, 2.0, 3.10),
      Odom(5.02, 1.03, 2.0, -3.13),  // across the yaw's wrap: 0.05 rad, not 6.2
      Odom(5.02, 1.03, 2.0, -3.13),  // the same stamp, not moved: kept
      Odom(5.02, 1.04, 2.0, -3.13),  // the same stamp, 1 cm: 10 m/s over the 1 ms floor
      Odom(5.01, 1.05, 2.0, -3.13),  // back in time
      Odom(5.04, 1.07, 2.0, -3.13),
      Odom(5.06, inf, 2.0, -3.13),
      Odom(5.06, 1.09, 2.0, 0.0),  // 3.1 rad in 20 ms
  };
  // An odometry reset: five jumps in a row re-anchor at the fifth, and the samples after it
  // are judged from there.
  for (int k = 0; k < 6; ++k) samples.push_back(Odom(5.08 + 0.02 * k, 40.0 + 0.02 * k, 2.0, -3.13));
  samples.push_back(Odom(5.20, 40.3, 2.0, -3.13));
  int accepted = 0, ignored = 0;
  for (std::size_t i = 0; i < samples.size(); ++i) {
    const std::string why = gate.Check(samples[i], limits);
    EXPECT_EQ(why.empty(), tracker.AddOdometry(samples[i])) << "sample " << i << ": " << why;
    (why.empty() ? accepted : ignored) += 1;
  }
  const TrackerStats& s = tracker.stats();
  EXPECT_EQ(s.odom_used, static_cast<std::uint64_t>(accepted));
  EXPECT_EQ(s.odom_invalid + s.odom_backwards + s.odom_jumps, static_cast<std::uint64_t>(ignored));
  EXPECT_GE(s.odom_jumps, 5u);
  EXPECT_GE(accepted, 6);
}

}  // namespace
}  // namespace rackdet
