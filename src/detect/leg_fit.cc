// Rack pose from the legs' exact surfaces (see leg_fit.h).
#include "rackdet/detect/leg_fit.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <utility>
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

namespace {

// The nearest leg of a rack-frame point (index; 0 without legs) and its unsigned distance
// (inf without legs).
std::pair<int, double> NearestLeg(const RackModel& rack, const Point2& q) {
  int leg = 0;
  double best = std::numeric_limits<double>::infinity();
  for (std::size_t i = 0; i < rack.legs.size(); ++i) {
    const double d = std::abs(SignedDistanceToLeg(rack.legs[i], q));
    if (d < best) best = d, leg = static_cast<int>(i);
  }
  return {leg, best};
}

}  // namespace

double DistanceToLegs(const RackModel& rack, const Point2& p_rack) {
  return NearestLeg(rack, p_rack).second;
}

namespace {

// What a point is fitted to, chosen at one pose (the truth for the oracle, the current estimate
// in FitLegs' rounds): a square leg's face as a line (normal n through `on`), or a round leg's
// circle.
struct Target {
  bool circle = false;
  Point2 center = Point2::Zero();  // circle
  double radius = 0.0;
  Point2 normal = Point2::Zero();  // face line
  Point2 on = Point2::Zero();
};

double Cross(const Point2& a, const Point2& b) { return a.x() * b.y() - a.y() * b.x(); }

// The face of a square leg the beam from `sensor` through `q` came from (rack frame, at the
// pose the targets are chosen at): the first facing face the ray crosses, else the facing face
// nearest to q.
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

// Whether the beam from `sensor` through `q` (rack frame) passes within `tolerance` of a
// square leg's outline. A point whose beam misses the square has no face it could have come
// from (tied to the nearest facing face, a point 2 cm beside the leg and 3 cm behind its front
// would pull that face back): it came from something beside the leg (the leg of a rack
// standing next to this one, a post), however close to the leg it lies. Range noise moves a
// point along its beam, not across it; the tolerance is for the pose's error across the beam.
bool BeamMeetsSquare(const RackLeg& leg, const Point2& sensor, const Point2& q, double tolerance) {
  const Point2 d = q - sensor;
  const double len = d.norm();
  if (len <= 0.0) return false;
  const Point2 across(-d.y() / len, d.x() / len);
  // The square's half width across the beam: its half side times |cos| + |sin|.
  const double half = 0.5 * leg.size * (std::abs(across.x()) + std::abs(across.y()));
  return std::abs(across.dot(leg.center - sensor)) <= half + tolerance;
}

// The target of rack-frame point q on its leg: the circle, or the face of a square leg that
// the beam from `sensor_rack` hit.
Target TargetOf(const RackLeg& leg, const Point2& sensor_rack, const Point2& q) {
  if (leg.shape == RackLeg::Shape::kSquare) return FaceOf(leg, sensor_rack, q);
  Target t;
  t.circle = true;
  t.center = leg.center;
  t.radius = 0.5 * leg.size;
  return t;
}

// The targets of sensor-frame points under T_rack_sensor, each on its nearest leg.
std::vector<Target> TargetsAt(const RackModel& rack, const Points2& points_sensor,
                              const Pose2& T_rack_sensor) {
  const Point2 sensor_rack = T_rack_sensor * Point2(0.0, 0.0);
  const PointTransform to_rack(T_rack_sensor);
  std::vector<Target> targets;
  targets.reserve(points_sensor.size());
  for (const Point2& p : points_sensor) {
    const Point2 q = to_rack(p);
    targets.push_back(TargetOf(rack.legs[static_cast<std::size_t>(NearestLeg(rack, q).first)], sensor_rack, q));
  }
  return targets;
}

// Signed distance of a rack-frame point to its target; its gradient to *grad when not null.
double Residual(const Target& t, const Point2& q, Point2* grad) {
  if (t.circle) {
    const Point2 d = q - t.center;
    const double n = d.norm();
    if (grad) *grad = n > 0.0 ? Point2(d / n) : Point2(1.0, 0.0);
    return n - t.radius;
  }
  if (grad) *grad = t.normal;
  return t.normal.dot(q - t.on);
}

// One scalar residual r(T) = g . (T * p) - c of the pose T_rack_sensor = (x, y, theta).
struct LinearTerm {
  Point2 g = Point2::Zero();
  double c = 0.0;
};

// The along-surface prior of a round-leg point: its position along the circle stays where the
// prior pose put it (see LegFitConfig::round_leg_prior).
LinearTerm AlongCirclePrior(const Target& t, const Point2& q_prior, double weight) {
  const Point2 d = q_prior - t.center;
  const Point2 n = d.norm() > 0.0 ? Point2(d / d.norm()) : Point2(1.0, 0.0);
  LinearTerm term;
  term.g = std::sqrt(weight) * Point2(-n.y(), n.x());
  term.c = term.g.dot(q_prior);
  return term;
}

// Levenberg-Marquardt on T_rack_sensor = (t, theta), q = R(theta) p + t: the weighted sum of
// squared target residuals plus the linear prior terms (one per point, or none). Returns
// T_rack_sensor.
Pose2 SolveTargets(const Points2& points_sensor, const std::vector<Target>& targets,
                   const std::vector<double>& weights, const std::vector<LinearTerm>& priors,
                   Pose2 T_rack_sensor, const LegSurfaceFitConfig& config) {
  const auto evaluate = [&](const Pose2& T, Eigen::Matrix3d* JtJ, Eigen::Vector3d* Jtr) {
    double cost = 0.0;
    if (JtJ) JtJ->setZero();
    if (Jtr) Jtr->setZero();
    const auto add = [&](const Point2& grad, double r, double w, const Point2& Rp) {
      cost += w * r * r;
      if (!JtJ) return;
      // dq/dtheta = perp(q - t) = perp(R p).
      const Eigen::Vector3d J(grad.x(), grad.y(), grad.x() * -Rp.y() + grad.y() * Rp.x());
      *JtJ += w * J * J.transpose();
      *Jtr += w * J * r;
    };
    const PointTransform transform(T);
    for (std::size_t i = 0; i < points_sensor.size(); ++i) {
      const Point2 q = transform(points_sensor[i]);
      const Point2 Rp = q - Point2(T.x, T.y);
      const double w = weights.empty() ? 1.0 : weights[i];
      Point2 grad;
      const double r = Residual(targets[i], q, &grad);
      add(grad, r, w, Rp);
      if (!priors.empty() && priors[i].g.squaredNorm() > 0.0) {
        add(priors[i].g, priors[i].g.dot(q) - priors[i].c, w, Rp);
      }
    }
    return cost;
  };

  double lambda = 1e-6;
  Eigen::Matrix3d JtJ;
  Eigen::Vector3d Jtr;
  double cost = evaluate(T_rack_sensor, &JtJ, &Jtr);
  // A candidate's normal equations are built in the same pass as its cost (the sums are
  // the same whether or not the step is then taken), and kept when it is.
  Eigen::Matrix3d candidate_JtJ;
  Eigen::Vector3d candidate_Jtr;
  for (int it = 0; it < config.max_iterations; ++it) {
    Eigen::Matrix3d A = JtJ;
    A.diagonal() += lambda * (JtJ.diagonal().array() + 1e-12).matrix();
    const Eigen::Vector3d step = A.ldlt().solve(-Jtr);
    if (!step.allFinite()) break;
    // At the minimum no step lowers the cost beyond rounding; the damping would grow until
    // the step is below the tolerance anyway, one evaluation per tenfold.
    if (step.lpNorm<Eigen::Infinity>() < config.step_tolerance) break;
    const Pose2 candidate(T_rack_sensor.x + step.x(), T_rack_sensor.y + step.y(),
                          WrapAngle(T_rack_sensor.yaw + step.z()));
    const double candidate_cost = evaluate(candidate, &candidate_JtJ, &candidate_Jtr);
    if (candidate_cost <= cost) {
      T_rack_sensor = candidate;
      cost = candidate_cost;
      JtJ = candidate_JtJ;
      Jtr = candidate_Jtr;
      lambda = std::max(lambda * 0.1, 1e-12);
    } else {
      lambda *= 10.0;
      if (lambda > 1e8) break;
    }
  }
  return T_rack_sensor;
}

// Huber weights of residuals r for the threshold k x their robust sigma (1.4826 x the median
// |r|, at least 1 mm), into *w (empty for k <= 0); *a and *sorted are working memory.
void HuberWeights(const std::vector<double>& r, double k, std::vector<double>* a,
                  std::vector<double>* sorted, std::vector<double>* w) {
  w->clear();
  if (k <= 0.0 || r.empty()) return;
  a->resize(r.size());
  for (std::size_t i = 0; i < r.size(); ++i) (*a)[i] = std::abs(r[i]);
  sorted->assign(a->begin(), a->end());
  const auto mid = sorted->begin() + static_cast<std::ptrdiff_t>(sorted->size() / 2);
  std::nth_element(sorted->begin(), mid, sorted->end());
  const double threshold = k * std::max(1e-3, 1.4826 * *mid);
  w->assign(r.size(), 1.0);
  for (std::size_t i = 0; i < r.size(); ++i) {
    if ((*a)[i] > threshold) (*w)[i] = threshold / (*a)[i];
  }
}

}  // namespace

