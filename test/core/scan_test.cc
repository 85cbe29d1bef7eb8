#include <cmath>
#include <limits>

#include <gtest/gtest.h>

#include "rackdet/core/types.h"

namespace rackdet {
namespace {

Scan MakeScan(std::vector<float> ranges) {
  Scan s;
  s.angle_min = -kPi / 2;
  s.angle_increment = kPi / 2;
  s.range_min = 0.05;
  s.range_max = 10.0;
  s.ranges = std::move(ranges);
  return s;
}

TEST(ScanToPoints, FollowsRep103) {
  // Beam 0 at -90 deg (right, -y), beam 1 forward (+x), beam 2 at +90 deg (left, +y).
  const Points2 p = ScanToPoints(MakeScan({1.0f, 2.0f, 3.0f}));
  ASSERT_EQ(p.size(), 3u);
  EXPECT_NEAR(p[0].x(), 0.0, 1e-9);
  EXPECT_NEAR(p[0].y(), -1.0, 1e-9);
  EXPECT_NEAR(p[1].x(), 2.0, 1e-9);
  EXPECT_NEAR(p[1].y(), 0.0, 1e-9);
  EXPECT_NEAR(p[2].y(), 3.0, 1e-6);
}

TEST(ScanToPoints, InvalidBeamsNeverBecomePoints) {
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  // no echo, invalid, below range_min (a Hokuyo error code), above range_max, one valid
  Scan s = MakeScan({inf, nan, 0.01f, 11.0f, 1.5f});
  s.angle_increment = 0.1;
  const Points2 p = ScanToPoints(s);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_NEAR(p[0].norm(), 1.5, 1e-6);
  for (const auto& q : p) EXPECT_TRUE(std::isfinite(q.x()) && std::isfinite(q.y()));
}

TEST(ScanToPoints, EmptyScan) { EXPECT_TRUE(ScanToPoints(MakeScan({})).empty()); }

TEST(Pose2, ComposeAndInverse) {
  const Pose2 T_a_b(1.0, 2.0, 0.5), T_b_c(-0.3, 0.7, -1.2);
  const Pose2 T_a_c = T_a_b * T_b_c;
  const Point2 p_c(0.25, -0.4);
  const Point2 via = T_a_b * (T_b_c * p_c);
  const Point2 direct = T_a_c * p_c;
  EXPECT_NEAR((via - direct).norm(), 0.0, 1e-12);
  const Pose2 I = T_a_c * T_a_c.Inverse();
  EXPECT_NEAR(I.x, 0.0, 1e-12);
  EXPECT_NEAR(I.y, 0.0, 1e-12);
  EXPECT_NEAR(I.yaw, 0.0, 1e-12);
}

TEST(Angles, WrapAndDiffModuloPeriod) {
  EXPECT_NEAR(WrapAngle(3 * kPi / 2), -kPi / 2, 1e-12);
  EXPECT_NEAR(WrapAngle(-kPi), kPi, 1e-12);
  EXPECT_NEAR(AngleDiff(kPi - 0.01, 0.01, kPi), -0.02, 1e-12);  // half-turn symmetric
  EXPECT_NEAR(AngleDiff(0.1, -0.1), 0.2, 1e-12);
}

}  // namespace
}  // namespace rackdet
