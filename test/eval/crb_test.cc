#include "rackdet/eval/crb.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "rackdet/sim/simulator.h"
#include "support/test_racks.h"

namespace rackdet {
namespace {

using testing::RoundRack;
using testing::SquareRack;

// A TiM571's beams (sensor frame) with no recorded ranges: the gate cannot be used.
Scan SensorBeams(const std::string& name) {
  const SensorSpec s = *SensorPreset(name);
  Scan scan;
  scan.angle_min = s.angle_min;
  scan.angle_increment = s.angle_increment;
  scan.range_min = s.range_min;
  scan.range_max = s.range_max;
  scan.ranges.assign(static_cast<std::size_t>(s.beam_count),
                     std::numeric_limits<float>::quiet_NaN());
  return scan;
}

Scan Tim571Beams() { return SensorBeams("tim571"); }

CrbConfig NoGate() {
  CrbConfig c;
  c.measured_gate_sigmas = 0.0;
  return c;
}

std::vector<double> AnglesOf(const Scan& scan, const std::vector<int>& beams) {
  std::vector<double> a;
  for (const int i : beams) a.push_back(scan.Angle(static_cast<std::size_t>(i)));
  return a;
}

Pose2 Moved(const Pose2& p, int k, double by) {
  Pose2 q = p;
  (k == 0 ? q.x : k == 1 ? q.y : q.yaw) += by;
  return q;
}

// The analytic gradient against central differences of the exact ray cast, on every beam
// that counts (they keep clear of edges, so a small step stays on the same surface).
void ExpectGradientMatchesFiniteDifferences(const RackModel& rack, const Pose2& T) {
  const Scan scan = Tim571Beams();
  const std::vector<RackCrb> crb = ScanCrb({{&rack, T}}, scan, RangeNoise{}, NoGate());
  ASSERT_GE(crb[0].beams, 6);
  const std::vector<double> angles = AnglesOf(scan, crb[0].beam_index);
  const std::vector<BeamHit> at = CastBeamsAtRack(rack, T, angles);
  constexpr double kStep = 1e-6;
  for (int k = 0; k < 3; ++k) {
    const std::vector<BeamHit> plus = CastBeamsAtRack(rack, Moved(T, k, kStep), angles);
    const std::vector<BeamHit> minus = CastBeamsAtRack(rack, Moved(T, k, -kStep), angles);
    for (std::size_t i = 0; i < angles.size(); ++i) {
      ASSERT_TRUE(at[i].hit && plus[i].hit && minus[i].hit);
      ASSERT_EQ(plus[i].primitive, at[i].primitive);
      ASSERT_EQ(minus[i].primitive, at[i].primitive);
      const double numeric = (plus[i].range - minus[i].range) / (2 * kStep);
      EXPECT_NEAR(at[i].gradient(k), numeric, 1e-6 * (1.0 + std::abs(numeric)))
          << "component " << k << ", beam " << crb[0].beam_index[i];
    }
  }
}

TEST(CrbTest, SquareLegFaceGradientIsTheRayCastsDerivative) {
  ExpectGradientMatchesFiniteDifferences(SquareRack(), Pose2(1.9, 0.35, DegToRad(25.0)));
}

TEST(CrbTest, RoundLegGradientIsTheRayCastsDerivative) {
  ExpectGradientMatchesFiniteDifferences(RoundRack(), Pose2(1.6, -0.4, DegToRad(-35.0)));
}

TEST(CrbTest, InformationSumsTheCountedBeamsAndFollowsTheNoiseModel) {
  const RackModel rack = SquareRack();
  const Pose2 T(2.0, 0.2, DegToRad(15.0));
  const Scan scan = Tim571Beams();
  const RangeNoise noise{0.01, 0.002};
  const RackCrb crb = ScanCrb({{&rack, T}}, scan, noise, NoGate())[0];
  ASSERT_TRUE(crb.bounded);
  const std::vector<BeamHit> hits = CastBeamsAtRack(rack, T, AnglesOf(scan, crb.beam_index));
  Eigen::Matrix3d J = Eigen::Matrix3d::Zero();
  for (const BeamHit& h : hits) {
    EXPECT_LE(h.incidence, CrbConfig{}.max_incidence);
    const double s = std::hypot(0.01, 0.002 * h.range);
    J += h.gradient * h.gradient.transpose() / (s * s);
  }
  EXPECT_TRUE(crb.information.isApprox(J, 1e-12));
  EXPECT_TRUE((crb.covariance * crb.information).isApprox(Eigen::Matrix3d::Identity(), 1e-9));
  // Twice the noise, half the information: the bound's standard deviations double.
  const RackCrb twice = ScanCrb({{&rack, T}}, scan, RangeNoise{0.02, 0.004}, NoGate())[0];
  EXPECT_NEAR(std::sqrt(twice.covariance(0, 0)), 2 * std::sqrt(crb.covariance(0, 0)), 1e-12);
  EXPECT_EQ(twice.beam_index, crb.beam_index);
  EXPECT_NEAR(RangeNoise{}.Sigma(2.0), std::hypot(0.010, 0.004), 1e-15);
}

TEST(CrbTest, EdgeAndGrazingBeamsAreSkipped) {
  const RackModel rack = SquareRack();
  const Pose2 T(2.0, 0.2, DegToRad(15.0));
  const Scan scan = Tim571Beams();
  const RackCrb crb = ScanCrb({{&rack, T}}, scan, RangeNoise{}, NoGate())[0];
  std::vector<double> all;
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) all.push_back(scan.Angle(i));
  const std::vector<BeamHit> hits = CastBeamsAtRack(rack, T, all);
  int on_legs = 0;
  for (const BeamHit& h : hits) on_legs += h.hit;
  EXPECT_LT(crb.beams, on_legs);
  // A wider margin at the faces' ends, a smaller angle to the normal: fewer beams, each
  // within the limits.
  CrbConfig wide = NoGate();
  wide.edge_margin = 0.01;
  EXPECT_LT(ScanCrb({{&rack, T}}, scan, RangeNoise{}, wide)[0].beams, crb.beams);
  CrbConfig strict = NoGate();
  strict.max_incidence = DegToRad(30.0);
  const RackCrb steep = ScanCrb({{&rack, T}}, scan, RangeNoise{}, strict)[0];
  EXPECT_LT(steep.beams, crb.beams);
  for (const int i : steep.beam_index) {
    EXPECT_LE(hits[static_cast<std::size_t>(i)].incidence, DegToRad(30.0));
  }
  // The hits on the faces keep clear of the corners: in the leg's frame, 2 mm from them.
  for (const int i : crb.beam_index) {
    const BeamHit& h = hits[static_cast<std::size_t>(i)];
    const Point2 p = T.Inverse() * Point2(h.range * std::cos(all[static_cast<std::size_t>(i)]),
                                          h.range * std::sin(all[static_cast<std::size_t>(i)]));
    const Point2 q = p - rack.legs[static_cast<std::size_t>(h.leg)].center;
    const double along = std::min(std::abs(q.x()), std::abs(q.y()));  // along its face
    EXPECT_LE(along, 0.025 - 0.002 + 1e-9) << "beam " << i;
  }
}

TEST(CrbTest, TooLittleToBoundIsNoBound) {
  // One round leg: its centre is all the ranges tell, yaw is free.
  RackModel one = RoundRack();
  one.legs.resize(1);
  const Scan scan = Tim571Beams();
  const RackCrb single = ScanCrb({{&one, Pose2(1.5, 0.0, 0.3)}}, scan, RangeNoise{}, NoGate())[0];
  EXPECT_GE(single.beams, 3);
  EXPECT_FALSE(single.bounded);
  EXPECT_EQ(single.covariance, Eigen::Matrix3d::Zero());
  // Behind the sensor's field of view: no beam.
  const RackCrb behind = ScanCrb({{&one, Pose2(-2.0, 0.0, 0.0)}}, scan, RangeNoise{}, NoGate())[0];
  EXPECT_EQ(behind.beams, 0);
  EXPECT_FALSE(behind.bounded);
  // Far away, few beams: a bound wider than half a leg is outside its model.
  const RackModel four = RoundRack();
  const RackCrb far = ScanCrb({{&four, Pose2(8.0, 0.0, 0.3)}}, scan, RangeNoise{}, NoGate())[0];
  EXPECT_GE(far.beams, 3);
  EXPECT_FALSE(far.bounded);
  CrbConfig loose = NoGate();
  loose.max_spread = 1e9;
  EXPECT_TRUE(ScanCrb({{&four, Pose2(8.0, 0.0, 0.3)}}, scan, RangeNoise{}, loose)[0].bounded);
  EXPECT_FALSE(CrbFromInformation(Eigen::Matrix3d::Identity(), 2).bounded);
  EXPECT_TRUE(CrbFromInformation(Eigen::Matrix3d::Identity(), 3).bounded);
}

TEST(CrbTest, AnotherRackInFrontHidesLegsAndTheGateDropsWhatTheRecordingDoesNotSee) {
  const RackModel rack = SquareRack();
  const Pose2 far(3.0, 0.0, 0.0), near(1.75, 0.6704, 0.0);  // a leg of near's hides far's
  const Scan scan = Tim571Beams();
  const RackCrb alone = ScanCrb({{&rack, far}}, scan, RangeNoise{}, NoGate())[0];
  const std::vector<RackCrb> both =
      ScanCrb({{&rack, far}, {&rack, near}}, scan, RangeNoise{}, NoGate());
  EXPECT_LT(both[0].beams, alone.beams);
  EXPECT_GT(both[1].beams, 0);
  // The recorded ranges: exact, except some of the rack's beams that hit something nearer
  // (a person) or returned nothing.
  RaycastScene world;
  world.AddRack(rack, far, 0);
  Scan recorded = SimulateScanExact(*SensorPreset("tim571"), world, Pose2());
  CrbConfig gate;
  ASSERT_EQ(ScanCrb({{&rack, far}}, recorded, RangeNoise{}, gate)[0].beam_index, alone.beam_index);
  recorded.ranges[static_cast<std::size_t>(alone.beam_index[0])] = 1.0f;
  recorded.ranges[static_cast<std::size_t>(alone.beam_index[1])] =
      std::numeric_limits<float>::infinity();
  const RackCrb gated = ScanCrb({{&rack, far}}, recorded, RangeNoise{}, gate)[0];
  EXPECT_EQ(gated.beams, alone.beams - 2);
}

// The Monte-Carlo check: least squares (Levenberg-Marquardt, i.e. damped Gauss-Newton)
// on Gaussian ranges at the truth
// reaches the bound. Each beam keeps the surface it hit at the truth (the bound's model: a
// smooth range function per beam), a square leg's face as its line, a round leg as its circle.
struct TiedBeam {
  Point2 dir;  // sensor frame
  bool round = false;
  Point2 in_rack = Point2::Zero();         // round: the leg's centre; square: the hit point
  Point2 normal_in_rack = Point2::Zero();  // square: the face's normal
  double radius = 0.0;
};

// Range and gradient of a tied beam with the rack at T.
double TiedRange(const TiedBeam& b, const Pose2& T, Eigen::Vector3d* gradient) {
  const Point2 origin(T.x, T.y);
  const Point2 q = T * b.in_rack;
  Point2 n, hit;
  double range;
  if (b.round) {
    const double along = b.dir.dot(q);
    const double disc = along * along - (q.squaredNorm() - b.radius * b.radius);
    if (disc < 0.0) return std::numeric_limits<double>::infinity();  // misses the leg
    range = along - std::sqrt(disc);
    hit = range * b.dir;
    n = (hit - q).normalized();
  } else {
    const double c = std::cos(T.yaw), s = std::sin(T.yaw);
    n = Point2(c * b.normal_in_rack.x() - s * b.normal_in_rack.y(),
               s * b.normal_in_rack.x() + c * b.normal_in_rack.y());
    range = n.dot(q) / n.dot(b.dir);
    hit = range * b.dir;
  }
  const Point2 arm = hit - origin;
  *gradient = Eigen::Vector3d(n.x(), n.y(), -n.x() * arm.y() + n.y() * arm.x()) / n.dot(b.dir);
  return range;
}

struct MonteCarlo {
  Eigen::Vector3d crb_std, fit_std;
};

MonteCarlo RunMonteCarlo(const RackModel& rack, const Pose2& truth, int trials,
                         const std::string& sensor = "tim571", const RangeNoise& noise = {}) {
  const Scan scan = SensorBeams(sensor);
  const RackCrb crb = ScanCrb({{&rack, truth}}, scan, noise, NoGate())[0];
  EXPECT_TRUE(crb.bounded);
  const std::vector<double> angles = AnglesOf(scan, crb.beam_index);
  const std::vector<BeamHit> exact = CastBeamsAtRack(rack, truth, angles);
  std::vector<TiedBeam> beams;
  for (std::size_t i = 0; i < exact.size(); ++i) {
    const RackLeg& leg = rack.legs[static_cast<std::size_t>(exact[i].leg)];
    TiedBeam b;
    b.dir = Point2(std::cos(angles[i]), std::sin(angles[i]));
    b.round = leg.shape == RackLeg::Shape::kRound;
    b.radius = leg.size / 2;
    const Pose2 T_rack_sensor = truth.Inverse();
    if (b.round) {
      b.in_rack = leg.center;
    } else {
      b.in_rack = T_rack_sensor * Point2(exact[i].range * b.dir);
      // The face's normal faces the ray: opposite the gradient's (x, y).
      const Point2 n = -exact[i].gradient.head<2>().normalized();
      const double c = std::cos(-truth.yaw), s = std::sin(-truth.yaw);
      b.normal_in_rack = Point2(c * n.x() - s * n.y(), s * n.x() + c * n.y());
    }
    beams.push_back(b);
  }
  std::mt19937_64 rng(20261218);
  std::normal_distribution<double> normal;  // fine here: no output depends on its algorithm
  Eigen::Vector3d sum_sq = Eigen::Vector3d::Zero();
  for (int trial = 0; trial < trials; ++trial) {
    std::vector<double> ranges, sigmas;
    for (const BeamHit& h : exact) {
      sigmas.push_back(noise.Sigma(h.range));
      ranges.push_back(h.range + sigmas.back() * normal(rng));
    }
    // Levenberg-Marquardt: a step that misses a round leg or raises the cost is refused.
    const auto cost = [&](const Pose2& p, Eigen::Matrix3d* A, Eigen::Vector3d* b) {
      double c = 0.0;
      A->setZero();
      b->setZero();
      for (std::size_t i = 0; i < beams.size(); ++i) {
        Eigen::Vector3d g;
        const double h = TiedRange(beams[i], p, &g);
        if (!std::isfinite(h) || !g.allFinite()) return std::numeric_limits<double>::infinity();
        const double w = 1.0 / (sigmas[i] * sigmas[i]);
        *A += w * g * g.transpose();
        *b += w * g * (ranges[i] - h);
        c += w * (ranges[i] - h) * (ranges[i] - h);
      }
      return c;
    };
    Pose2 pose = truth;
    Eigen::Matrix3d A;
    Eigen::Vector3d b;
    double c = cost(pose, &A, &b), lambda = 1e-3;
    for (int iteration = 0; iteration < 100 && lambda < 1e12; ++iteration) {
      Eigen::Matrix3d damped = A;
      damped.diagonal() *= 1.0 + lambda;
      const Eigen::Vector3d step = damped.ldlt().solve(b);
      const Pose2 next(pose.x + step(0), pose.y + step(1), pose.yaw + step(2));
      Eigen::Matrix3d A_next;
      Eigen::Vector3d b_next;
      const double c_next = cost(next, &A_next, &b_next);
      if (!(c_next <= c)) {
        lambda *= 10.0;
        continue;
      }
      const bool done = c - c_next < 1e-12 * c;
      pose = next, c = c_next, A = A_next, b = b_next, lambda = std::max(1e-9, lambda / 10.0);
      if (done) break;
    }
    const Eigen::Vector3d e(pose.x - truth.x, pose.y - truth.y, pose.yaw - truth.yaw);
    sum_sq += e.cwiseProduct(e);
  }
  return {crb.covariance.diagonal().cwiseSqrt(), (sum_sq / trials).cwiseSqrt()};
}

void ExpectWithin15Percent(const MonteCarlo& mc) {
  for (int k = 0; k < 3; ++k) {
    EXPECT_NEAR(mc.fit_std(k) / mc.crb_std(k), 1.0, 0.15)
        << "component " << k << ": fit " << mc.fit_std(k) << ", bound " << mc.crb_std(k);
  }
}

// The simulator's noise (10 mm + 0.2 % of range) at 2 m: every component within 15 %.
TEST(CrbTest, LeastSquaresOnGaussianRangesReachesTheBoundSquareLegs) {
  ExpectWithin15Percent(RunMonteCarlo(SquareRack(), Pose2(2.0, 0.25, DegToRad(20.0)), 1000));
}

// Round legs at 2 m get one or two beams each (a TiM571's beams are 11.6 mm apart there, the
// legs 40 mm wide): the bound holds where the pose's spread is small against the leg's
// radius, here at 3 mm + 0.05 % of range.
TEST(CrbTest, LeastSquaresOnGaussianRangesReachesTheBoundRoundLegs) {
  ExpectWithin15Percent(RunMonteCarlo(RoundRack(), Pose2(2.0, -0.15, DegToRad(20.0)), 1000,
                                      "tim571", RangeNoise{0.003, 0.0005}));
}

// At the simulator's noise the bound's y spread of round legs at 2 m (6 mm) is no longer small
// against the leg's radius, and a fit does better than the bound in y: that each beam hit its
// leg is knowledge the ranges' Gaussian model does not hold. The bound is then a target, not
// a floor (README, "Accuracy and speed").
TEST(CrbTest, RoundLegsAtTheSimulatorsNoiseBeatTheBoundInY) {
  const MonteCarlo mc = RunMonteCarlo(RoundRack(), Pose2(2.0, -0.15, DegToRad(20.0)), 1000);
  EXPECT_NEAR(mc.fit_std(0) / mc.crb_std(0), 1.0, 0.15);
  EXPECT_LT(mc.fit_std(1) / mc.crb_std(1), 0.85);
}

}  // namespace
}  // namespace rackdet