namespace internal {

// FitLegs' working memory (LegFitScratch).
struct LegFitBuffers {
  Points2 near_rack, points;
  std::vector<Target> targets;
  std::vector<double> residuals, abs_residuals, sorted, weights;
  std::vector<int> on_leg;
  std::vector<LinearTerm> priors;
};

}  // namespace internal

LegFitScratch::LegFitScratch() : impl_(std::make_unique<internal::LegFitBuffers>()) {}
LegFitScratch::~LegFitScratch() = default;
LegFitScratch::LegFitScratch(LegFitScratch&&) noexcept = default;
LegFitScratch& LegFitScratch::operator=(LegFitScratch&&) noexcept = default;

void LegFitScratch::Reserve(std::size_t points, std::size_t legs) {
  internal::LegFitBuffers& b = buffers();
  b.near_rack.reserve(points);
  b.points.reserve(points);
  b.targets.reserve(points);
  b.residuals.reserve(points);
  b.abs_residuals.reserve(points);
  b.sorted.reserve(points);
  b.weights.reserve(points);
  b.priors.reserve(points);
  b.on_leg.reserve(legs);
}

internal::LegFitBuffers& LegFitScratch::buffers() {
  if (impl_ == nullptr) impl_ = std::make_unique<internal::LegFitBuffers>();  // moved from
  return *impl_;
}

