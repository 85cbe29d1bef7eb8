// The arbitration between hypotheses that passed every check, on hand-made hypotheses.
#include "rackdet/detect/arbitration.h"

#include <gtest/gtest.h>

#include <cmath>

namespace rackdet {
namespace {

// Rack-a's footprint: 50 mm square legs at (+-0.55, +-0.45), half-turn symmetric.
RackModel Rack() {
  RackModel rack;
  rack.name = "rack";
  rack.symmetry = 2;
  for (const double x : {-0.55, 0.55}) {
    for (const double y : {-0.45, 0.45})
      rack.legs.push_back({RackLeg::Shape::kSquare, Point2(x, y), 0.05});
  }
  return rack;
}

Hypothesis Make(const Pose2& pose, int present, int flush = 0, double score = 1.0,
                double fit = 0.005) {
  Hypothesis h;
  h.outcome.accepted = true;
  h.outcome.verdict = RoiVerdict::kDetected;
  h.outcome.T_sensor_rack = h.outcome.T_refined = pose;
  h.refined.rack = "rack";
  h.refined.T_sensor_rack = pose;
  h.refined.score = score;
  h.refined.fit_error = fit;
  h.evidence.present = h.evidence.in_view = present;
  h.evidence.flush = flush;
  h.legs = PlaceLegs(Rack(), pose);
  h.ok = true;
  return h;
}

const std::vector<double> kPeriods = {kPi};

TEST(Arbitration, NothingOkNothingReported) {
  std::vector<Hypothesis> h = {Make(Pose2(2.0, 0.0, 0.0), 4)};
  h[0].ok = false;
  h[0].outcome.verdict = RoiVerdict::kFewLegs;
  EXPECT_TRUE(Arbitrate(h, DetectorConfig{}, kPeriods).empty());
  EXPECT_EQ(h[0].outcome.verdict, RoiVerdict::kFewLegs);
  std::vector<Hypothesis> none;
  EXPECT_TRUE(Arbitrate(none, DetectorConfig{}, kPeriods).empty());
}

TEST(Arbitration, DuplicatesWithinTheRadiusCollapseToTheBest) {
  // Three ROIs on one rack (a few cm apart), the second with the best cascade score.
  std::vector<Hypothesis> h = {
      Make(Pose2(2.0, 0.0, 0.0), 4, 0, 1.0), Make(Pose2(2.04, 0.02, 0.01), 4, 0, 2.0),
      Make(Pose2(1.97, -0.03, 0.0), 4, 0, 0.5), Make(Pose2(4.0, 2.0, 0.0), 3, 0, 0.1)};
  const std::vector<Detection> d = Arbitrate(h, DetectorConfig{}, kPeriods);
  ASSERT_EQ(d.size(), 2u);
  EXPECT_EQ(d[0].T_sensor_rack.x, 2.04);  // no conflicts, no flush legs, 4 present, best score
  EXPECT_EQ(d[1].T_sensor_rack.x, 4.0);
  EXPECT_EQ(h[0].outcome.verdict, RoiVerdict::kDuplicate);
  EXPECT_EQ(h[1].outcome.verdict, RoiVerdict::kDetected);
  EXPECT_EQ(h[2].outcome.verdict, RoiVerdict::kDuplicate);
  EXPECT_EQ(h[3].outcome.verdict, RoiVerdict::kDetected);
}

TEST(Arbitration, OfTwoRacksSharingALegTheBetterExplainedIsKept) {
  // Side by side, the near legs 3 cm apart: one leg (closer than 5 cm), not one place
  // (further than half of 5 cm). The second has a leg flush with a wall.
  std::vector<Hypothesis> h = {Make(Pose2(2.0, 0.93, 0.0), 3, 1, 3.0),
                               Make(Pose2(2.0, 0.0, 0.0), 4, 0, 1.0)};
  const std::vector<Detection> d = Arbitrate(h, DetectorConfig{}, kPeriods);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].T_sensor_rack.y, 0.0);
  EXPECT_EQ(h[0].outcome.verdict, RoiVerdict::kExplainedAway);
  EXPECT_EQ(h[1].outcome.verdict, RoiVerdict::kDetected);
}

TEST(Arbitration, TwoEquallyGoodRacksSharingALegBothStay) {
  std::vector<Hypothesis> h = {Make(Pose2(2.0, 0.93, 0.0), 4), Make(Pose2(2.0, 0.0, 0.0), 4)};
  EXPECT_EQ(Arbitrate(h, DetectorConfig{}, kPeriods).size(), 2u);
}

TEST(Arbitration, APhantomOnAnotherRacksLegsIsExplainedAway) {
  // The phantom's far legs stand exactly where the real rack's near legs stand; the real
  // rack explains four free-standing legs, the phantom two. Without the rule both stay.
  const Pose2 real(3.1, 0.0, 0.0), phantom(2.0, 0.0, 0.0);
  std::vector<Hypothesis> h = {Make(phantom, 2, 0, 5.0), Make(real, 4, 0, 1.0)};
  DetectorConfig config;
  config.leg_clearance = -1.0;  // no shared-leg conflicts: the coincident-leg rule alone
  const std::vector<Detection> d = Arbitrate(h, config, kPeriods);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_EQ(d[0].T_sensor_rack.x, real.x);
  EXPECT_EQ(h[0].outcome.verdict, RoiVerdict::kExplainedAway);
  config.coincident_leg = 0.0;
  std::vector<Hypothesis> again = {Make(phantom, 2, 0, 5.0), Make(real, 4, 0, 1.0)};
  EXPECT_EQ(Arbitrate(again, config, kPeriods).size(), 2u);
}

TEST(Arbitration, YawIsReportedCanonically) {
  std::vector<Hypothesis> h = {Make(Pose2(2.0, 0.0, 2.8), 4)};
  const std::vector<Detection> d = Arbitrate(h, DetectorConfig{}, kPeriods);
  ASSERT_EQ(d.size(), 1u);
  EXPECT_NEAR(d[0].T_sensor_rack.yaw, 2.8 - kPi, 1e-12);
  std::vector<Hypothesis> again = {Make(Pose2(2.0, 0.0, 2.8), 4)};
  const std::vector<Detection> near_prior = Arbitrate(again, DetectorConfig{}, kPeriods, 3.0);
  ASSERT_EQ(near_prior.size(), 1u);
  EXPECT_NEAR(near_prior[0].T_sensor_rack.yaw, 2.8, 1e-12);
}

TEST(CanonicalYaw, HalfOpenRangeAndPrior) {
  EXPECT_NEAR(CanonicalYaw(kPi / 2, kPi), kPi / 2, 1e-12);
  EXPECT_NEAR(CanonicalYaw(-kPi / 2, kPi), kPi / 2, 1e-12);
  EXPECT_NEAR(CanonicalYaw(0.1, 2 * kPi, 2 * kPi), 2 * kPi + 0.1, 1e-12);
}

}  // namespace
}  // namespace rackdet
