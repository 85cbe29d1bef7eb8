// The tracker's own measurement: a known rack's pose from the legs near their predicted
// places, two legs being enough (see tracker.h, FitRackToLegs).
//
// Three steps. (1) Each leg in reach gets the cluster of scan points around the point nearest
// its predicted centre; the cluster's mean pushed half a leg away from the sensor estimates the
// leg's centre (it is the near face's, roughly). (2) The rigid transform taking the model's leg
// centres onto those estimates (least squares; two centres fix it) is the coarse pose: it can
// be a prediction's whole gate away, far beyond the leg fit's 3 cm reach. (3) The leg fit
// (leg_fit.h) polishes it against the legs' exact surfaces, and the Gauss-Newton normal matrix
// of its point-to-surface residuals at the result gives the covariance.
#include <algorithm>
#include <cmath>
#include <limits>
#include <optional>
#include <vector>

#include <Eigen/Dense>

#include "rackdet/detect/leg_fit.h"
#include "rackdet/track/tracker.h"

namespace rackdet {
namespace {

struct LegCentre {
  Point2 model = Point2::Zero();     // in the rack frame
  Point2 measured = Point2::Zero();  // in the sensor frame
  double weight = 0.0;               // points in its cluster
};

// [m] a leg's points lie within this of one another: its size, plus noise.
double ClusterSpan(const RackLeg& leg) { return leg.size * 1.5 + 0.02; }

// The points of the object nearest to `predicted` within `reach`: the nearest point and every
// point within ClusterSpan of it. Returns their mean and count.
std::optional<LegCentre> ClusterAt(const Points2& points, const Point2& predicted,
                                   const RackLeg& leg, double reach) {
  const double reach2 = reach * reach;
  int nearest = -1;
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t k = 0; k < points.size(); ++k) {
    const double d2 = (points[k] - predicted).squaredNorm();
    if (d2 <= reach2 && d2 < best) best = d2, nearest = static_cast<int>(k);
  }
  if (nearest < 0) return std::nullopt;
  const Point2 seed = points[static_cast<std::size_t>(nearest)];
  const double span = ClusterSpan(leg);
  Point2 sum = Point2::Zero();
  int n = 0;
  for (const Point2& p : points) {
    if ((p - seed).squaredNorm() <= span * span) sum += p, ++n;
  }
  LegCentre c;
  const Point2 mean = sum / n;
  const double range = mean.norm();
  // The returns come from the near side: the centre lies about half a leg further out.
  c.measured = range > 0.0 ? Point2(mean * ((range + 0.5 * leg.size) / range)) : mean;
  c.model = leg.center;
  c.weight = n;
  return c;
}

// The rigid transform T (rack to sensor) minimizing sum w |T * model - measured|^2.
Pose2 RigidFit(const std::vector<LegCentre>& c) {
  double w = 0.0;
  Point2 mm = Point2::Zero(), ms = Point2::Zero();
  for (const LegCentre& l : c) w += l.weight, mm += l.weight * l.model, ms += l.weight * l.measured;
  mm /= w;
  ms /= w;
  double sxx = 0.0, sxy = 0.0;  // sum w (a . b), sum w (a x b)
  for (const LegCentre& l : c) {
    const Point2 a = l.model - mm, b = l.measured - ms;
    sxx += l.weight * a.dot(b);
    sxy += l.weight * (a.x() * b.y() - a.y() * b.x());
  }
  const double yaw = std::atan2(sxy, sxx);
  const double cs = std::cos(yaw), sn = std::sin(yaw);
  const Point2 t = ms - Point2(cs * mm.x() - sn * mm.y(), sn * mm.x() + cs * mm.y());
  return {t.x(), t.y(), yaw};
}

}  // namespace

std::optional<LegPoseFit> LegPoseCovariance(const RackModel& rack, const Points2& points_sensor,
                                            const Pose2& pose, int min_legs, double sigma_floor) {
  const double max_distance = LegFitConfig{}.max_distance;
  // The covariance: J^T J of the point-to-surface residuals at the pose.
  const double c = std::cos(pose.yaw), s = std::sin(pose.yaw);
  Point2 reach = Point2::Zero();  // [m] the legs' extent plus the distance, in the rack frame
  for (const RackLeg& leg : rack.legs) {
    reach.x() = std::max(reach.x(), std::abs(leg.center.x()) + 0.5 * leg.size + max_distance);
    reach.y() = std::max(reach.y(), std::abs(leg.center.y()) + 0.5 * leg.size + max_distance);
  }
  Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
  double sum2 = 0.0;
  int n = 0;
  std::vector<int> leg_points(rack.legs.size(), 0);
  for (const Point2& p : points_sensor) {
    const Point2 dp = p - Point2(pose.x, pose.y);
    const Point2 q(c * dp.x() + s * dp.y(), -s * dp.x() + c * dp.y());  // R^T (p - t)
    if (std::abs(q.x()) > reach.x() || std::abs(q.y()) > reach.y()) continue;
    int best = -1;
    double best_d = max_distance;
    Point2 g = Point2::Zero();
    for (std::size_t i = 0; i < rack.legs.size(); ++i) {
      Point2 gi;
      const double d = SignedDistanceToLeg(rack.legs[i], q, &gi);
      if (std::abs(d) <= std::abs(best_d)) best = static_cast<int>(i), best_d = d, g = gi;
    }
    if (best < 0) continue;
    // q = R^T (p - t): dq/dt = -R^T, dq/dyaw = dR^T/dyaw (p - t).
    const Point2 gx(-(c * g.x() - s * g.y()), -(s * g.x() + c * g.y()));  // -R g
    const Point2 dq_dyaw(-s * dp.x() + c * dp.y(), -c * dp.x() - s * dp.y());
    const Eigen::Vector3d J(gx.x(), gx.y(), g.dot(dq_dyaw));
    JtJ += J * J.transpose();
    sum2 += best_d * best_d;
    ++n;
    ++leg_points[static_cast<std::size_t>(best)];
  }
  const int legs = static_cast<int>(std::count_if(leg_points.begin(), leg_points.end(),
                                                  [](int k) { return k > 0; }));
  if (n < 6 || legs < min_legs) return std::nullopt;
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(JtJ);
  // A direction the points do not constrain (one leg's arc seen end-on) is no measurement.
  if (!(eig.eigenvalues()(0) > 1e-6 * eig.eigenvalues()(2)) || !(eig.eigenvalues()(0) > 0.0)) {
    return std::nullopt;
  }
  LegPoseFit out;
  out.T_sensor_rack = pose;
  out.points = n;
  out.legs = legs;
  out.rms = std::sqrt(sum2 / n);
  const double sigma = std::max(out.rms, sigma_floor);
  out.covariance = sigma * sigma * JtJ.inverse();
  return out;
}

