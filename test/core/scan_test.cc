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

TEST(ScanToBeamPoints, SkipsInvalidBeamsAndKeepsTheirIndices) {
  const float inf = std::numeric_limits<float>::infinity();
  const float nan = std::numeric_limits<float>::quiet_NaN();
  Scan s = MakeScan({2.0f, inf, nan, 0.01f, 1.5f, 11.0f, 3.0f});
  s.angle_increment = 0.1;
  const ScanPoints sp = ScanToBeamPoints(s);
  ASSERT_EQ(sp.points.size(), 3u);
  EXPECT_EQ(sp.beam, (std::vector<int>{0, 4, 6}));
  EXPECT_EQ(sp.point_of_beam, (std::vector<int>{0, -1, -1, -1, 1, -1, 2}));
  for (std::size_t k = 0; k < sp.points.size(); ++k) {
    const std::size_t i = static_cast<std::size_t>(sp.beam[k]);
    EXPECT_EQ(sp.AtBeam(i), sp.points[k]) << "beam " << i;
    EXPECT_NEAR(sp.points[k].norm(), s.ranges[i], 1e-6) << "beam " << i;
    EXPECT_NEAR(std::atan2(sp.points[k].y(), sp.points[k].x()), s.Angle(i), 1e-9) << "beam " << i;
  }
}

TEST(ScanToBeamPoints, PointsAreScanToPointsBitForBit) {
  Scan s = MakeScan({});
  s.angle_min = -2.35;
  s.angle_increment = 0.0058;
  for (int i = 0; i < 811; ++i)
    s.ranges.push_back(i % 7 == 3 ? 0.0f : 0.3f + 0.013f * static_cast<float>(i % 97));
  const Points2 expected = ScanToPoints(s);
  const ScanPoints sp = ScanToBeamPoints(s);
  ASSERT_EQ(sp.points.size(), expected.size());
  for (std::size_t k = 0; k < expected.size(); ++k) {
    EXPECT_EQ(sp.points[k].x(), expected[k].x()) << k;
    EXPECT_EQ(sp.points[k].y(), expected[k].y()) << k;
  }
}

TEST(ScanToBeamPoints, EmptyAndAllInvalid) {
  const ScanPoints none = ScanToBeamPoints(MakeScan({}));
  EXPECT_TRUE(none.points.empty() && none.beam.empty() && none.point_of_beam.empty());
  const float nan = std::numeric_limits<float>::quiet_NaN();
  const ScanPoints invalid = ScanToBeamPoints(MakeScan({nan, nan, nan}));
  EXPECT_TRUE(invalid.points.empty() && invalid.beam.empty());
  EXPECT_EQ(invalid.point_of_beam, (std::vector<int>{-1, -1, -1}));
}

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
