// Multi-reference ICP, eqs. (7)-(9) (see icp.h for the method and its contract).
#include "rackdet/detect/icp.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <utility>

#include <Eigen/Dense>

namespace rackdet {
namespace {

struct Pair {
  Point2 q;  // scan point in the current rack-frame estimate
  int ref;   // its nearest reference point
  double distance;  // [m]
};

// Closed-form SE(2) least squares of eq. (7): the transform D minimizing
// sum |D * q_i - r_i|^2 (centroids, then the angle of the cross-covariance).
Pose2 AlignPairs(const std::vector<Pair>& pairs, const Points2& ref) {
  Point2 mq = Point2::Zero(), mr = Point2::Zero();
  for (const Pair& p : pairs) {
    mq += p.q;
    mr += ref[p.ref];
  }
  const double n = static_cast<double>(pairs.size());
  mq /= n;
  mr /= n;
  double dot = 0.0, cross = 0.0;
  for (const Pair& p : pairs) {
    const Point2 a = p.q - mq, b = ref[p.ref] - mr;
    dot += a.x() * b.x() + a.y() * b.y();
    cross += a.x() * b.y() - a.y() * b.x();
  }
  const double yaw = std::atan2(cross, dot);
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {mr.x() - (c * mq.x() - s * mq.y()), mr.y() - (s * mq.x() + c * mq.y()), yaw};
}

// Robust sigma of unsigned distances: 1.4826 x median (the median of a half-normal is
// 0.6745 sigma).
double RobustSigma(std::vector<double> d) {
  if (d.empty()) return 0.0;
  const auto mid = d.begin() + static_cast<std::ptrdiff_t>(d.size() / 2);
  std::nth_element(d.begin(), mid, d.end());
  return 1.4826 * *mid;
}

// All points paired with their nearest reference point under T_rack_init.
std::vector<Pair> Associate(const KdTree2& tree, const Points2& points_init,
                            const Pose2& T_rack_init) {
  std::vector<Pair> pairs;
  pairs.reserve(points_init.size());
  for (const Point2& p : points_init) {
    const Point2 q = T_rack_init * p;
    const KdTree2::Neighbor nn = tree.Nearest(q);
    pairs.push_back({q, nn.index, std::sqrt(nn.squared_distance)});
  }
  return pairs;
}

// The pairs an iteration uses: within the gate and, with `normals`, only reference points
// whose surface faces the sensor: a LiDAR cannot see a face from behind, so such a pair is a
// mismatch (the front arc of a round leg against a back arc, a wall behind the rack against
// the legs' back faces).
std::vector<Pair> Select(const std::vector<Pair>& pairs, double max_distance,
                         const Points2* normals, const Point2& sensor_rack) {
  std::vector<Pair> kept;
  kept.reserve(pairs.size());
  for (const Pair& p : pairs) {
    if (p.distance > max_distance) continue;
    if (normals && (*normals)[static_cast<std::size_t>(p.ref)].dot(sensor_rack - p.q) <= 0.0) {
      continue;
    }
    kept.push_back(p);
  }
  return kept;
}

Pose2 LimitStep(const Pose2& d, double max_translation, double max_rotation) {
  const double t = std::hypot(d.x, d.y);
  double f = 1.0;
  if (t > max_translation) f = std::min(f, max_translation / t);
  if (std::abs(d.yaw) > max_rotation) f = std::min(f, max_rotation / std::abs(d.yaw));
  return f < 1.0 ? Pose2(f * d.x, f * d.y, f * d.yaw) : d;
}

bool SmallStep(const Pose2& d, const IcpConfig& config) {
  return std::hypot(d.x, d.y) < config.translation_tolerance &&
         std::abs(d.yaw) < config.rotation_tolerance;
}

}  // namespace

MultiReferenceIcp::MultiReferenceIcp(std::vector<ReferenceView> references,
                                     const IcpConfig& config)
    : references_(std::move(references)), config_(config) {
  if (references_.empty()) throw std::invalid_argument("MultiReferenceIcp: no reference view");
  double extent = 0.0;
  for (const ReferenceView& view : references_) {
    if (view.points_rack.empty()) {
      throw std::invalid_argument("MultiReferenceIcp: reference '" + view.name + "' has no points");
    }
    if (!view.normals_rack.empty() && view.normals_rack.size() != view.points_rack.size()) {
      throw std::invalid_argument("MultiReferenceIcp: reference '" + view.name +
                                  "' has normals for some points only");
    }
    for (const Point2& p : view.points_rack) extent = std::max(extent, p.norm());
    trees_.emplace_back(view.points_rack);
  }
  crop_radius_ = extent + config_.crop_margin;
}

Points2 MultiReferenceIcp::Crop(const Points2& points_sensor, const Pose2& T_sensor_rack_init) const {
  const Pose2 T_init_sensor = T_sensor_rack_init.Inverse();
  const double r2 = crop_radius_ * crop_radius_;
  Points2 points_init;
  for (const Point2& p : points_sensor) {
    const Point2 q = T_init_sensor * p;
    if (q.squaredNorm() <= r2) points_init.push_back(q);
  }
  return points_init;
}

IcpResult MultiReferenceIcp::Fit(int reference, const Points2& points_init,
                                 const Pose2& T_sensor_rack_init) const {
  const ReferenceView& view = references_[static_cast<std::size_t>(reference)];
  const KdTree2& tree = trees_[static_cast<std::size_t>(reference)];
  const Points2& ref = view.points_rack;

  IcpResult result;
  result.T_sensor_rack = T_sensor_rack_init;
  result.reference = reference;
  result.reference_name = view.name;
  result.points = static_cast<int>(points_init.size());

  // Eq. (7), point-to-point, from the coarse pose (identity in the init frame).
  Pose2 T_rack_init;
  double gate = config_.initial_max_distance;
  bool converged = false;
  // The sensor origin in the init frame; in the rack frame it moves with the estimate.
  const Point2 sensor_init = T_sensor_rack_init.Inverse() * Point2(0.0, 0.0);
  const Points2* normals =
      config_.reject_back_facing && !view.normals_rack.empty() ? &view.normals_rack : nullptr;
  for (int it = 0; it < config_.max_iterations && !converged; ++it) {
    // Facing is judged once the pose is close: far off, a scan point's nearest reference
    // point on a small round leg is often an arc end that seems to look away.
    const std::vector<Pair> pairs =
        Select(Associate(tree, points_init, T_rack_init), gate,
               gate <= config_.facing_max_distance ? normals : nullptr, T_rack_init * sensor_init);
    ++result.iterations;
    if (static_cast<int>(pairs.size()) < config_.min_inliers) break;
    // A few pairs bunched on one leg fix the rotation badly and the closed form can swing by
    // tens of degrees; a trust region keeps each step within reach of the gate.
    const Pose2 D = LimitStep(AlignPairs(pairs, ref), gate, config_.max_rotation_step);
    T_rack_init = D * T_rack_init;
    std::vector<double> distances;
    distances.reserve(pairs.size());
    for (const Pair& p : pairs) distances.push_back(p.distance);
    const double settled = config_.final_max_distance;
    const bool gate_settled = gate <= settled;
    gate = std::max(settled, std::min(gate * config_.gate_shrink,
                                      config_.sigma_factor * RobustSigma(std::move(distances))));
    converged = gate_settled && SmallStep(D, config_);
  }

  // Refinement: point-to-plane Gauss-Newton on the nearest points' normals, same gate.
  if (converged && config_.point_to_plane && !view.normals_rack.empty()) {
    // A polish of a converged fit: a step larger than the refinement's trust region means the
    // tangent lines are a poor model here (a small round leg, a bad pairing); then the
    // point-to-point pose stands.
    const Pose2 T_point_to_point = T_rack_init;
    for (int it = 0; it < config_.point_to_plane_iterations; ++it) {
      const std::vector<Pair> pairs = Select(Associate(tree, points_init, T_rack_init), gate,
                                             normals, T_rack_init * sensor_init);
      ++result.iterations;
      if (static_cast<int>(pairs.size()) < config_.min_inliers) {
        T_rack_init = T_point_to_point;
        break;
      }
      Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
      Eigen::Vector3d Jte = Eigen::Vector3d::Zero();
      for (const Pair& p : pairs) {
        const Point2& n = view.normals_rack[static_cast<std::size_t>(p.ref)];
        const double e = n.dot(p.q - ref[static_cast<std::size_t>(p.ref)]);
        // D = (dx, dy, dyaw) applied on the left: d(D*q)/dyaw = perp(q).
        const Eigen::Vector3d J(n.x(), n.y(), -n.x() * p.q.y() + n.y() * p.q.x());
        JtJ += J * J.transpose();
        Jte += J * e;
      }
      // A face set that leaves a direction unconstrained (all faces parallel) must not move
      // the pose along it: a little damping keeps that direction where point-to-point put it.
      JtJ.diagonal().array() += 1e-9 * (JtJ.trace() + 1e-12);
      const Eigen::Vector3d step = JtJ.ldlt().solve(-Jte);
      if (!step.allFinite()) break;
      const Pose2 D(step.x(), step.y(), step.z());
      if (std::hypot(D.x, D.y) > config_.refinement_max_step ||
          std::abs(D.yaw) > config_.refinement_max_rotation) {
        T_rack_init = T_point_to_point;
        break;
      }
      T_rack_init = D * T_rack_init;
      if (SmallStep(D, config_)) break;
    }
  }

  // Diagnostics at the final pose, and the eq. (8) selection score on every cropped point.
  const std::vector<Pair> pairs = Associate(tree, points_init, T_rack_init);
  double sum_inlier = 0.0, sum_truncated = 0.0;
  int inliers = 0;
  const double cap = config_.selection_distance;
  for (const Pair& p : pairs) {
    if (p.distance <= gate) {
      sum_inlier += p.distance * p.distance;
      ++inliers;
    }
    const double t = std::min(p.distance, cap);
    sum_truncated += t * t;
  }
  result.inliers = inliers;
  result.fit_error = inliers > 0 ? std::sqrt(sum_inlier / inliers) : 0.0;
  result.selection_cost = pairs.empty() ? cap * cap : sum_truncated / static_cast<double>(pairs.size());
  result.converged = converged && inliers >= config_.min_inliers;
  if (result.converged) {
    // Eqs. (8)-(9): T_sensor_rack = T_sensor_init * T_init_rack.
    const Pose2 T_init_rack = T_rack_init.Inverse();
    result.T_sensor_rack = T_sensor_rack_init * T_init_rack;
  }
  return result;
}

IcpResult MultiReferenceIcp::RefineWith(int reference, const Points2& points_sensor,
                                        const Pose2& T_sensor_rack_init) const {
  if (reference < 0 || reference >= size()) {
    throw std::out_of_range("MultiReferenceIcp::RefineWith: no reference " +
                            std::to_string(reference));
  }
  return Fit(reference, Crop(points_sensor, T_sensor_rack_init), T_sensor_rack_init);
}

IcpResult MultiReferenceIcp::Refine(const Points2& points_sensor,
                                    const Pose2& T_sensor_rack_init) const {
  const Points2 points_init = Crop(points_sensor, T_sensor_rack_init);
  IcpResult best;
  bool have = false;
  for (int r = 0; r < size(); ++r) {
    IcpResult fit = Fit(r, points_init, T_sensor_rack_init);
    // Eq. (8): converged fits beat unconverged ones, then the lowest score, then the index.
    const bool better = !have || (fit.converged && !best.converged) ||
                        (fit.converged == best.converged && fit.selection_cost < best.selection_cost);
    if (better) {
      best = std::move(fit);
      have = true;
    }
  }
  return best;
}

}  // namespace rackdet