std::optional<LegPoseFit> FitRackToLegs(const RackModel& rack, const Points2& points_sensor,
                                        const Pose2& T_sensor_rack_prior, int min_legs,
                                        double max_shift, double max_rotation,
                                        double sigma_floor, LegPoseFitScratch* scratch) {
  LegPoseFitScratch own;
  LegPoseFitScratch& s = scratch ? *scratch : own;
  // The leg fit of step (3): all legs with points, no along-circle prior (there is no ICP
  // pose to keep), within a few centimetres of the coarse pose.
  LegFitConfig config;
  config.min_legs = std::max(min_legs, 2);
  config.round_leg_prior = 0.0;
  config.max_shift = 0.05;
  config.max_rotation = 0.08;
  config.rounds = 2;                 // the coarse pose is close: two associations settle it
  config.solver.max_iterations = 10;

  // Only the points near the prior's rack can take part; they are picked once, in order (the
  // sums below see the same points in the same order, so every result is the same bits).
  // With r = the legs' reach from the rack origin and c = a cluster's reach from a predicted
  // leg centre: a cluster lies within r + c of the prior's origin, the coarse pose's origin
  // within 2 (r + c) (a rigid fit of cluster means onto the model's legs), the leg fit's
  // points within its extent r + max_distance + max_shift of that, and the covariance's
  // within r + max_distance of a pose within max_shift of the prior.
  double legs_reach = 0.0, cluster = 0.0;
  for (const RackLeg& leg : rack.legs) {
    legs_reach = std::max(legs_reach, leg.center.norm() + 0.75 * leg.size);  // FitLegs' extent
    cluster = std::max(cluster, max_shift + leg.size + ClusterSpan(leg));  // ClusterAt's reach
  }
  const double radius =
      std::max(3.0 * legs_reach + 2.0 * cluster + config.max_distance + config.max_shift,
               legs_reach + config.max_distance + max_shift) +
      0.1;
  s.near.clear();
  s.near.reserve(points_sensor.size());
  const Point2 origin(T_sensor_rack_prior.x, T_sensor_rack_prior.y);
  for (const Point2& p : points_sensor) {
    if ((p - origin).squaredNorm() <= radius * radius) s.near.push_back(p);
  }
  const Points2& points = s.near;
  // (1) Leg centres near their predicted places; a leg hidden or out of view has no cluster.
  std::vector<LegCentre> centres;
  centres.reserve(rack.legs.size());
  for (const RackLeg& leg : rack.legs) {
    const Point2 predicted = T_sensor_rack_prior * leg.center;
    if (auto c = ClusterAt(points, predicted, leg, max_shift + leg.size)) {
      centres.push_back(*c);
    }
  }
  if (static_cast<int>(centres.size()) < std::max(min_legs, 2)) return std::nullopt;
  // Two model legs claiming one cluster (a prediction half a leg spacing off) is no fit.
  for (std::size_t i = 0; i < centres.size(); ++i) {
    for (std::size_t j = i + 1; j < centres.size(); ++j) {
      if ((centres[i].measured - centres[j].measured).norm() < 0.5 * (centres[i].model - centres[j].model).norm()) {
        return std::nullopt;
      }
    }
  }
  // (2) The coarse pose; the prior resolves the symmetric alternatives by construction.
  const Pose2 coarse = RigidFit(centres);

  // (3) The leg fit's polish (config above).
  const LegFitResult fit = FitLegs(rack, points, coarse, config, &s.leg_fit);
  const Pose2 pose = fit.applied ? fit.T_sensor_rack : coarse;
  if (std::hypot(pose.x - T_sensor_rack_prior.x, pose.y - T_sensor_rack_prior.y) > max_shift ||
      std::abs(AngleDiff(pose.yaw, T_sensor_rack_prior.yaw, rack.YawPeriod())) > max_rotation) {
    return std::nullopt;
  }

  return LegPoseCovariance(rack, points, pose, std::max(min_legs, 2), sigma_floor);
}

}  // namespace rackdet
