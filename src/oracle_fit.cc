// The oracle floor: exact point-to-leg least squares (see oracle_fit.h).
#include "rackdet/oracle_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <Eigen/Dense>

namespace rackdet {
namespace {

double SignOf(double v) { return v < 0.0 ? -1.0 : 1.0; }

}  // namespace

double SignedDistanceToLeg(const RackLeg& leg, const Point2& p_rack, Point2* gradient) {
  const Point2 d = p_rack - leg.center;
  const double half = 0.5 * leg.size;
  if (leg.shape == RackLeg::Shape::kRound) {
    const double n = d.norm();
    if (gradient) *gradient = n > 0.0 ? Point2(d / n) : Point2(1.0, 0.0);
    return n - half;
  }
  // Square aligned with the rack axes.
  const double ax = std::abs(d.x()) - half;
  const double ay = std::abs(d.y()) - half;
  if (ax > 0.0 || ay > 0.0) {
    const Point2 o(std::max(ax, 0.0) * SignOf(d.x()), std::max(ay, 0.0) * SignOf(d.y()));
    const double dist = o.norm();
    if (gradient) *gradient = o / dist;
    return dist;
  }
  if (gradient) *gradient = ax > ay ? Point2(SignOf(d.x()), 0.0) : Point2(0.0, SignOf(d.y()));
  return std::max(ax, ay);
}

double DistanceToLegs(const RackModel& rack, const Point2& p_rack) {
  double best = std::numeric_limits<double>::infinity();
  for (const RackLeg& leg : rack.legs) {
    best = std::min(best, std::abs(SignedDistanceToLeg(leg, p_rack)));
  }
  return best;
}

Points2 SelectPointsOnLegs(const RackModel& rack, const Points2& points_sensor,
                           const Pose2& T_sensor_rack_truth, double max_distance) {
  const Pose2 T_rack_sensor = T_sensor_rack_truth.Inverse();
  Points2 on_legs;
  for (const Point2& p_sensor : points_sensor) {
    if (DistanceToLegs(rack, T_rack_sensor * p_sensor) <= max_distance) {
      on_legs.push_back(p_sensor);
    }
  }
  return on_legs;
}

Pose2 OracleFit(const RackModel& rack, const Points2& points_sensor_on_legs,
                const Pose2& T_sensor_rack_truth, const OracleFitConfig& config) {
  if (points_sensor_on_legs.size() < 3 || rack.legs.empty()) return T_sensor_rack_truth;

  // Unknown: T_rack_sensor = (t, theta); each point's residual is its signed distance to
  // the nearest leg surface, q = R(theta) p + t.
  Pose2 T_rack_sensor = T_sensor_rack_truth.Inverse();
  const auto evaluate = [&](const Pose2& T, Eigen::Matrix3d* JtJ, Eigen::Vector3d* Jtr) {
    double cost = 0.0;
    if (JtJ) JtJ->setZero();
    if (Jtr) Jtr->setZero();
    for (const Point2& p : points_sensor_on_legs) {
      const Point2 q = T * p;
      double best = std::numeric_limits<double>::infinity();
      Point2 grad = Point2::Zero();
      for (const RackLeg& leg : rack.legs) {
        Point2 g;
        const double sd = SignedDistanceToLeg(leg, q, &g);
        if (std::abs(sd) < std::abs(best)) {
          best = sd;
          grad = g;
        }
      }
      cost += best * best;
      if (JtJ) {
        // dq/dtheta = perp(q - t) = perp(R p).
        const Point2 Rp = q - Point2(T.x, T.y);
        const Eigen::Vector3d J(grad.x(), grad.y(), grad.x() * -Rp.y() + grad.y() * Rp.x());
        *JtJ += J * J.transpose();
        *Jtr += J * best;
      }
    }
    return cost;
  };

  double lambda = 1e-6;
  Eigen::Matrix3d JtJ;
  Eigen::Vector3d Jtr;
  double cost = evaluate(T_rack_sensor, &JtJ, &Jtr);
  for (int it = 0; it < config.max_iterations; ++it) {
    Eigen::Matrix3d A = JtJ;
    A.diagonal() += lambda * (JtJ.diagonal().array() + 1e-12).matrix();
    const Eigen::Vector3d step = A.ldlt().solve(-Jtr);
    if (!step.allFinite()) break;
    const Pose2 candidate(T_rack_sensor.x + step.x(), T_rack_sensor.y + step.y(),
                          WrapAngle(T_rack_sensor.yaw + step.z()));
    const double candidate_cost = evaluate(candidate, nullptr, nullptr);
    if (candidate_cost <= cost) {
      T_rack_sensor = candidate;
      cost = evaluate(T_rack_sensor, &JtJ, &Jtr);
      lambda = std::max(lambda * 0.1, 1e-12);
      if (step.lpNorm<Eigen::Infinity>() < config.step_tolerance) break;
    } else {
      lambda *= 10.0;
      if (lambda > 1e8) break;
    }
  }
  return T_rack_sensor.Inverse();
}

}  // namespace rackdet
