// The beam model (beam_model.h) and the range fit (range_fit.h): the ray cast against the
// simulator's, the gradient against finite differences, and the fit against the Cramér-Rao
// bound (eval/crb.h) and for bias along the line of sight, on seeded simulated scans.
#include "rackdet/detect/range_fit.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <cstdio>
#include <random>
#include <vector>

#include "rackdet/detect/beam_model.h"
#include "rackdet/detect/leg_fit.h"
#include "rackdet/eval/crb.h"
#include "rackdet/sim/raycast.h"
#include "rackdet/sim/simulator.h"
#include "support/test_racks.h"

namespace rackdet {
namespace {

using testing::RoundRack;
using testing::SquareRack;

Point2 Direction(double a) { return {std::cos(a), std::sin(a)}; }

// Every beam of a TiM571 against the rack alone: the same first hit and range as the
// simulator's ray cast (an independent implementation), and on legs the same gradient as
// eval's bound uses.
void ExpectSameAsTheSimulatorsRayCast(const RackModel& rack, const Pose2& T) {
  const SensorSpec sensor = *SensorPreset("tim571");
  RaycastScene scene;
  scene.AddRackParts(rack, T, 0);
  const PlacedRackModel placed(rack, T);
  std::vector<double> angles;
  for (int i = 0; i < sensor.beam_count; ++i)
    angles.push_back(sensor.angle_min + i * sensor.angle_increment);
  const std::vector<BeamHit> reference = CastBeamsAtRack(rack, T, angles);
  int on_legs = 0;
  for (std::size_t i = 0; i < angles.size(); ++i) {
    const RayHit sim = CastRay(scene, Point2::Zero(), Direction(angles[i]));
    const RayOnRack hit = placed.Cast(Direction(angles[i]));
    ASSERT_EQ(hit.what != RayOnRack::What::kNothing, sim.hit()) << "beam " << i;
    if (!sim.hit()) continue;
    EXPECT_NEAR(hit.range, sim.range, 1e-9) << "beam " << i;
    ASSERT_EQ(hit.on_leg(), reference[i].hit) << "beam " << i;
    if (!hit.on_leg()) continue;
    ++on_legs;
    EXPECT_EQ(hit.leg, reference[i].leg);
    EXPECT_NEAR(hit.cos_incidence, std::cos(reference[i].incidence), 1e-9);
    if (hit.cos_incidence > 0.05) {
      EXPECT_LT((hit.gradient - reference[i].gradient).norm(),
                1e-9 * (1.0 + reference[i].gradient.norm()))
          << "beam " << i;
    }
  }
  EXPECT_GT(on_legs, 8);
}

TEST(BeamModelTest, SquareLegsAgreeWithTheSimulatorsRayCast) {
  ExpectSameAsTheSimulatorsRayCast(SquareRack(), Pose2(1.6, 0.3, DegToRad(25.0)));
  ExpectSameAsTheSimulatorsRayCast(SquareRack(), Pose2(0.05, -0.02, DegToRad(-7.0)));  // under
}

TEST(BeamModelTest, RoundLegsAgreeWithTheSimulatorsRayCast) {
  ExpectSameAsTheSimulatorsRayCast(RoundRack(), Pose2(2.1, -0.4, DegToRad(-15.0)));
  ExpectSameAsTheSimulatorsRayCast(RoundRack(), Pose2(-0.03, 0.04, DegToRad(170.0)));
}

TEST(BeamModelTest, PanelsHideTheLegsBehindThem) {
  RackModel rack = SquareRack();
  rack.panels.push_back({{-0.6, -0.5}, {-0.6, 0.5}});  // across the side facing the sensor
  const PlacedRackModel placed(rack, Pose2(2.0, 0.0, 0.0));
  const RayOnRack hit = placed.Cast(Direction(std::atan2(0.45, 1.45)));  // towards a front leg
  EXPECT_EQ(hit.what, RayOnRack::What::kPanel);
  EXPECT_NEAR(hit.range, std::hypot(1.4, 1.4 * 0.45 / 1.45), 1e-9);
  rack.panels.clear();
  const PlacedRackModel bare(rack, Pose2(2.0, 0.0, 0.0));
  EXPECT_TRUE(bare.Cast(Direction(std::atan2(0.45, 1.45))).on_leg());
}

// The beams BeamsNearLegs returns include every beam that hits a leg, also for a rack that
// straddles the ends of a scan's angle range (an R2000's 360 degrees: -pi and +pi).
TEST(BeamModelTest, BeamsNearLegsCoverEveryHitAcrossTheScansEnds) {
  for (const char* name : {"tim571", "r2000"}) {
    const SensorSpec sensor = *SensorPreset(name);
    Scan scan;
    scan.angle_min = sensor.angle_min;
    scan.angle_increment = sensor.angle_increment;
    scan.ranges.assign(static_cast<std::size_t>(sensor.beam_count), 1.0f);
    const RackModel rack = SquareRack();  // PlacedRackModel keeps a pointer to it
    for (const Pose2& T : {Pose2(-1.5, 0.0, 0.3), Pose2(1.5, 0.2, -0.2), Pose2(0.0, -1.4, 1.0)}) {
      const PlacedRackModel placed(rack, T);
      std::vector<int> beams;
      placed.BeamsNearLegs(scan, 0.0, &beams);
      for (std::size_t i = 1; i < beams.size(); ++i) ASSERT_LT(beams[i - 1], beams[i]);
      int hits = 0;
      for (int i = 0; i < sensor.beam_count; ++i) {
        if (!placed.Cast(Direction(scan.Angle(static_cast<std::size_t>(i)))).on_leg()) continue;
        ++hits;
        EXPECT_TRUE(std::binary_search(beams.begin(), beams.end(), i))
            << name << ": beam " << i << " hits a leg and was not listed";
      }
      if (std::string(name) == "r2000" || T.x > 0.0) {
        EXPECT_GT(hits, 4) << name;
      }
    }
  }
}

// LegReach: how far a leg's outline reaches across a ray's line, by construction and against
// finite differences of the pose.
TEST(BeamModelTest, LegReachIsTheClearanceAcrossTheRay) {
  for (const RackModel& rack : {SquareRack(), RoundRack()}) {
    const Pose2 T(2.0, 0.1, DegToRad(14.0));
    const PlacedRackModel placed(rack, T);
    const Point2 c = placed.leg_center(0);
    const double half = 0.5 * rack.legs[0].size;
    // Through the centre: a circle reaches its radius; a square at least its half side.
    const Point2 to_centre = c.normalized();
    const double through = placed.LegReach(0, to_centre);
    if (rack.legs[0].shape == RackLeg::Shape::kRound) {
      EXPECT_NEAR(through, half, 1e-12);
    } else {
      EXPECT_GE(through, half - 1e-12);
      EXPECT_LE(through, half * std::sqrt(2.0) + 1e-12);
    }
    // A ray 3 cm beside the leg's centre passes it by 3 cm less the reach of its outline.
    const double beside = std::atan2(c.y(), c.x()) + 0.03 / c.norm();
    EXPECT_LT(placed.LegReach(0, Direction(beside)), 0.0);
    // The gradient is the derivative of the reach.
    const Point2 dir = Direction(std::atan2(c.y(), c.x()) + 0.004 / c.norm());
    Eigen::Vector3d g;
    const double at = placed.LegReach(0, dir, &g);
    ASSERT_GT(at, 0.0);
    for (int k = 0; k < 3; ++k) {
      Pose2 plus = T, minus = T;
      (k == 0 ? plus.x : k == 1 ? plus.y : plus.yaw) += 1e-7;
      (k == 0 ? minus.x : k == 1 ? minus.y : minus.yaw) -= 1e-7;
      const double numeric = (PlacedRackModel(rack, plus).LegReach(0, dir) -
                              PlacedRackModel(rack, minus).LegReach(0, dir)) / 2e-7;
      EXPECT_NEAR(g(k), numeric, 1e-6) << rack.name << ", component " << k;
    }
  }
}

// Monte Carlo over seeded scans of the simulator (its whole noise model: Gaussian ranges,
// angle jitter, dropouts, spurious returns, mixed pixels, 1 mm steps), the rack `distance`
// ahead (+-0.3 m lateral, +-20 deg), the fit started 3 mm / 3 mrad off the truth; beside it
// the point fit to the leg surfaces (FitLegs, no ICP prior) from the same start. With `wall`,
// a wall 1.5 m behind the rack returns the beams that pass its legs.
struct Figures {
  Eigen::Vector3d rmse = Eigen::Vector3d::Zero();
  Eigen::Vector3d crb = Eigen::Vector3d::Zero();       // sqrt of the mean bound variance
  Eigen::Vector3d reported = Eigen::Vector3d::Zero();  // sqrt of the mean reported variance
  double bias_los = 0.0;      // [m] mean error along the line of sight to the rack's origin
  double leg_fit_bias = 0.0;  // [m] the same of the point fit
  int fitted = 0, trials = 0;
  Eigen::Vector3d Ratio() const { return rmse.cwiseQuotient(crb); }
};

Figures MonteCarlo(const RackModel& rack, const std::string& sensor_name, double distance,
                   double sigma, int trials, bool bias_correction = true, bool wall = false) {
  const SensorSpec sensor = *SensorPreset(sensor_name);
  NoiseModel noise;
  noise.range_sigma = sigma;
  RangeFitConfig config;
  config.noise = RangeNoise{sigma, noise.range_sigma_proportional};
  config.bias_correction = bias_correction;
  LegFitConfig point_fit;
  point_fit.round_leg_prior = 0.0;
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Figures f;
  Eigen::Vector3d sum_sq = Eigen::Vector3d::Zero(), crb_var = Eigen::Vector3d::Zero(),
                  reported = Eigen::Vector3d::Zero();
  for (int k = 0; k < trials; ++k) {
    const Pose2 truth(distance, 0.3 * u(rng), DegToRad(20.0) * u(rng));
    RaycastScene scene;
    scene.AddRackParts(rack, truth, 0);
    if (wall) scene.AddSegment(Point2(distance + 1.5, -5.0), Point2(distance + 1.5, 5.0));
    const Scan scan = SimulateScan(sensor, scene, Pose2(), noise, rng, 0.0);
    const RackCrb crb = ScanCrb({{&rack, truth}}, scan, config.noise)[0];
    const Pose2 start(truth.x + 0.003 * u(rng), truth.y + 0.003 * u(rng),
                      truth.yaw + 0.003 * u(rng));
    if (!crb.bounded) continue;
    ++f.trials;
    const RangeFitResult fit = FitRanges(rack, scan, start, config);
    if (!fit.applied) continue;
    ++f.fitted;
    const Point2 los = Point2(truth.x, truth.y).normalized();
    const Eigen::Vector3d e(fit.T_sensor_rack.x - truth.x, fit.T_sensor_rack.y - truth.y,
                            WrapAngle(fit.T_sensor_rack.yaw - truth.yaw));
    sum_sq += e.cwiseProduct(e);
    crb_var += crb.covariance.diagonal();
    reported += fit.covariance.diagonal();
    f.bias_los += e.head<2>().dot(los);
    const Pose2 legs = FitLegs(rack, ScanToPoints(scan), start, point_fit).T_sensor_rack;
    f.leg_fit_bias += Point2(legs.x - truth.x, legs.y - truth.y).dot(los);
  }
  if (f.fitted > 0) {
    f.rmse = (sum_sq / f.fitted).cwiseSqrt();
    f.crb = (crb_var / f.fitted).cwiseSqrt();
    f.reported = (reported / f.fitted).cwiseSqrt();
    f.bias_los /= f.fitted;
    f.leg_fit_bias /= f.fitted;
  }
  const Eigen::Vector3d r = f.Ratio();
  std::printf("%s %s %.1f m, sigma %.0f mm%s: fitted %d of %d, RMSE / CRB %.2f %.2f %.2f, "
              "bias along the line of sight %.2f mm (point fit %.2f mm)\n",
              rack.name.c_str(), sensor_name.c_str(), distance, sigma * 1e3,
              bias_correction ? "" : " (no bias correction)", f.fitted, f.trials,
              r(0), r(1), r(2), f.bias_los * 1e3, f.leg_fit_bias * 1e3);
  return f;
}

// Without noise the maximum likelihood lands on the truth, from a start 5 mm / 5 mrad off.
// (The bias correction is left out: it answers the noise the model expects, which these scans
// do not have.)
TEST(RangeFitTest, NoiseFreeScansGiveTheTruth) {
  const SensorSpec sensor = *SensorPreset("tim571");
  RangeFitConfig config;
  config.bias_correction = false;
  for (const RackModel& rack : {SquareRack(), RoundRack()}) {
    for (const Pose2& truth : {Pose2(1.5, 0.2, DegToRad(12.0)), Pose2(2.4, -0.3, DegToRad(-18.0))}) {
      RaycastScene scene;
      scene.AddRackParts(rack, truth, 0);
      const Scan scan = SimulateScanExact(sensor, scene, Pose2());
      const Pose2 start(truth.x + 0.005, truth.y - 0.004, truth.yaw + 0.005);
      const RangeFitResult fit = FitRanges(rack, scan, start, config);
      ASSERT_TRUE(fit.applied) << rack.name;
      EXPECT_NEAR(fit.T_sensor_rack.x, truth.x, 1e-4) << rack.name;
      EXPECT_NEAR(fit.T_sensor_rack.y, truth.y, 1e-4) << rack.name;
      EXPECT_NEAR(fit.T_sensor_rack.yaw, truth.yaw, 1e-4) << rack.name;
      EXPECT_GE(fit.beams, 6);
      EXPECT_GE(fit.legs, 2);
    }
  }
}

// Square legs: at the bound (the target 1.15x), unbiased, and the covariance it
// reports is the spread it has (within 25 %).
TEST(RangeFitTest, SquareLegsReachTheBound) {
  const Figures f = MonteCarlo(SquareRack(), "ust10lx", 2.0, 0.010, 200);
  EXPECT_GE(f.fitted, 190);
  for (int k = 0; k < 3; ++k) {
    EXPECT_LE(f.Ratio()(k), 1.15) << "component " << k;
    EXPECT_NEAR(f.reported(k) / f.rmse(k), 1.0, 0.25) << "component " << k;
  }
  EXPECT_LT(std::abs(f.bias_los), 0.0005);
}

// Round legs: within 1.5x the bound (the target), and the point fit's bias towards the
// sensor (noise along the beam moves a point off a 4 cm circle across the beam too) is gone:
// the ranges are unbiased.
TEST(RangeFitTest, RoundLegsNearTheBoundWithoutThePointFitsBias) {
  for (const double distance : {1.0, 2.0}) {
    const Figures f = MonteCarlo(RoundRack(), "tim571", distance, 0.010, 200);
    EXPECT_GE(f.fitted, 190);
    for (int k = 0; k < 3; ++k) EXPECT_LE(f.Ratio()(k), 1.5) << "component " << k;
    EXPECT_LT(std::abs(f.bias_los), 0.5 * std::abs(f.leg_fit_bias));
    EXPECT_LT(std::abs(f.bias_los), 0.001);
  }
}

// Round legs further away, 3-5 beams a leg (TiM571 at 2.6 m), with a wall behind them as in
// a building: the plain maximum likelihood places the rack about 1 mm towards the sensor (the
// circle's depth profile is convex across the ray), and the second-order correction
// (range_fit.cc, SecondOrderBias) takes that bias to within the 0.5 mm without
// raising the RMSE. The same scans with and without it. (The UST-10LX's bias at this range is
// smaller than 400 random scenes measure reliably: -0.68 mm here on x86-64, -0.07 mm in
// another run of the same seeds under armhf, whose libm draws other scenes; the correction
// moved it by +0.71 and +0.66 mm.) Without the wall, RoundLegsNearTheBoundWithoutThePointFitsBias.
TEST(RangeFitTest, RoundLegsSecondOrderBiasIsCorrected) {
  const Figures plain = MonteCarlo(RoundRack(), "tim571", 2.6, 0.010, 400, false, true);
  const Figures corrected = MonteCarlo(RoundRack(), "tim571", 2.6, 0.010, 400, true, true);
  ASSERT_GE(plain.fitted, 380);
  ASSERT_EQ(corrected.fitted, plain.fitted);
  EXPECT_LT(plain.bias_los, -0.0007);  // what there is to correct (-1.05 / -1.07 mm measured)
  EXPECT_LT(std::abs(corrected.bias_los), 0.0005);
  EXPECT_LT(std::abs(corrected.bias_los), 0.5 * std::abs(plain.bias_los));
  for (int k = 0; k < 3; ++k) EXPECT_LE(corrected.rmse(k), 1.02 * plain.rmse(k)) << "component " << k;
}

// Too few beams on the legs (a rack at 9 m: a beam or two per leg) is no fit: the start stands.
TEST(RangeFitTest, TooFewBeamsLeaveTheStart) {
  const SensorSpec sensor = *SensorPreset("tim571");
  const RackModel rack = RoundRack();
  const Pose2 truth(9.0, 0.0, 0.0);
  RaycastScene scene;
  scene.AddRackParts(rack, truth, 0);
  const Scan scan = SimulateScanExact(sensor, scene, Pose2());
  const Pose2 start(9.004, 0.003, 0.002);
  const RangeFitResult fit = FitRanges(rack, scan, start);
  EXPECT_FALSE(fit.applied);
  EXPECT_EQ(fit.status, RangeFitResult::Status::kTooFewBeams);
  EXPECT_EQ(fit.T_sensor_rack.x, start.x);
  EXPECT_EQ(fit.T_sensor_rack.y, start.y);
  EXPECT_TRUE(fit.covariance.isZero(0.0));
}

}  // namespace
}  // namespace rackdet
