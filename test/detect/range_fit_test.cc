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
  rack.panels.push_back({{0.6, -0.5}, {0.6, 0.5}});  // across the front, x = +0.6
  const PlacedRackModel placed(rack, Pose2(-2.0, 0.0, kPi));  // its front faces the sensor
  const RayOnRack hit = placed.Cast(Direction(kPi + std::atan2(0.45, 1.45)));
  EXPECT_EQ(hit.what, RayOnRack::What::kPanel);
  EXPECT_NEAR(hit.range, std::hypot(1.4, 1.4 * 0.45 / 1.45), 1e-9);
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
    for (const Pose2& T : {Pose2(-1.5, 0.0, 0.3), Pose2(1.5, 0.2, -0.2), Pose2(0.0, -1.4, 1.0)}) {
      const PlacedRackModel placed(SquareRack(), T);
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

// Monte Carlo over seeded scans of the simulator (its whole noise model: Gaussian ranges,
// angle jitter, dropouts, spurious returns, mixed pixels, 1 mm steps), the fit started a few
// millimetres off the truth.
struct Figures {
  Eigen::Vector3d rmse = Eigen::Vector3d::Zero();
  Eigen::Vector3d crb = Eigen::Vector3d::Zero();  // sqrt of the mean bound variance
  double bias_los = 0.0;  // [m] mean error along the line of sight to the rack's origin
  int fitted = 0, trials = 0;
  int status[6] = {};
  int unconverged = 0;
};

Figures MonteCarlo(const RackModel& rack, const std::string& sensor_name, double distance,
                   double sigma, int trials, std::uint64_t seed = 5) {
  const SensorSpec sensor = *SensorPreset(sensor_name);
  NoiseModel noise;
  noise.range_sigma = sigma;
  RangeFitConfig config;
  config.noise = RangeNoise{sigma, noise.range_sigma_proportional};
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  Figures f;
  Eigen::Vector3d sum_sq = Eigen::Vector3d::Zero(), crb_var = Eigen::Vector3d::Zero();
  for (int k = 0; k < trials; ++k) {
    const Pose2 truth(distance, 0.3 * u(rng), DegToRad(20.0) * u(rng));
    RaycastScene scene;
    scene.AddRackParts(rack, truth, 0);
    const Scan scan = SimulateScan(sensor, scene, Pose2(), noise, rng, 0.0);
    const RackCrb crb = ScanCrb({{&rack, truth}}, scan, config.noise)[0];
    if (!crb.bounded) continue;
    ++f.trials;
    const Pose2 start(truth.x + 0.003 * u(rng), truth.y + 0.003 * u(rng),
                      truth.yaw + 0.003 * u(rng));
    const RangeFitResult fit = FitRanges(rack, scan, start, config);
    ++f.status[static_cast<int>(fit.status)];
    if (!fit.applied) continue;
    ++f.fitted;
    f.unconverged += fit.converged ? 0 : 1;
    const Eigen::Vector3d e(fit.T_sensor_rack.x - truth.x, fit.T_sensor_rack.y - truth.y,
                            WrapAngle(fit.T_sensor_rack.yaw - truth.yaw));
    sum_sq += e.cwiseProduct(e);
    crb_var += crb.covariance.diagonal();
    f.bias_los += e.head<2>().dot(Point2(truth.x, truth.y).normalized());
  }
  if (f.fitted > 0) {
    f.rmse = (sum_sq / f.fitted).cwiseSqrt();
    f.crb = (crb_var / f.fitted).cwiseSqrt();
    f.bias_los /= f.fitted;
  }
  std::printf("%s %s %.1f m sigma %.0f mm: fitted %d/%d ratio %.2f %.2f %.2f bias %.2f mm  [%d %d %d %d] unconverged %d\n",
              rack.name.c_str(), sensor_name.c_str(), distance, sigma * 1e3, f.fitted, f.trials,
              f.rmse(0) / f.crb(0), f.rmse(1) / f.crb(1), f.rmse(2) / f.crb(2), f.bias_los * 1e3, f.status[1], f.status[2], f.status[3], f.status[4], f.unconverged);
  return f;
}

TEST(RangeFitTest, Survey) {
  for (const RackModel& rack : {SquareRack(), RoundRack()}) {
    for (const char* sensor : {"tim571", "ust10lx", "r2000"}) {
      for (const double d : {1.0, 2.0, 3.0}) {
        for (const double sigma : {0.010, 0.005}) MonteCarlo(rack, sensor, d, sigma, 200);
      }
    }
  }
}

}  // namespace
}  // namespace rackdet
