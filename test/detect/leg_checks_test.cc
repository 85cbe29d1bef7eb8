// The leg evidence checks on synthetic scenes: legs standing free, legs on a wall, a board
// wider than a leg, returns inside the footprint.
#include "rackdet/detect/leg_checks.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "rackdet/formats/model_io.h"
#include "rackdet/sim/raycast.h"
#include "rackdet/sim/simulator.h"

namespace rackdet {
namespace {

const std::string kModels = std::string(RACKDET_SOURCE_DIR) + "/models";

RackModel Model(const std::string& name) { return LoadRackModel(kModels + "/" + name + ".rack"); }

// A scan of one rack at T_sensor_rack, with a wall behind it, from a TiM571 at the origin.
Scan ScanOfRack(const RackModel& rack, const Pose2& T_sensor_rack, std::mt19937_64& rng) {
  RaycastScene scene;
  scene.AddRack(rack, T_sensor_rack, 0);
  scene.AddSegment({6.0, -6.0}, {6.0, 6.0});
  return SimulateScan(*SensorPreset("tim571"), scene, Pose2(), NoiseModel{}, rng, 0.0);
}

bool SameEvidence(const LegEvidence& a, const LegEvidence& b) {
  return a.present == b.present && a.absent == b.absent && a.unknown == b.unknown &&
         a.occluded == b.occluded && a.in_view == b.in_view && a.interior == b.interior &&
         a.flush == b.flush && a.wide == b.wide;
}

// A phantom pieced together from a real rack's far legs and a wall the rack's length
// behind them: the real legs stand free; of the "legs" on the wall at least one is seen
// flush with it (the other may have the real rack's legs beside it).
TEST(LegChecks, LegsOnAWallAreFlushRealLegsStandFree) {
  const RackModel rack = Model("rack-a");  // legs at x +-0.55, y +-0.45, 50 mm square
  std::mt19937_64 noise_rng(21);
  for (int i = 0; i < 50; ++i) {
    const double x = 1.2 + 0.03 * i, y = -0.2 + 0.008 * i;
    const Pose2 real(x, y, 0.0), phantom(x + 1.1, y, 0.0);
    RaycastScene scene;
    scene.AddRack(rack, real, 0);
    scene.AddSegment({x + 1.65 + 0.025, -4.0},
                     {x + 1.65 + 0.025, 4.0});  // the phantom's far legs' faces
    const Scan scan =
        SimulateScan(*SensorPreset("tim571"), scene, Pose2(), NoiseModel{}, noise_rng, 0.0);
    const LegEvidence on_real = CheckLegs(scan, rack, real);
    const LegEvidence on_phantom = CheckLegs(scan, rack, phantom);
    EXPECT_EQ(on_real.flush, 0) << "real rack at (" << x << ", " << y << "): present "
                                << on_real.present;
    EXPECT_EQ(on_real.absent, 0) << "real rack at (" << x << ", " << y << ")";
    EXPECT_EQ(on_real.wide, 0) << "real rack at (" << x << ", " << y << ")";
    EXPECT_GE(on_phantom.flush, 1) << "phantom at (" << phantom.x << ", " << y << "): present "
                                   << on_phantom.present << ", unknown " << on_phantom.unknown;
  }
}

// A board where a leg should stand is not that leg: its returns span far more than the
// leg's width. A real rack's legs are never wide, seen from anywhere within 3 m.
TEST(LegChecks, AnObjectWiderThanTheLegIsNotTheLeg) {
  const RackModel rack = Model("rack-b");  // round 40 mm legs at (+-0.4, +-0.3)
  std::mt19937_64 noise_rng(3);
  RaycastScene board;
  board.AddSegment({1.58, 0.18}, {1.58, 0.42});  // 24 cm wide, at the near left leg's face
  const Scan with_board =
      SimulateScan(*SensorPreset("ust10lx"), board, Pose2(), NoiseModel{}, noise_rng, 0.0);
  const LegEvidence ev = CheckLegs(with_board, rack, Pose2(2.0, 0.0, 0.0));
  EXPECT_EQ(ev.wide, 1) << "present " << ev.present << ", absent " << ev.absent << ", occluded "
                        << ev.occluded;
  EXPECT_EQ(ev.present, 0);
  std::mt19937 rng(8);
  std::uniform_real_distribution<double> dist(0.8, 3.0), bearing(-0.6, 0.6), yaw(-kPi, kPi);
  for (int i = 0; i < 50; ++i) {
    const double d = dist(rng), b = bearing(rng);
    const Pose2 pose(d * std::cos(b), d * std::sin(b), yaw(rng));
    const LegEvidence real = CheckLegs(ScanOfRack(rack, pose, noise_rng), rack, pose);
    EXPECT_EQ(real.wide, 0) << "rack-b at (" << pose.x << ", " << pose.y << ", " << pose.yaw << ")";
  }
}

TEST(LegChecks, ReturnsInsideTheFootprintAreCounted) {
  const RackModel rack = Model("rack-a");
  std::mt19937_64 noise_rng(5);
  const Pose2 pose(2.0, 0.1, 0.2);
  RaycastScene empty, crate;
  empty.AddRack(rack, pose, 0);
  crate.AddRack(rack, pose, 0);
  const Point2 c = pose * Point2(0.0, 0.0);
  crate.AddSegment({c.x() - 0.1, c.y() - 0.2}, {c.x() - 0.1, c.y() + 0.2});  // a box face inside it
  const Scan without =
      SimulateScan(*SensorPreset("tim571"), empty, Pose2(), NoiseModel{}, noise_rng, 0.0);
  const Scan with =
      SimulateScan(*SensorPreset("tim571"), crate, Pose2(), NoiseModel{}, noise_rng, 0.0);
  EXPECT_EQ(CountInteriorReturns(without, rack, pose, 0.05), 0);
  // 0.4 m at 1.9 m is about 12 degrees: 36 TiM571 beams, minus the legs' shadows.
  EXPECT_GE(CountInteriorReturns(with, rack, pose, 0.05), 20);
  EXPECT_EQ(CountInteriorReturns(ScanToPoints(with), rack, pose, 0.05),
            CountInteriorReturns(with, rack, pose, 0.05));
}

// The checks on points computed once per scan give what the scan alone gives, at poses on
// and off the rack.
TEST(LegChecks, SharedBeamPointsGiveTheSameEvidence) {
  const RackModel rack = Model("rack-b");
  std::mt19937 rng(42);
  std::mt19937_64 noise_rng(42);
  std::uniform_real_distribution<double> dist(0.8, 3.0), bearing(-0.6, 0.6), yaw(-kPi, kPi),
      off(-0.1, 0.1);
  for (int i = 0; i < 20; ++i) {
    const double d = dist(rng), b = bearing(rng);
    const Pose2 pose(d * std::cos(b), d * std::sin(b), yaw(rng));
    const Scan scan = ScanOfRack(rack, pose, noise_rng);
    const ScanPoints points = ScanToBeamPoints(scan);
    for (const Pose2& at :
         {pose, Pose2(pose.x + off(rng), pose.y + off(rng), pose.yaw + off(rng))}) {
      EXPECT_TRUE(SameEvidence(CheckLegs(scan, points, rack, at), CheckLegs(scan, rack, at)))
          << "rack-b at (" << at.x << ", " << at.y << ", " << at.yaw << ")";
    }
  }
}

TEST(LegChecks, EmptyAndAllInvalidScansGiveNoEvidence) {
  const RackModel rack = Model("rack-a");
  Scan empty;
  empty.angle_increment = 0.01;
  empty.range_max = 10.0;
  const LegEvidence none = CheckLegs(empty, rack, Pose2(2.0, 0.0, 0.0));
  EXPECT_EQ(none.present + none.absent + none.in_view + none.interior, 0);
  Scan invalid = empty;
  invalid.angle_min = -1.0;
  invalid.ranges.assign(200, std::nanf(""));
  const LegEvidence blind = CheckLegs(invalid, rack, Pose2(2.0, 0.0, 0.0));
  EXPECT_EQ(blind.present, 0);
  EXPECT_EQ(blind.absent, 0);
  EXPECT_EQ(blind.interior, 0);
}

}  // namespace
}  // namespace rackdet
