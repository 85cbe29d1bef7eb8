// Multi-reference ICP, eqs. (7)-(9) (see icp.h for the method and its contract).
#include "rackdet/detect/icp.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <utility>

#include <Eigen/Dense>

namespace rackdet {

struct IcpScratch {
  struct Pair {
    Point2 q;         // scan point in the current rack-frame estimate
    int ref;          // its nearest reference point
    double distance;  // [m]
  };
  Points2 points_init;  // the cropped scan in the init frame
  using Pairs = std::vector<Pair, Eigen::aligned_allocator<Pair>>;
  Pairs pairs;
  std::vector<double> distances;

  // Room for a whole scan, rounded up to a power of two: a scan's valid points vary from
  // scan to scan below the sensor's beam count, and growing to each new maximum would
  // allocate now and then for ever.
  void Reserve(std::size_t points) {
    if (points <= points_init.capacity()) return;
    std::size_t n = 256;
    while (n < points) n *= 2;
    points_init.reserve(n);
    pairs.reserve(n);
    distances.reserve(n);
  }
};

namespace {

using Pair = IcpScratch::Pair;
using Pairs = IcpScratch::Pairs;

// A pose with its rotation evaluated once: the same arithmetic as Pose2 * Point2, without a
// sin and a cos per point.
struct Rigid2 {
  double c, s, x, y;
  explicit Rigid2(const Pose2& T) : c(std::cos(T.yaw)), s(std::sin(T.yaw)), x(T.x), y(T.y) {}
  Point2 operator*(const Point2& p) const {
    return {x + c * p.x() - s * p.y(), y + s * p.x() + c * p.y()};
  }
};

// Closed-form SE(2) least squares of eq. (7): the transform D minimizing
// sum |D * q_i - r_i|^2 (centroids, then the angle of the cross-covariance).
Pose2 AlignPairs(const Pairs& pairs, const Points2& ref) {
  Point2 mq = Point2::Zero(), mr = Point2::Zero();
  for (const Pair& p : pairs) {
    mq += p.q;
    mr += ref[static_cast<std::size_t>(p.ref)];
  }
  const double n = static_cast<double>(pairs.size());
  mq /= n;
  mr /= n;
  double dot = 0.0, cross = 0.0;
  for (const Pair& p : pairs) {
    const Point2 a = p.q - mq, b = ref[static_cast<std::size_t>(p.ref)] - mr;
    dot += a.x() * b.x() + a.y() * b.y();
    cross += a.x() * b.y() - a.y() * b.x();
  }
  const double yaw = std::atan2(cross, dot);
  const double c = std::cos(yaw), s = std::sin(yaw);
  return {mr.x() - (c * mq.x() - s * mq.y()), mr.y() - (s * mq.x() + c * mq.y()), yaw};
}

// Robust sigma of unsigned distances: 1.4826 x median (the median of a half-normal is
// 0.6745 sigma). Reorders *d.
double RobustSigma(std::vector<double>* d) {
  if (d->empty()) return 0.0;
  const auto mid = d->begin() + static_cast<std::ptrdiff_t>(d->size() / 2);
  std::nth_element(d->begin(), mid, d->end());
  return 1.4826 * *mid;
}

// The nearest reference point to q within max_distance, from the grid or the tree.
struct Nearest {
  const NearestGrid2* grid;
  const KdTree2* tree;
  KdTree2::Neighbor operator()(const Point2& q, double max_distance) const {
    return grid ? grid->Nearest(q, max_distance) : tree->Nearest(q);
  }
};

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

// The largest distance a correspondence is ever searched at: the first gate, or the
// selection score's truncation.
double SearchRadius(const IcpConfig& config) {
  return std::max(
      {config.initial_max_distance, config.final_max_distance, config.selection_distance});
}

}  // namespace

// The correspondence search of one fit: every point paired with its nearest reference point
// within the gate (eq. (7)).
class MultiReferenceIcp::Correspondences {
 public:
  Correspondences(const Nearest& nearest, const Points2& points_init)
      : nearest_(nearest), points_(points_init) {}

