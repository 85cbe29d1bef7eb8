// The oracle floor: exact point-to-leg least squares (see oracle_fit.h).
#include "rackdet/oracle_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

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

namespace {

// What a point is fitted to, chosen once at the truth: a square leg's face as a line (normal n
// through `on`), or a round leg's circle.
struct Target {
  bool circle = false;
  Point2 center = Point2::Zero();  // circle
  double radius = 0.0;
  Point2 normal = Point2::Zero();  // face line
  Point2 on = Point2::Zero();
};

double Cross(const Point2& a, const Point2& b) { return a.x() * b.y() - a.y() * b.x(); }

// The face of a square leg the beam from `sensor` through `q` came from (rack frame, at the
// truth): the first facing face the ray crosses, else the facing face nearest to q.
Target FaceOf(const RackLeg& leg, const Point2& sensor, const Point2& q) {
  const double h = 0.5 * leg.size;
  const Point2 normals[4] = {{1, 0}, {0, 1}, {-1, 0}, {0, -1}};
  const Point2 dir = (q - sensor).normalized();
  Target best, nearest;
  double best_t = std::numeric_limits<double>::infinity();
  double nearest_d = std::numeric_limits<double>::infinity();
  for (const Point2& n : normals) {
    const Point2 mid = leg.center + h * n;
    if (n.dot(sensor - mid) <= 0.0) continue;  // seen from behind: cannot be the source
    const Point2 along(-n.y(), n.x());
    const Point2 a = mid - h * along, b = mid + h * along;
    Target face;
    face.normal = n;
    face.on = mid;
    const double denom = Cross(dir, b - a);
    if (std::abs(denom) > 1e-12) {
      const double t = Cross(a - sensor, b - a) / denom;
      const double u = Cross(a - sensor, dir) / denom;
      if (t > 0.0 && u >= -1e-9 && u <= 1.0 + 1e-9 && t < best_t) best_t = t, best = face;
    }
    const double s = std::clamp((q - a).dot(b - a) / (b - a).squaredNorm(), 0.0, 1.0);
    const double d = (q - (a + s * (b - a))).norm();
    if (d < nearest_d) nearest_d = d, nearest = face;
  }
  return best_t < std::numeric_limits<double>::infinity() ? best : nearest;
}

}  // namespace

Pose2 OracleFit(const RackModel& rack, const Points2& points_sensor_on_legs,
                const Pose2& T_sensor_rack_truth, const OracleFitConfig& config) {
  if (points_sensor_on_legs.size() < 3 || rack.legs.empty()) return T_sensor_rack_truth;

  // Each point is tied, at the truth, to its nearest leg and, on a square leg, to the face its
  // beam hit. Fitting a square face by the distance to the whole square boundary would be
  // biased: a point that noise pushes inside near a corner measures to the adjacent face, so
  // inward errors count less than outward ones (-2.4 mm on x with 10 mm noise on 5 cm legs).
  const Pose2 T_rack_sensor_truth = T_sensor_rack_truth.Inverse();
  const Point2 sensor_rack = T_rack_sensor_truth * Point2(0.0, 0.0);
  std::vector<Target> targets;
  targets.reserve(points_sensor_on_legs.size());
  for (const Point2& p : points_sensor_on_legs) {
    const Point2 q = T_rack_sensor_truth * p;
    const RackLeg* leg = &rack.legs.front();
    double best = std::numeric_limits<double>::infinity();
    for (const RackLeg& l : rack.legs) {
      const double d = std::abs(SignedDistanceToLeg(l, q));
      if (d < best) best = d, leg = &l;
    }
    Target t;
    if (leg->shape == RackLeg::Shape::kRound) {
      t.circle = true;
      t.center = leg->center;
      t.radius = 0.5 * leg->size;
    } else {
      t = FaceOf(*leg, sensor_rack, q);
    }
    targets.push_back(t);
  }

  // Unknown: T_rack_sensor = (t, theta), q = R(theta) p + t; residual: signed distance of q
  // to its target.
  Pose2 T_rack_sensor = T_rack_sensor_truth;
  const auto evaluate = [&](const Pose2& T, Eigen::Matrix3d* JtJ, Eigen::Vector3d* Jtr) {
    double cost = 0.0;
    if (JtJ) JtJ->setZero();
    if (Jtr) Jtr->setZero();
    for (std::size_t i = 0; i < points_sensor_on_legs.size(); ++i) {
      const Point2 q = T * points_sensor_on_legs[i];
      const Target& t = targets[i];
      double r;
      Point2 grad;
      if (t.circle) {
        const Point2 d = q - t.center;
        const double n = d.norm();
        grad = n > 0.0 ? Point2(d / n) : Point2(1.0, 0.0);
        r = n - t.radius;
      } else {
        grad = t.normal;
        r = t.normal.dot(q - t.on);
      }
      cost += r * r;
      if (JtJ) {
        // dq/dtheta = perp(q - t) = perp(R p).
        const Point2 Rp = q - Point2(T.x, T.y);
        const Eigen::Vector3d J(grad.x(), grad.y(), grad.x() * -Rp.y() + grad.y() * Rp.x());
        *JtJ += J * J.transpose();
        *Jtr += J * r;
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
