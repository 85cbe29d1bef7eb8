// The detector's last stage, FitLegs (leg_fit.h): the ICP's pose fitted to the rack model's
// leg surfaces. Fifty seeded poses per test of a docking approach (the rack 1-3 m ahead) and
// of the sensor under the rack, simulated by ray casting; compared with the truth, with the
// ICP it starts from and with the oracle floor.
#include "rackdet/detect/leg_fit.h"

#include <cmath>
#include <cstdio>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "rackdet/detect/icp.h"
#include "rackdet/eval/oracle_fit.h"
#include "rackdet/sim/raycast.h"
#include "rackdet/sim/simulator.h"
#include "rackdet/train/reference_views.h"
#include "support/test_racks.h"

namespace rackdet {
namespace {

using testing::RoundRack;
using testing::SquareRack;

struct Trial {
  Pose2 truth;  // T_sensor_rack
  Pose2 init;   // truth off by `offset` m in a random direction and +-`turn` rad
  Points2 points;  // sensor frame
};

// Fifty poses from std::mt19937 rng(7): two in three a front approach (rack 1-3 m ahead,
// +-0.4 m lateral, +-20 deg), one in three the sensor under the rack (+-0.1 m, +-8 deg).
std::vector<Trial> MakeTrials(const RackModel& rack, const NoiseModel& noise, double offset,
                              double turn, int n = 50) {
  const SensorSpec sensor = *SensorPreset("tim571");
  std::mt19937 rng(7);
  std::mt19937_64 sim_rng(7);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Trial> trials;
  for (int k = 0; k < n; ++k) {
    Trial t;
    t.truth = k % 3 == 2 ? Pose2(0.1 * u(rng), 0.1 * u(rng), DegToRad(8.0) * u(rng))
                         : Pose2(2.0 + u(rng), 0.4 * u(rng), DegToRad(20.0) * u(rng));
    const double direction = kPi * u(rng);
    t.init = Pose2(t.truth.x + offset * std::cos(direction), t.truth.y + offset * std::sin(direction),
                   t.truth.yaw + (u(rng) > 0.0 ? turn : -turn));
    RaycastScene scene;
    scene.AddRackParts(rack, t.truth, 0);
    t.points = ScanToPoints(SimulateScan(sensor, scene, Pose2(), noise, sim_rng, 0.0));
    trials.push_back(std::move(t));
  }
  return trials;
}

NoiseModel RangeNoise(double sigma) {
  NoiseModel n = NoiseModel::None();
  n.range_sigma = sigma;
  return n;
}

std::string Text(const Pose2& p) {
  char buf[96];
  std::snprintf(buf, sizeof buf, "(%.5f, %.5f, %.4f deg)", p.x, p.y, RadToDeg(p.yaw));
  return buf;
}

void ExpectNoiseFreeTruth(const RackModel& rack, const LegFitConfig& config) {
  int applied = 0;
  for (const Trial& t : MakeTrials(rack, NoiseModel::None(), 0.01, DegToRad(1.0))) {
    const LegFitResult r = FitLegs(rack, t.points, t.init, config);
    if (!r.applied) {
      // Refused (a fit that slid too far: a few points on far legs leave it loose along the
      // faces): the start stands.
      EXPECT_EQ(r.T_sensor_rack.x, t.init.x);
      EXPECT_EQ(r.T_sensor_rack.y, t.init.y);
      EXPECT_EQ(r.T_sensor_rack.yaw, t.init.yaw);
      continue;
    }
    ++applied;
    EXPECT_NEAR(r.T_sensor_rack.x, t.truth.x, 1e-4) << "truth " << Text(t.truth) << " got " << Text(r.T_sensor_rack);
    EXPECT_NEAR(r.T_sensor_rack.y, t.truth.y, 1e-4) << "truth " << Text(t.truth) << " got " << Text(r.T_sensor_rack);
    EXPECT_NEAR(AngleDiff(r.T_sensor_rack.yaw, t.truth.yaw), 0.0, DegToRad(0.01))
        << "truth " << Text(t.truth) << " got " << Text(r.T_sensor_rack);
    EXPECT_LT(r.rms, 1e-4);
    EXPECT_GE(r.legs, 2);
  }
  EXPECT_GE(applied, 48);
}

// From 1 cm and 1 deg off, noise-free points give the truth (or, rarely, the start back). Round legs without the
// along-circle prior (which holds a point where the start put it along the circle).
TEST(LegFit, NoiseFreeSquareLegsGiveTheTruth) { ExpectNoiseFreeTruth(SquareRack(), {}); }

TEST(LegFit, NoiseFreeRoundLegsGiveTheTruth) {
  LegFitConfig config;
  config.round_leg_prior = 0.0;
  ExpectNoiseFreeTruth(RoundRack(), config);
}

// Started at the truth, the prior is satisfied and the exact residuals are zero: it stays.
TEST(LegFit, TheRoundLegPriorKeepsATruePose) {
  for (const Trial& t : MakeTrials(RoundRack(), NoiseModel::None(), 0.0, 0.0)) {
    const LegFitResult r = FitLegs(RoundRack(), t.points, t.truth);
    ASSERT_TRUE(r.applied);
    EXPECT_NEAR(r.T_sensor_rack.x, t.truth.x, 1e-6);
    EXPECT_NEAR(r.T_sensor_rack.y, t.truth.y, 1e-6);
    EXPECT_NEAR(AngleDiff(r.T_sensor_rack.yaw, t.truth.yaw), 0.0, 1e-6);
  }
}

struct Errors {
  double sx = 0, sy = 0, syaw = 0;  // sums of squares
  double mx = 0, my = 0;            // sums (bias)
  int n = 0;
  void Add(const Pose2& e, const Pose2& truth, double period) {
    const double dx = e.x - truth.x, dy = e.y - truth.y;
    sx += dx * dx, sy += dy * dy, mx += dx, my += dy;
    const double dyaw = AngleDiff(e.yaw, truth.yaw, period);
    syaw += dyaw * dyaw;
    ++n;
  }
  double Rx() const { return std::sqrt(sx / n); }
  double Ry() const { return std::sqrt(sy / n); }
  double Ryaw() const { return std::sqrt(syaw / n); }
  std::string Text() const {
    char buf[160];
    std::snprintf(buf, sizeof buf, "RMSE x %.2f y %.2f mm yaw %.3f deg, mean x %.2f y %.2f mm",
                  1e3 * Rx(), 1e3 * Ry(), RadToDeg(Ryaw()), 1e3 * mx / n, 1e3 * my / n);
    return buf;
  }
};

// Square legs, 10 mm range noise: the ICP (5 cm / 5 deg from the truth) settles with a bias
// towards the sensor (nearest-point pairs near the legs' corners); the leg fit from the ICP's
// pose reaches the oracle floor: within 1.25x of it (plus 0.3 mm / 0.02 deg for the floor's
// own sampling), and no worse than the ICP it starts from.
TEST(LegFit, SquareLegsReachTheOracleFloorFromTheIcp) {
  const RackModel rack = SquareRack();
  const MultiReferenceIcp icp(BuildReferenceViews(rack, {}), IcpConfig{});
  Errors icp_e, fit_e, oracle_e;
  int applied = 0;
  for (const Trial& t : MakeTrials(rack, RangeNoise(0.010), 0.05, DegToRad(5.0))) {
    const IcpResult r = icp.Refine(t.points, t.init);
    ASSERT_TRUE(r.converged) << "truth " << Text(t.truth);
    const LegFitResult fit = FitLegs(rack, t.points, r.T_sensor_rack);
    applied += fit.applied;
    icp_e.Add(r.T_sensor_rack, t.truth, rack.YawPeriod());
    fit_e.Add(fit.T_sensor_rack, t.truth, rack.YawPeriod());
    oracle_e.Add(OracleFit(rack, SelectPointsOnLegs(rack, t.points, t.truth), t.truth), t.truth,
                 rack.YawPeriod());
  }
  std::printf("ICP      %s\nleg fit  %s\noracle   %s\napplied %d/50\n", icp_e.Text().c_str(),
              fit_e.Text().c_str(), oracle_e.Text().c_str(), applied);
  EXPECT_GE(applied, 48);
  EXPECT_LE(fit_e.Rx(), 1.25 * oracle_e.Rx() + 3e-4) << fit_e.Text() << " | oracle " << oracle_e.Text();
  EXPECT_LE(fit_e.Ry(), 1.25 * oracle_e.Ry() + 3e-4) << fit_e.Text() << " | oracle " << oracle_e.Text();
  EXPECT_LE(fit_e.Ryaw(), 1.25 * oracle_e.Ryaw() + DegToRad(0.02)) << fit_e.Text() << " | oracle " << oracle_e.Text();
  EXPECT_LE(fit_e.Rx(), icp_e.Rx() + 1e-4) << fit_e.Text() << " | ICP " << icp_e.Text();
  EXPECT_LE(fit_e.Ry(), icp_e.Ry() + 1e-4) << fit_e.Text() << " | ICP " << icp_e.Text();
}

// Round legs: the along-circle prior keeps what the ICP's pairs know of the silhouette; the
// result is within 1.25x of the oracle floor too.
TEST(LegFit, RoundLegsReachTheOracleFloorFromTheIcp) {
  const RackModel rack = RoundRack();
  const MultiReferenceIcp icp(BuildReferenceViews(rack, {}), IcpConfig{});
  Errors icp_e, fit_e, oracle_e;
  for (const Trial& t : MakeTrials(rack, RangeNoise(0.010), 0.05, DegToRad(5.0))) {
    const IcpResult r = icp.Refine(t.points, t.init);
    ASSERT_TRUE(r.converged) << "truth " << Text(t.truth);
    icp_e.Add(r.T_sensor_rack, t.truth, rack.YawPeriod());
    fit_e.Add(FitLegs(rack, t.points, r.T_sensor_rack).T_sensor_rack, t.truth, rack.YawPeriod());
    oracle_e.Add(OracleFit(rack, SelectPointsOnLegs(rack, t.points, t.truth), t.truth), t.truth,
                 rack.YawPeriod());
  }
  std::printf("ICP      %s\nleg fit  %s\noracle   %s\n", icp_e.Text().c_str(), fit_e.Text().c_str(),
              oracle_e.Text().c_str());
  EXPECT_LE(fit_e.Rx(), 1.25 * oracle_e.Rx() + 3e-4) << fit_e.Text() << " | oracle " << oracle_e.Text();
  EXPECT_LE(fit_e.Ry(), 1.25 * oracle_e.Ry() + 3e-4) << fit_e.Text() << " | oracle " << oracle_e.Text();
  EXPECT_LE(fit_e.Ryaw(), 1.25 * oracle_e.Ryaw() + DegToRad(0.02)) << fit_e.Text() << " | oracle " << oracle_e.Text();
}

TEST(LegFit, OneLegIsNotEnough) {
  const RackModel rack = SquareRack();
  const Trial t = MakeTrials(rack, NoiseModel::None(), 0.01, DegToRad(1.0), 3)[2];  // under the rack
  Points2 one_leg;  // the points of the leg that has the most
  const Pose2 T_rack_sensor = t.truth.Inverse();
  for (const RackLeg& leg : rack.legs) {
    Points2 these;
    for (const Point2& p : t.points) {
      if (std::abs(SignedDistanceToLeg(leg, T_rack_sensor * p)) < 0.01) these.push_back(p);
    }
    if (these.size() > one_leg.size()) one_leg = these;
  }
  ASSERT_GE(one_leg.size(), 6u);
  const LegFitResult r = FitLegs(rack, one_leg, t.init);
  EXPECT_FALSE(r.applied);
  EXPECT_EQ(r.legs, 1);
  EXPECT_EQ(r.T_sensor_rack.x, t.init.x);
  EXPECT_EQ(r.T_sensor_rack.y, t.init.y);
  EXPECT_EQ(r.T_sensor_rack.yaw, t.init.yaw);
  EXPECT_FALSE(FitLegs(rack, {}, t.init).applied);
}

// A fit that would move the pose further than max_shift is not a polish: the start stands.
TEST(LegFit, AMoveBeyondTheLimitKeepsTheStart) {
  const RackModel rack = SquareRack();
  LegFitConfig config;
  config.max_shift = 0.005;
  for (const Trial& t : MakeTrials(rack, NoiseModel::None(), 0.01, 0.0, 10)) {
    const LegFitResult r = FitLegs(rack, t.points, t.init, config);
    EXPECT_FALSE(r.applied) << "truth " << Text(t.truth);
    EXPECT_EQ(r.T_sensor_rack.x, t.init.x);
    EXPECT_EQ(r.T_sensor_rack.y, t.init.y);
  }
}

// A post 2.2 cm beside a leg and 1 cm nearer the sensor (a neighbouring rack's leg, a
// stanchion): the edge of its face lies within the gate of the leg's corner, but its beams
// pass beside the leg by more than beam_tolerance, so it is not fitted to the leg. Without
// the beam check it pulls the fit towards itself.
TEST(LegFit, APostBesideALegIsNotFitted) {
  const RackModel rack = SquareRack();
  const Pose2 truth(1.2, 0.3, 0.0);
  RaycastScene scene;
  scene.AddRackParts(rack, truth, 0);
  const RackLeg& leg = rack.legs[3];  // (-0.55, -0.45): a front leg
  const Point2 post = truth * Point2(leg.center.x() - 0.01, leg.center.y() - 0.072);
  scene.AddBox(Pose2(post.x(), post.y(), 0.0), 0.025, 0.025);
  std::mt19937_64 rng(3);
  const Points2 points =
      ScanToPoints(SimulateScan(*SensorPreset("tim571"), scene, Pose2(), NoiseModel::None(), rng, 0.0));
  LegFitConfig config;
  config.huber = 0.0;  // the beam check alone
  const LegFitResult r = FitLegs(rack, points, truth, config);
  EXPECT_TRUE(r.applied);
  EXPECT_LT(std::hypot(r.T_sensor_rack.x - truth.x, r.T_sensor_rack.y - truth.y), 2e-4)
      << "got " << Text(r.T_sensor_rack);
  LegFitConfig blind = config;
  blind.beam_tolerance = -1.0;
  const LegFitResult b = FitLegs(rack, points, truth, blind);
  EXPECT_GT(std::hypot(b.T_sensor_rack.x - truth.x, b.T_sensor_rack.y - truth.y), 2e-4)
      << "without the beam check the post should pull the fit: " << Text(b.T_sensor_rack);
  EXPECT_GT(b.points, r.points);
}

}  // namespace
}  // namespace rackdet