  // Every point's nearest reference point within max_distance under T_rack_init, kept when
  // `normals` is null or the reference surface there faces the sensor: a LiDAR cannot see a
  // face from behind, so such a pair is a mismatch (the front arc of a round leg against a
  // back arc, a wall behind the rack against the legs' back faces).
  void Select(const Pose2& T_rack_init, double max_distance, const Points2* normals,
              const Point2& sensor_rack, Pairs* pairs) const {
    pairs->clear();
    ForEach(T_rack_init, max_distance, [&](const Point2& q, int ref, double distance) {
      if (distance > max_distance) return;
      if (normals && (*normals)[static_cast<std::size_t>(ref)].dot(sensor_rack - q) <= 0.0) return;
      pairs->push_back({q, ref, distance});
    });
  }

  // f(q, ref, distance) for every point: its nearest reference point when that is within
  // max_distance, else (-1, inf) or one a little beyond.
  template <typename F>
  void ForEach(const Pose2& T_rack_init, double max_distance, F f) const {
    const Rigid2 T(T_rack_init);
    for (const Point2& p : points_) {
      const Point2 q = T * p;
      const KdTree2::Neighbor nn = nearest_(q, max_distance);
      f(q, nn.index, nn.found() ? std::sqrt(nn.squared_distance) : kInf);
    }
  }

 private:
  static constexpr double kInf = std::numeric_limits<double>::infinity();
  const Nearest& nearest_;
  const Points2& points_;
};

MultiReferenceIcp::ScratchPool::ScratchPool() = default;
MultiReferenceIcp::ScratchPool::ScratchPool(const ScratchPool&) {}
MultiReferenceIcp::ScratchPool& MultiReferenceIcp::ScratchPool::operator=(const ScratchPool&) {
  return *this;
}
MultiReferenceIcp::ScratchPool::~ScratchPool() = default;

std::unique_ptr<IcpScratch> MultiReferenceIcp::ScratchPool::Take() {
  {
    const std::lock_guard<std::mutex> lock(mutex_);
    if (!free_.empty()) {
      std::unique_ptr<IcpScratch> s = std::move(free_.back());
      free_.pop_back();
      return s;
    }
  }
  return std::make_unique<IcpScratch>();  // a caller more than ever before at once
}

void MultiReferenceIcp::ScratchPool::Give(std::unique_ptr<IcpScratch> scratch) {
  const std::lock_guard<std::mutex> lock(mutex_);
  free_.push_back(std::move(scratch));
}

// Borrows one buffer set from the pool for the duration of a call.
class MultiReferenceIcp::Lease {
 public:
  explicit Lease(ScratchPool& pool) : pool_(pool), scratch_(pool.Take()) {}
  Lease(const Lease&) = delete;
  Lease& operator=(const Lease&) = delete;
  ~Lease() { pool_.Give(std::move(scratch_)); }
  IcpScratch& operator*() const { return *scratch_; }