Pose2 FitLegSurfaces(const RackModel& rack, const Points2& points_sensor,
                     const Pose2& T_sensor_rack_associate, const Pose2& T_sensor_rack_start,
                     const LegSurfaceFitConfig& config) {
  if (points_sensor.size() < 3 || rack.legs.empty()) return T_sensor_rack_start;
  const std::vector<Target> targets =
      TargetsAt(rack, points_sensor, T_sensor_rack_associate.Inverse());
  return SolveTargets(points_sensor, targets, {}, {}, T_sensor_rack_start.Inverse(), config)
      .Inverse();
}

LegFitResult FitLegs(const RackModel& rack, const Points2& points_sensor,
                     const Pose2& T_sensor_rack_init, const LegFitConfig& config) {
  LegFitScratch scratch;
  return FitLegs(rack, points_sensor, T_sensor_rack_init, config, &scratch);
}

LegFitResult FitLegs(const RackModel& rack, const Points2& points_sensor,
                     const Pose2& T_sensor_rack_init, const LegFitConfig& config,
                     LegFitScratch* scratch) {
  internal::LegFitBuffers& b = scratch->buffers();
  LegFitResult result;
  result.T_sensor_rack = T_sensor_rack_init;
  if (rack.legs.empty()) return result;
  // Only points within reach of a leg: the rack's legs plus the gate and the largest move.
  double extent = 0.0;
  for (const RackLeg& leg : rack.legs) {
    extent = std::max(extent, leg.center.norm() + 0.75 * leg.size);  // > half the diagonal
  }
  extent += config.max_distance + config.max_shift;
  const Pose2 T_rack_sensor_init = T_sensor_rack_init.Inverse();
  // Every buffer's bound is the number of points: grown once, not scan after scan.
  scratch->Reserve(points_sensor.size(), rack.legs.size());
  Points2& near_rack = b.near_rack;
  near_rack.clear();
  const PointTransform init_to_rack(T_rack_sensor_init);
  for (const Point2& p : points_sensor) {
    if (init_to_rack(p).squaredNorm() <= extent * extent) near_rack.push_back(p);
  }

  Pose2 T_rack_sensor = T_rack_sensor_init;
  Points2& points = b.points;
  std::vector<Target>& targets = b.targets;
  std::vector<double>& residuals = b.residuals;
  points.clear();
  for (int round = 0; round < config.rounds; ++round) {
    // The points near a leg at the current pose whose beams meet it, tied to their legs'
    // faces there.
    points.clear();
    targets.clear();
    residuals.clear();
    std::vector<int>& on_leg = b.on_leg;
    on_leg.assign(rack.legs.size(), 0);
    const Point2 sensor = T_rack_sensor * Point2(0.0, 0.0);
    const PointTransform to_rack(T_rack_sensor);
    for (const Point2& p : near_rack) {
      const Point2 q = to_rack(p);
      const auto [leg, d] = NearestLeg(rack, q);
      if (d > config.max_distance) continue;
      const RackLeg& nearest = rack.legs[static_cast<std::size_t>(leg)];
      if (nearest.shape == RackLeg::Shape::kSquare && config.beam_tolerance >= 0.0 &&
          !BeamMeetsSquare(nearest, sensor, q, config.beam_tolerance)) {
        continue;
      }
      points.push_back(p);
      targets.push_back(TargetOf(nearest, sensor, q));
      residuals.push_back(Residual(targets.back(), q, nullptr));
      ++on_leg[static_cast<std::size_t>(leg)];
    }
    result.rounds = round + 1;
    result.points = static_cast<int>(points.size());
    result.legs = static_cast<int>(std::count_if(on_leg.begin(), on_leg.end(), [](int n) { return n > 0; }));
    if (result.points < config.min_points || result.legs < config.min_legs) return result;
    std::vector<LinearTerm>& priors = b.priors;
    priors.assign(config.round_leg_prior > 0.0 ? points.size() : 0, LinearTerm{});
    for (std::size_t i = 0; i < priors.size(); ++i) {
      if (targets[i].circle) {
        priors[i] = AlongCirclePrior(targets[i], init_to_rack(points[i]), config.round_leg_prior);
      }
    }
    HuberWeights(residuals, config.huber, &b.abs_residuals, &b.sorted, &b.weights);
    const Pose2 next =
        SolveTargets(points, targets, b.weights, priors, T_rack_sensor, config.solver);
    const Pose2 step = next * T_rack_sensor.Inverse();
    T_rack_sensor = next;
    if (std::hypot(step.x, step.y) < 1e-7 && std::abs(step.yaw) < 1e-7) break;
  }
  if (points.empty()) return result;  // no round ran
  double sum = 0.0;
  const PointTransform to_rack(T_rack_sensor);
  for (std::size_t i = 0; i < points.size(); ++i) {
    const double r = Residual(targets[i], to_rack(points[i]), nullptr);
    sum += r * r;
  }
  result.rms = std::sqrt(sum / static_cast<double>(points.size()));
  const Pose2 T_sensor_rack = T_rack_sensor.Inverse();
  const Pose2 moved = T_rack_sensor_init * T_sensor_rack;
  if (std::hypot(moved.x, moved.y) > config.max_shift || std::abs(moved.yaw) > config.max_rotation) {
    return result;
  }
  result.T_sensor_rack = T_sensor_rack;
  result.applied = true;
  return result;
}

}  // namespace rackdet
