#include "rackdet/sim/raycast.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

namespace rackdet {
namespace {

Point2 Dir(double angle) { return {std::cos(angle), std::sin(angle)}; }

RackModel OneLeg(RackLeg::Shape shape, double size) {
  RackModel m;
  m.name = "one-leg";
  m.legs.push_back({shape, Point2::Zero(), size});
  return m;
}

TEST(CastRay, SquareLegFrontFaceAtExactDistance) {
  RaycastScene scene;
  scene.AddRack(OneLeg(RackLeg::Shape::kSquare, 0.05), Pose2(2.0, 0.0, 0.0), 7);
  const RayHit hit = CastRay(scene, Point2::Zero(), Dir(0.0));
  ASSERT_TRUE(hit.hit());
  EXPECT_NEAR(hit.range, 1.975, 1e-12);
  EXPECT_EQ(hit.object, 7);
  // An oblique ray on the same face: x = 1.975 at range 1.975 / cos(a).
  const double a = std::atan2(0.02, 1.975);
  EXPECT_NEAR(CastRay(scene, Point2::Zero(), Dir(a)).range, 1.975 / std::cos(a), 1e-12);
}

TEST(CastRay, RotatedSquareLegFollowsRackAxes) {
  // A leg of half size h turned by alpha (|alpha| < 45 deg) at distance d on the ray: the
  // ray enters through the face with normal -(cos alpha, sin alpha) at d - h / cos(alpha).
  for (const double alpha_deg : {-40.0, -30.0, -10.0, 0.0, 15.0, 30.0, 44.0}) {
    const double alpha = DegToRad(alpha_deg);
    RaycastScene scene;
    scene.AddRack(OneLeg(RackLeg::Shape::kSquare, 0.06), Pose2(3.0, 0.0, alpha), 0);
    const double expected = 3.0 - 0.03 / std::cos(alpha);
    EXPECT_NEAR(CastRay(scene, Point2::Zero(), Dir(0.0)).range, expected, 1e-12)
        << "alpha " << alpha_deg << " deg";
  }
}

TEST(CastRay, RoundLegAtExactDistance) {
  RaycastScene scene;
  scene.AddRack(OneLeg(RackLeg::Shape::kRound, 0.04), Pose2(3.0, 0.01, 0.5), 3);
  const RayHit hit = CastRay(scene, Point2::Zero(), Dir(0.0));
  ASSERT_TRUE(hit.hit());
  EXPECT_NEAR(hit.range, 3.0 - std::sqrt(0.02 * 0.02 - 0.01 * 0.01), 1e-12);
  EXPECT_EQ(hit.object, 3);
  // Tangent-grazing miss: the ray passes 0.021 m from the centre of a 0.02 m circle.
  EXPECT_FALSE(CastRay(scene, Point2(0.0, 0.031), Dir(0.0)).hit());
}

TEST(CastRay, NearLegOccludesFarLeg) {
  RaycastScene scene;
  scene.AddCircle(Point2(1.0, 0.0), 0.02, 1);
  scene.AddBox(Pose2(2.0, 0.0, 0.0), 0.1, 0.1, 2);  // far, wider leg added last
  const RayHit hit = CastRay(scene, Point2::Zero(), Dir(0.0));
  EXPECT_EQ(hit.object, 1);
  EXPECT_NEAR(hit.range, 0.98, 1e-12);
  // A ray that clears the near leg (0.023 m off axis at 1 m) reaches the far one.
  const double a = std::atan2(0.023, 1.0);
  const RayHit past = CastRay(scene, Point2::Zero(), Dir(a));
  EXPECT_EQ(past.object, 2);
  EXPECT_NEAR(past.range, 1.9 / std::cos(a), 1e-12);
}

TEST(CastRay, OnlyFacesTurnedToTheSensorAreHit) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> yaw(-kPi, kPi);
  for (int trial = 0; trial < 50; ++trial) {
    const Pose2 T_world_leg(1.5, -0.4, yaw(rng));
    RaycastScene scene;
    scene.AddBox(T_world_leg, 0.03, 0.03, 0);
    const Point2 origin(0.0, 0.0);
    int hits = 0;
    for (int k = 0; k < 2000; ++k) {
      const double a = -0.4 + 0.2 * k / 2000.0;  // sweeps across the leg
      const RayHit h = CastRay(scene, origin, Dir(a));
      if (!h.hit()) continue;
      ++hits;
      const Point2 p_leg = T_world_leg.Inverse() * (origin + h.range * Dir(a));
      // The outward normal of the face the point is on must face the sensor.
      Point2 n_leg = std::abs(p_leg.x()) > std::abs(p_leg.y())
                         ? Point2(std::copysign(1.0, p_leg.x()), 0.0)
                         : Point2(0.0, std::copysign(1.0, p_leg.y()));
      const Point2 n_world = Pose2(0, 0, T_world_leg.yaw) * n_leg;
      const Point2 to_sensor = origin - T_world_leg * p_leg;
      EXPECT_GT(n_world.dot(to_sensor), 0.0) << "trial " << trial << " beam " << k;
      EXPECT_NEAR(std::max(std::abs(p_leg.x()), std::abs(p_leg.y())), 0.03, 1e-9);
    }
    EXPECT_GT(hits, 0) << "trial " << trial;
  }
}

TEST(CastRay, EdgeCases) {
  RaycastScene empty;
  EXPECT_FALSE(CastRay(empty, Point2::Zero(), Dir(0.3)).hit());

  RaycastScene scene;
  scene.AddCircle(Point2(0.0, 0.0), 0.5, 1);                // contains the origin: invisible
  scene.AddSegment(Point2(1.0, 0.0), Point2(3.0, 0.0), 2);  // edge-on along the ray
  scene.AddSegment(Point2(-1.0, -1.0), Point2(-1.0, 1.0), 3);
  EXPECT_FALSE(CastRay(scene, Point2::Zero(), Dir(0.0)).hit());
  const RayHit back = CastRay(scene, Point2::Zero(), Dir(kPi));
  EXPECT_EQ(back.object, 3);
  EXPECT_NEAR(back.range, 1.0, 1e-12);
  // Exactly through the end point of a segment.
  EXPECT_NEAR(CastRay(scene, Point2::Zero(), Dir(3.0 * kPi / 4.0)).range, std::sqrt(2.0), 1e-12);
  // Behind the origin is not hit.
  EXPECT_FALSE(CastRay(scene, Point2(-2.0, 0.0), Dir(kPi)).hit());
}

TEST(CastRay, BoxCornerHasNoGap) {
  RaycastScene scene;
  scene.AddBox(Pose2(2.0, 0.0, kPi / 4.0), 0.1, 0.1, 0);  // a diamond, corner towards the sensor
  const RayHit h = CastRay(scene, Point2::Zero(), Dir(0.0));
  ASSERT_TRUE(h.hit());
  EXPECT_NEAR(h.range, 2.0 - 0.1 * std::sqrt(2.0), 1e-12);
}

TEST(AddRackParts, TagsEachLegAndPanel) {
  RackModel m;
  m.name = "r";
  m.legs = {{RackLeg::Shape::kSquare, Point2(1.0, 1.0), 0.05},
            {RackLeg::Shape::kRound, Point2(1.0, -1.0), 0.04}};
  m.panels = {{Point2(-1.0, -1.0), Point2(-1.0, 1.0)}};
  RaycastScene scene;
  scene.AddRackParts(m, Pose2(0.0, 0.0, 0.0), 3);
  ASSERT_EQ(scene.segments.size(), 5u);
  ASSERT_EQ(scene.circles.size(), 1u);
  EXPECT_EQ(scene.segments[0].object, RackPartObject(3, 0));
  EXPECT_EQ(scene.circles[0].object, RackPartObject(3, 1));
  EXPECT_EQ(scene.segments[4].object, RackPartObject(3, kRackPanelPart));
  EXPECT_EQ(ObjectRackIndex(RackPartObject(3, 1)), 3);
  EXPECT_EQ(ObjectLegIndex(RackPartObject(3, 1)), 1);
  EXPECT_EQ(ObjectLegIndex(RackPartObject(3, kRackPanelPart)), -1);
  EXPECT_EQ(ObjectRackIndex(-1), -1);
  EXPECT_EQ(ObjectLegIndex(-3), -1);
  // The rack's left legs from the origin: the round leg at (1, -1) seen at -45 deg.
  const RayHit h = CastRay(scene, Point2::Zero(), Dir(-kPi / 4.0));
  EXPECT_EQ(h.object, RackPartObject(3, 1));
  EXPECT_NEAR(h.range, std::sqrt(2.0) - 0.02, 1e-12);
}

// The binned fan must return exactly the brute-force answer, ray by ray.
TEST(CastRays, MatchesCastRayExactly) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> pos(-6.0, 6.0), size(0.01, 0.5), angle(-kPi, kPi);
  for (int trial = 0; trial < 20; ++trial) {
    RaycastScene scene;
    for (int k = 0; k < 60; ++k) scene.AddCircle(Point2(pos(rng), pos(rng)), size(rng), k);
    for (int k = 0; k < 30; ++k)
      scene.AddBox(Pose2(pos(rng), pos(rng), angle(rng)), size(rng), size(rng), 100 + k);
    for (int k = 0; k < 20; ++k)
      scene.AddSegment(Point2(pos(rng), pos(rng)), Point2(pos(rng), pos(rng)), 200 + k);
    // Edge cases: a long wall close by, a segment through the origin, a duplicate circle
    // (ties), the origin inside a circle.
    const Point2 origin(pos(rng) / 3.0, pos(rng) / 3.0);
    scene.AddSegment(origin + Point2(-30.0, 0.2), origin + Point2(30.0, 0.2), 300);
    scene.AddSegment(origin + Point2(-1.0, -1.0), origin + Point2(1.0, 1.0), 301);
    scene.AddCircle(scene.circles[0].center, scene.circles[0].radius, 302);
    scene.AddCircle(origin + Point2(0.01, 0.0), 0.05, 303);
    std::vector<double> angles;
    for (int k = 0; k < 3600; ++k) angles.push_back(-kPi + 2.0 * kPi * k / 3600.0 + 0.3 * trial);
    angles.push_back(kPi);
    angles.push_back(-kPi);
    const std::vector<RayHit> fan = CastRays(scene, origin, angles);
    ASSERT_EQ(fan.size(), angles.size());
    int mismatches = 0;
    for (std::size_t k = 0; k < angles.size(); ++k) {
      const RayHit ref = CastRay(scene, origin, Dir(angles[k]));
      if (ref.range != fan[k].range || ref.object != fan[k].object) {
        if (++mismatches < 5) {
          ADD_FAILURE() << "trial " << trial << " ray " << k << ": brute " << ref.range << " obj "
                        << ref.object << " vs binned " << fan[k].range << " obj " << fan[k].object;
        }
      }
    }
    EXPECT_EQ(mismatches, 0) << "trial " << trial;
  }
}

}  // namespace
}  // namespace rackdet