 private:
  ScratchPool& pool_;
  std::unique_ptr<IcpScratch> scratch_;
};

MultiReferenceIcp::MultiReferenceIcp(std::vector<ReferenceView> references,
                                     const IcpConfig& config)
    : references_(std::move(references)), config_(config) {
  if (references_.empty()) throw std::invalid_argument("MultiReferenceIcp: no reference view");
  double extent = 0.0;
  (config_.kdtree_search ? trees_.reserve(references_.size()) : grids_.reserve(references_.size()));
  box_x0_ = box_y0_ = std::numeric_limits<double>::infinity();
  box_x1_ = box_y1_ = -std::numeric_limits<double>::infinity();
  for (const ReferenceView& view : references_) {
    if (view.points_rack.empty()) {
      throw std::invalid_argument("MultiReferenceIcp: reference '" + view.name + "' has no points");
    }
    if (!view.normals_rack.empty() && view.normals_rack.size() != view.points_rack.size()) {
      throw std::invalid_argument("MultiReferenceIcp: reference '" + view.name +
                                  "' has normals for some points only");
    }
    for (const Point2& p : view.points_rack) {
      extent = std::max(extent, p.norm());
      box_x0_ = std::min(box_x0_, p.x()), box_x1_ = std::max(box_x1_, p.x());
      box_y0_ = std::min(box_y0_, p.y()), box_y1_ = std::max(box_y1_, p.y());
    }
    if (config_.kdtree_search) {
      trees_.emplace_back(view.points_rack);
    } else {
      grids_.emplace_back(view.points_rack, SearchRadius(config_), config_.grid_cell);
    }
  }
  for (const ReferenceView& view : references_) {
    regions_.push_back(Region(view.T_rack_viewpoint.x, view.T_rack_viewpoint.y));
  }
  crop_radius_ = extent + config_.crop_margin;
}

int MultiReferenceIcp::Region(double x, double y) const {
  const int column = x < box_x0_ ? 0 : (x > box_x1_ ? 2 : 1);
  const int row = y < box_y0_ ? 0 : (y > box_y1_ ? 2 : 1);
  return 3 * column + row;
}

bool MultiReferenceIcp::IsCandidate(int reference, int sensor_region) const {
  if (config_.view_neighbourhood < 0) return true;
  // Under the rack too, only the views around the sensor's region: its own and the four
  // beside it. The corner views once mattered there (the ICP's pose was the answer); since
  // the range fit (range_fit.h) sets the final pose from the ranges, fitting them changed
  // no figure of rackdet eval on data/scans and cost 0.56 M instructions a scan there.
  const int r = regions_[static_cast<std::size_t>(reference)];
  return std::abs(r / 3 - sensor_region / 3) + std::abs(r % 3 - sensor_region % 3) <=
         config_.view_neighbourhood;
}

std::vector<int> MultiReferenceIcp::CandidateReferences(const Pose2& T_sensor_rack_init) const {
  const Pose2 T_rack_sensor = T_sensor_rack_init.Inverse();
  const int sensor = Region(T_rack_sensor.x, T_rack_sensor.y);
  bool any = false;
  for (int r = 0; r < size() && !any; ++r) any = IsCandidate(r, sensor);
  std::vector<int> out;
  for (int r = 0; r < size(); ++r) {
    if (!any || IsCandidate(r, sensor)) out.push_back(r);
  }
  return out;
}

void MultiReferenceIcp::Crop(const Points2& points_sensor, const Pose2& T_sensor_rack_init,
                             Points2* out) const {
  const Rigid2 T_init_sensor(T_sensor_rack_init.Inverse());
  const double r2 = crop_radius_ * crop_radius_;
  out->clear();
  for (const Point2& p : points_sensor) {
    const Point2 q = T_init_sensor * p;
    if (q.squaredNorm() <= r2) out->push_back(q);
  }
}

IcpResult MultiReferenceIcp::Fit(int reference, const Points2& points_init,
                                 const Pose2& T_sensor_rack_init, IcpScratch& scratch) const {
  const std::size_t index = static_cast<std::size_t>(reference);
  const ReferenceView& view = references_[index];
  const Nearest nearest{grids_.empty() ? nullptr : &grids_[index],
                        trees_.empty() ? nullptr : &trees_[index]};
  const Correspondences match(nearest, points_init);
  Pairs& pairs = scratch.pairs;

  IcpResult result;
  result.T_sensor_rack = T_sensor_rack_init;
  result.reference = reference;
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
    match.Select(T_rack_init, gate, gate <= config_.facing_max_distance ? normals : nullptr,
                 T_rack_init * sensor_init, &pairs);
    ++result.iterations;
    if (static_cast<int>(pairs.size()) < config_.min_inliers) break;
    // A few pairs bunched on one leg fix the rotation badly and the closed form can swing by
    // tens of degrees; a trust region keeps each step within reach of the gate.
    const Pose2 D = LimitStep(AlignPairs(pairs, view.points_rack), gate, config_.max_rotation_step);
    T_rack_init = D * T_rack_init;
    std::vector<double>& distances = scratch.distances;
    distances.clear();
    for (const Pair& p : pairs) distances.push_back(p.distance);
    const double settled = config_.final_max_distance;
    const bool gate_settled = gate <= settled;
    gate = std::max(settled, std::min(gate * config_.gate_shrink,
                                      config_.sigma_factor * RobustSigma(&distances)));
    converged = gate_settled && SmallStep(D, config_);
  }
  if (converged && config_.point_to_plane && !view.normals_rack.empty()) {
    T_rack_init = PointToPlane(view, match, T_rack_init, gate, normals, sensor_init, scratch,
                               &result.iterations);
  }

  // Diagnostics at the final pose, and the eq. (8) selection score on every cropped point
  // (a point with no reference point within the truncation scores the truncation).
  const double cap = config_.selection_distance;
  double sum_inlier = 0.0, sum_truncated = 0.0;
  int inliers = 0;
  match.ForEach(T_rack_init, std::max(gate, cap), [&](const Point2&, int, double distance) {
    if (distance <= gate) {
      sum_inlier += distance * distance;
      ++inliers;
    }
    const double t = std::min(distance, cap);
    sum_truncated += t * t;
  });
  result.inliers = inliers;
  result.fit_error = inliers > 0 ? std::sqrt(sum_inlier / inliers) : 0.0;
  result.selection_cost =
      points_init.empty() ? cap * cap : sum_truncated / static_cast<double>(points_init.size());
  result.converged = converged && inliers >= config_.min_inliers;
  if (result.converged) {
    // Eqs. (8)-(9): T_sensor_rack = T_sensor_init * T_init_rack.
    const Pose2 T_init_rack = T_rack_init.Inverse();
    result.T_sensor_rack = T_sensor_rack_init * T_init_rack;
  }
  return result;
}

