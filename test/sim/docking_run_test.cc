// The docking-run scenario: one continuous run under the target rack with wheel odometry.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "rackdet/sim/simulator.h"

namespace rackdet {
namespace {

// The shipped models (models/rack-a.rack, rack-b.rack), built here so the test does not
// depend on the model loader.
RackModel Rack(const std::string& name, double x, double y, RackLeg::Shape shape, double size) {
  RackModel m;
  m.name = name;
  m.symmetry = 2;
  for (const double sx : {x, -x})
    for (const double sy : {y, -y}) m.legs.push_back({shape, Point2(sx, sy), size});
  return m;
}

ScenarioConfig DockingRun(const std::string& sensor, const std::string& rack, std::uint64_t seed) {
  ScenarioConfig c;
  c.scenario = "docking-run";
  c.sensor = *SensorPreset(sensor);
  c.racks = {Rack("rack-a", 0.55, 0.45, RackLeg::Shape::kSquare, 0.05),
             Rack("rack-b", 0.40, 0.30, RackLeg::Shape::kRound, 0.04)};
  c.target_rack = rack;
  c.seed = seed;
  c.T_base_sensor = Pose2(0.25, 0.0, 0.0);
  c.scans = DockingRunScans(c);
  return c;
}

// The base in the target rack's frame (truth[0] is the target).
Pose2 BaseInRack(const SimFrame& f) {
  const Pose2 T_world_rack = f.T_world_sensor * f.truth[0].T_sensor_rack;
  return T_world_rack.Inverse() * f.T_world_base;
}

bool SamePose(const Pose2& a, const Pose2& b) { return a.x == b.x && a.y == b.y && a.yaw == b.yaw; }

TEST(DockingRun, SameSeedSameFramesOtherSeedOthers) {
  ScenarioConfig c = DockingRun("tim571", "rack-a", 4);
  c.scans = 60;
  const auto a = SimulateScenario(c), b = SimulateScenario(c);
  c.seed = 5;
  const auto other = SimulateScenario(c);
  ASSERT_EQ(a.size(), 60u);
  ASSERT_EQ(b.size(), 60u);
  bool differs = false;
  for (std::size_t k = 0; k < a.size(); ++k) {
    EXPECT_EQ(a[k].scan.ranges, b[k].scan.ranges) << k;
    EXPECT_TRUE(SamePose(a[k].T_world_base, b[k].T_world_base)) << k;
    ASSERT_EQ(a[k].odom.size(), b[k].odom.size()) << k;
    for (std::size_t j = 0; j < a[k].odom.size(); ++j) {
      EXPECT_EQ(a[k].odom[j].stamp, b[k].odom[j].stamp);
      EXPECT_TRUE(SamePose(a[k].odom[j].T_odom_base, b[k].odom[j].T_odom_base));
    }
    differs = differs || !SamePose(a[k].T_world_base, other[k].T_world_base);
  }
  EXPECT_TRUE(differs);
}

// The path: from 2.5-3.5 m before the rack's short side, at most 0.4 m/s, into the lift pose
// (the base origin at the rack centre, along its axis), then standing still for 3 s.
TEST(DockingRun, DrivesFromBeforeTheShortSideToTheLiftPoseAndStands) {
  for (const std::string sensor : {"tim571", "ust10lx", "r2000"}) {
    for (const std::string rack : {"rack-a", "rack-b"}) {
      // The path depends on the sensor only by its rate: the 3600 beams of the r2000 once.
      for (std::uint64_t seed = 1; seed <= (sensor == "r2000" ? 1u : 3u); ++seed) {
        const ScenarioConfig c = DockingRun(sensor, rack, seed);
        const std::string what = sensor + " " + rack + " seed " + std::to_string(seed);
        const auto frames = SimulateScenario(c);
        ASSERT_EQ(frames.size(), static_cast<std::size_t>(c.scans)) << what;
        const double dt = c.sensor.scan_period;
        for (std::size_t k = 0; k < frames.size(); ++k) {
          const SimFrame& f = frames[k];
          ASSERT_FALSE(f.truth.empty()) << what << " frame " << k;
          EXPECT_EQ(f.truth[0].rack, rack);
          EXPECT_EQ(f.truth_rack_index[0], 0);
          const Pose2 T_world_sensor = f.T_world_base * c.T_base_sensor;
          EXPECT_NEAR(f.T_world_sensor.x, T_world_sensor.x, 1e-12);
          EXPECT_NEAR(f.T_world_sensor.y, T_world_sensor.y, 1e-12);
          EXPECT_NEAR(AngleDiff(f.T_world_sensor.yaw, T_world_sensor.yaw), 0.0, 1e-12);
          if (k == 0) continue;
          const Pose2& p = frames[k - 1].T_world_base;
          const double speed = std::hypot(f.T_world_base.x - p.x, f.T_world_base.y - p.y) / dt;
          EXPECT_LE(speed, 0.4 + 1e-9) << what << " frame " << k;
        }
        const Pose2 start = BaseInRack(frames.front());
        const double distance = std::hypot(start.x, start.y);
        EXPECT_GE(distance, 2.5) << what;
        EXPECT_LE(distance, 3.5) << what;
        EXPECT_LT(start.x, 0.0) << what;  // before the short side (the rack's x is its length)
        EXPECT_LE(std::abs(start.y), 0.4 + 1e-9) << what;
        EXPECT_LE(std::abs(start.yaw), DegToRad(15.0) + 1e-9) << what;
        EXPECT_GT(std::abs(start.y) + std::abs(start.yaw), 0.0) << what;

        const Pose2 end = BaseInRack(frames.back());
        EXPECT_LT(std::hypot(end.x, end.y), 0.02) << what;
        EXPECT_LT(std::abs(end.yaw), 1e-9) << what;
        // Still for the last 3 s, and moving before that.
        const auto still = static_cast<std::size_t>(std::floor(3.0 / dt));
        for (std::size_t k = frames.size() - still; k < frames.size(); ++k)
          EXPECT_TRUE(SamePose(frames[k].T_world_base, frames.back().T_world_base)) << what << k;
        const Pose2& before = frames[frames.size() - still - 2].T_world_base;
        EXPECT_FALSE(SamePose(before, frames.back().T_world_base)) << what;
      }
    }
  }
}

// Slower at the end: under the rack the base creeps in.
TEST(DockingRun, SlowsDownUnderTheRack) {
  const ScenarioConfig c = DockingRun("ust10lx", "rack-a", 2);
  const auto frames = SimulateScenario(c);
  double before = 0.0, under = 0.0;  // the highest speeds
  for (std::size_t k = 1; k < frames.size(); ++k) {
    const Pose2& p = frames[k - 1].T_world_base;
    const Pose2& q = frames[k].T_world_base;
    const double speed = std::hypot(q.x - p.x, q.y - p.y) / c.sensor.scan_period;
    double& highest = BaseInRack(frames[k]).x < -0.6 ? before : under;  // rack-a: legs to 0.575
    highest = std::max(highest, speed);
  }
  EXPECT_GE(before, 0.3);
  EXPECT_LE(under, 0.15 + 1e-9);
}

// 50 Hz samples, each frame holding those of (previous scan, this scan]; the odometry drifts
// from the truth smoothly, by less than 5 % of the distance travelled, but it does drift.
TEST(DockingRun, OdometryAt50HzDriftsBoundedly) {
  for (const std::string sensor : {"tim571", "r2000"}) {
    for (std::uint64_t seed = 1; seed <= (sensor == "r2000" ? 2u : 5u); ++seed) {
      const ScenarioConfig c = DockingRun(sensor, "rack-b", seed);
      const std::string what = sensor + " seed " + std::to_string(seed);
      const auto frames = SimulateScenario(c);
      double last = -1.0, travelled = 0.0, worst = 0.0, final_error = 0.0;
      std::size_t samples = 0;
      Pose2 odom_prev;
      const Pose2 T_base0_world = frames.front().T_world_base.Inverse();
      for (std::size_t k = 0; k < frames.size(); ++k) {
        const SimFrame& f = frames[k];
        if (k > 0) {
          const Pose2& p = frames[k - 1].T_world_base;
          travelled += std::hypot(f.T_world_base.x - p.x, f.T_world_base.y - p.y);
        }
        ASSERT_FALSE(f.odom.empty() && c.sensor.scan_period >= 0.02) << what << " frame " << k;
        for (const OdomSample& o : f.odom) {
          if (samples == 0) {
            EXPECT_EQ(o.stamp, 0.0);
            EXPECT_TRUE(SamePose(o.T_odom_base, Pose2())) << "starts at the identity";
          } else {
            EXPECT_NEAR(o.stamp - last, 0.02, 1e-9) << what;
            // Smooth: no step longer than 0.4 m/s (with the scale error) allows.
            const Pose2 d = odom_prev.Inverse() * o.T_odom_base;
            EXPECT_LE(std::hypot(d.x, d.y), 0.4 * 1.03 * 0.02 + 1e-9) << what;
          }
          EXPECT_GT(o.stamp, k > 0 ? frames[k - 1].scan.stamp : -1.0) << what;
          EXPECT_LE(o.stamp, f.scan.stamp) << what;
          last = o.stamp;
          odom_prev = o.T_odom_base;
          ++samples;
        }
        EXPECT_GT(last, f.scan.stamp - 0.02 - 1e-9) << what << ": a sample is missing";
        // Where a sample and the scan share an instant, compare with the truth.
        if (f.odom.empty() || std::abs(f.odom.back().stamp - f.scan.stamp) > 1e-9) continue;
        const Pose2 truth = T_base0_world * f.T_world_base;
        const Pose2& odom = f.odom.back().T_odom_base;
        const double error = std::hypot(odom.x - truth.x, odom.y - truth.y);
        EXPECT_LE(error, 0.05 * travelled + 1e-3) << what << " frame " << k;
        worst = std::max(worst, error / std::max(travelled, 0.1));
        final_error = error;
      }
      EXPECT_GT(final_error, 0.005) << what << ": the odometry should drift";
      EXPECT_LT(worst, 0.05) << what;
      EXPECT_GT(travelled, 2.0) << what;
    }
  }
}

// Under the rack a 270 deg sensor at the base's front sees the two front legs only; the
// back legs are behind it, in its blind sector. A 360 deg sensor sees more.
TEST(DockingRun, UnderTheRackTheFrontLegsOnly) {
  for (const std::string rack : {"rack-a", "rack-b"}) {
    for (std::uint64_t seed = 1; seed <= 2; ++seed) {
      for (const std::string sensor : {"tim571", "ust10lx", "r2000"}) {
        if (sensor == "r2000" && seed > 1) continue;  // 3600 beams: once per rack
        const auto frames = SimulateScenario(DockingRun(sensor, rack, seed));
        const std::string what = sensor + " " + rack + " seed " + std::to_string(seed);
        for (std::size_t k = frames.size() - 10; k < frames.size(); ++k) {
          if (sensor == "r2000") {
            EXPECT_GT(frames[k].legs_visible[0], 2) << what;
          } else {
            EXPECT_EQ(frames[k].legs_visible[0], 2) << what << " frame " << k;
          }
        }
      }
    }
  }
}

// Without a mounting the other scenarios' sensor is their base, and they have no odometry.
TEST(DockingRun, OtherScenariosSensorIsTheBaseAndNoOdometry) {
  for (const std::string name : {"dock-approach", "under-rack", "aisle", "clutter-negative"}) {
    ScenarioConfig c = DockingRun("tim571", "rack-a", 3);
    c.scenario = name;
    c.scans = 20;
    c.T_base_sensor = Pose2();
    const auto frames = SimulateScenario(c);
    c.T_base_sensor = Pose2(0.2, -0.05, 0.1);
    const auto mounted = SimulateScenario(c);
    for (std::size_t k = 0; k < frames.size(); ++k) {
      EXPECT_TRUE(SamePose(frames[k].T_world_sensor, frames[k].T_world_base)) << name;
      EXPECT_TRUE(frames[k].odom.empty()) << name;
      // A mounting moves the sensor, not the base's path.
      EXPECT_TRUE(SamePose(mounted[k].T_world_base, frames[k].T_world_base)) << name;
      const Pose2 T = frames[k].T_world_base * c.T_base_sensor;
      EXPECT_NEAR(mounted[k].T_world_sensor.x, T.x, 1e-12) << name;
      EXPECT_NEAR(mounted[k].T_world_sensor.y, T.y, 1e-12) << name;
    }
  }
}

TEST(DockingRun, ScansThrowsAsTheScenario) {
  ScenarioConfig c = DockingRun("tim571", "rack-a", 1);
  c.target_rack = "rack-z";
  EXPECT_THROW(DockingRunScans(c), std::invalid_argument);
  EXPECT_THROW(SimulateScenario(c), std::invalid_argument);
}

}  // namespace
}  // namespace rackdet