// Refinement: point-to-plane Gauss-Newton on the nearest points' normals, same gate. A
// polish of a converged fit: a step larger than the refinement's trust region means the
// tangent lines are a poor model here (a small round leg, a bad pairing); then the
// point-to-point pose stands.
Pose2 MultiReferenceIcp::PointToPlane(const ReferenceView& view, const Correspondences& match,
                                      const Pose2& T_point_to_point, double gate,
                                      const Points2* normals, const Point2& sensor_init,
                                      IcpScratch& scratch, int* iterations) const {
  const Points2& ref = view.points_rack;
  Pairs* pairs = &scratch.pairs;
  Pose2 T_rack_init = T_point_to_point;
  for (int it = 0; it < config_.point_to_plane_iterations; ++it) {
    match.Select(T_rack_init, gate, normals, T_rack_init * sensor_init, pairs);
    ++*iterations;
    if (static_cast<int>(pairs->size()) < config_.min_inliers) {
      return T_point_to_point;
    }
    Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Jte = Eigen::Vector3d::Zero();
    for (const Pair& p : *pairs) {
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
      return T_point_to_point;
    }
    T_rack_init = D * T_rack_init;
    if (SmallStep(D, config_)) break;
  }
  return T_rack_init;
}

void MultiReferenceIcp::Reserve(std::size_t points, int callers) const {
  pool_.Reserve(points, callers);
}

void MultiReferenceIcp::ScratchPool::Reserve(std::size_t points, int callers) {
  const std::lock_guard<std::mutex> lock(mutex_);
  while (static_cast<int>(free_.size()) < callers) free_.push_back(std::make_unique<IcpScratch>());
  for (std::unique_ptr<IcpScratch>& s : free_) s->Reserve(points);
}

IcpResult MultiReferenceIcp::RefineWith(int reference, const Points2& points_sensor,
                                        const Pose2& T_sensor_rack_init) const {
  if (reference < 0 || reference >= size()) {
    throw std::out_of_range("MultiReferenceIcp::RefineWith: no reference " +
                            std::to_string(reference));
  }
  const Lease scratch(pool_);
  (*scratch).Reserve(points_sensor.size());
  Crop(points_sensor, T_sensor_rack_init, &(*scratch).points_init);
  return Fit(reference, (*scratch).points_init, T_sensor_rack_init, *scratch);
}

IcpResult MultiReferenceIcp::Refine(const Points2& points_sensor, const Pose2& T_sensor_rack_init,
                                    IcpResult* runner_up) const {
  const Lease scratch(pool_);
  (*scratch).Reserve(points_sensor.size());
  const Points2& points_init = (*scratch).points_init;
  Crop(points_sensor, T_sensor_rack_init, &(*scratch).points_init);
  const Pose2 T_rack_sensor = T_sensor_rack_init.Inverse();
  const int sensor = Region(T_rack_sensor.x, T_rack_sensor.y);
  bool any = false;
  for (int r = 0; r < size() && !any; ++r) any = IsCandidate(r, sensor);
  IcpResult best, second;  // second: the best converged fit after `best`
  bool have = false;
  // Eq. (8): converged fits beat unconverged ones, then the lowest score, then the index.
  auto beats = [](const IcpResult& a, const IcpResult& b) {
    return (a.converged && !b.converged) ||
           (a.converged == b.converged && a.selection_cost < b.selection_cost);
  };
  for (int r = 0; r < size(); ++r) {
    if (any && !IsCandidate(r, sensor)) continue;  // none near: every view
    IcpResult fit = Fit(r, points_init, T_sensor_rack_init, *scratch);
    if (!have || beats(fit, best)) {
      if (have && best.converged) second = best;
      best = fit;
      have = true;
    } else if (fit.converged && (!second.converged || beats(fit, second))) {
      second = fit;
    }
  }
  if (runner_up) *runner_up = second;
  return best;
}

}  // namespace rackdet
