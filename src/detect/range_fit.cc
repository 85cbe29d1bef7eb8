// The rack's pose from its beams' ranges (see range_fit.h).
#include "rackdet/detect/range_fit.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace rackdet {
namespace {

constexpr double kHuge = 1e300;
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A symmetric 3x3 sum of w J J^T, its upper triangle: half the work of a full one in the
// fit's inner loop.
struct Sym3 {
  double xx = 0, xy = 0, xt = 0, yy = 0, yt = 0, tt = 0;
  void Add(double w, const Eigen::Vector3d& J) {
    const double wx = w * J(0), wy = w * J(1);
    xx += wx * J(0), xy += wx * J(1), xt += wx * J(2);
    yy += wy * J(1), yt += wy * J(2), tt += w * J(2) * J(2);
  }
  Eigen::Matrix3d Full() const {
    Eigen::Matrix3d m;
    m << xx, xy, xt, xy, yy, yt, xt, yt, tt;
    return m;
  }
};

// One Gauss-Newton system over the tied beams at one pose.
struct Normal {
  Sym3 weighted;                                       // sum w J J^T
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();       // sum w J u
  Sym3 fisher;                                         // sum J J^T
  double chi2 = 0.0;                                   // sum u^2
  double cost = 0.0;                                   // sum rho(u), misses included
  int beams = 0;
  unsigned legs = 0;  // bit per leg (the first 32)
};

// The beams that meet a leg at the current pose (s.placed) smoothly and within the gate, each
// tied to the surface it meets, and the beams that passed a leg, into s.ties.
void Select(const Scan& scan, RangeFitScratch& s, const RangeFitConfig& config) {
  s.ties.clear();
  const double cos_max = std::cos(config.max_incidence);
  for (std::size_t k = 0; k < s.beams.size(); ++k) {
    const auto beam = static_cast<std::size_t>(s.beams[k]);
    if (s.echo[k] != RangeFitScratch::kEcho) continue;  // no echo or invalid: no range to fit
    const RayOnRack hit = s.placed.Cast(s.dirs[k]);
    if (!hit.on_leg() || hit.cos_incidence < cos_max || hit.edge_distance < config.edge_margin)
      continue;
    const double u =
        (static_cast<double>(scan.ranges[beam]) - hit.range) / config.noise.Sigma(hit.range);
    if (std::abs(u) > config.gate) continue;
    s.ties.push_back({static_cast<std::int32_t>(k), static_cast<std::int16_t>(hit.leg),
                      static_cast<std::int16_t>(hit.face)});
  }
  // Beams that passed a leg: a return from beyond the leg's centre (no ray enters a leg
  // further than that) whose line crosses the leg, or nearly does.
  const RackModel& rack = *s.placed.rack();
  for (std::size_t leg = 0; leg < rack.legs.size(); ++leg) {
    const Point2& c = s.placed.leg_center(leg);
    const double reach_bound = 0.5 * rack.legs[leg].size * std::sqrt(2.0) + config.pass_margin;
    for (std::size_t k = 0; k < s.beams.size(); ++k) {
      if (s.echo[k] == RangeFitScratch::kInvalid) continue;
      const bool no_echo = s.echo[k] == RangeFitScratch::kNoEcho;
      const Point2& d = s.dirs[k];
      const double along = c.dot(d);
      if (!(along > reach_bound) || std::abs(c.x() * d.y() - c.y() * d.x()) > reach_bound)
        continue;
      if (s.placed.LegReach(leg, d) < -config.pass_margin) continue;
      if (!no_echo) {
        const double r = static_cast<double>(scan.ranges[static_cast<std::size_t>(s.beams[k])]);
        if (r - along <= config.gate * config.noise.Sigma(along)) continue;  // the leg's own
      }
      s.ties.push_back({static_cast<std::int32_t>(k), static_cast<std::int16_t>(leg),
                        no_echo ? RangeFitScratch::kPassedNoEcho : RangeFitScratch::kPassed});
    }
  }
}

// The robust cost of one normalized residual: Huber's within the gate, constant beyond it
// (a beam that has left its surface's range costs what a miss does), and its IRLS weight.
double Rho(double u, const RangeFitConfig& config, double* weight) {
  const double a = std::abs(u), k = config.huber > 0.0 ? config.huber : kHuge;
  if (a > config.gate) {
    *weight = 0.0;
    return a > k ? k * config.gate - 0.5 * k * k : 0.5 * config.gate * config.gate;
  }
  if (a <= k) {
    *weight = 1.0;
    return 0.5 * u * u;
  }
  *weight = k / a;
  return k * a - 0.5 * k * k;
}

// A beam that passed leg tie.leg: how far the leg's outline reaches across the ray
// (LegReach), u = max(0, reach) / sigma_t, sigma_t half the beam's footprint at the leg's
// range. Its cost u^2 / 2 is zero where the ray clears the leg. Within sigma_t of touching
// it, it is the silhouette's measurement of where the leg ends, and its information counts
// in the covariance (without it a square leg seen face-on would have no lateral information,
// which the fit does have).
void AddPassed(const Scan& scan, const RangeFitScratch& s, const RangeFitScratch::Tie& tie,
               const RangeFitConfig& config, Normal* out) {
  const auto leg = static_cast<std::size_t>(tie.leg);
  const Point2& d = s.dirs[static_cast<std::size_t>(tie.beam)];
  Eigen::Vector3d grad;
  const double reach = s.placed.LegReach(leg, d, &grad);
  const double along = s.placed.leg_center(leg).dot(d);
  if (!(along > 0.0)) return;
  const double sigma_t = std::max(1e-4, 0.5 * scan.angle_increment * along);
  if (!(reach > -sigma_t)) return;
  // No echo where the ray crosses the leg deeper than the gate: a dropout on the leg, more
  // likely than a leg that far off; it costs what the gate's edge costs, and tells nothing.
  const bool dropout = tie.face == RangeFitScratch::kPassedNoEcho && reach > config.gate * sigma_t;
  if (dropout) {
    out->cost += 0.5 * config.gate * config.gate;
    return;
  }
  // Linearized: reach + grad.step; the residual u is driven to 0 by J = -grad / sigma_t.
  const Eigen::Vector3d J = -grad / sigma_t;
  out->fisher.Add(1.0, J);
  if (!(reach > 0.0)) return;
  const double u = reach / sigma_t;
  out->weighted.Add(1.0, J);
  out->rhs += u * J;
  out->cost += 0.5 * u * u;
}

// The ties' normal equations and robust cost at the current pose (s.placed).
Normal Accumulate(const Scan& scan, const RangeFitScratch& s, const RangeFitConfig& config) {
  Normal out;
  double miss_weight = 0.0;
  const double miss = Rho(2.0 * config.gate + 1.0, config, &miss_weight);
  for (const RangeFitScratch::Tie& tie : s.ties) {
    const auto k = static_cast<std::size_t>(tie.beam);
    if (tie.passed()) {
      AddPassed(scan, s, tie, config, &out);
      continue;
    }
    const RayOnRack hit = s.placed.CastAt(s.dirs[k], tie.leg, tie.face);
    if (!hit.on_leg()) {  // turned away from its face
      out.cost += miss;
      continue;
    }
    const double sigma = config.noise.Sigma(hit.range);
    const double u =
        (static_cast<double>(scan.ranges[static_cast<std::size_t>(s.beams[k])]) - hit.range) /
        sigma;
    double w = 0.0;
    out.cost += Rho(u, config, &w);
    const Eigen::Vector3d J = hit.gradient / sigma;
    out.weighted.Add(w, J);
    out.rhs += (w * u) * J;
    out.fisher.Add(1.0, J);
    out.chi2 += u * u;
    ++out.beams;
    if (tie.leg < 32) out.legs |= 1u << tie.leg;
  }
  return out;
}

bool SameTies(const std::vector<RangeFitScratch::Tie>& a, const std::vector<RangeFitScratch::Tie>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a[i].beam != b[i].beam || a[i].leg != b[i].leg || a[i].face != b[i].face) return false;
  }
  return true;
}

int CountBits(unsigned v) {
  int n = 0;
  for (; v; v &= v - 1) ++n;
  return n;
}

// The beams that may meet a leg anywhere the fit may go from `start`, and their directions,
// into s (once per fit); s.placed is left at `start`.
void PrepareBeams(const RackModel& rack, const Scan& scan, const Pose2& start,
                  const RangeFitConfig& config, RangeFitScratch& s) {
  s.placed.Place(rack, start);
  s.beams.clear();
  s.placed.BeamsNearLegs(scan, config.max_shift, &s.beams);
  BeamDirections(scan, s.beams, &s.dirs);
  s.echo.clear();
  for (const int beam : s.beams) {
    const auto i = static_cast<std::size_t>(beam);
    const float r = scan.ranges[i];
    const bool no_echo = !std::isnan(r) && (std::isinf(r) || r > scan.range_max);
    s.echo.push_back(scan.IsValid(i) ? RangeFitScratch::kEcho
                     : no_echo       ? RangeFitScratch::kNoEcho
                                     : RangeFitScratch::kInvalid);
  }
}

// The result's covariance, beams and residual from the normal equations at the solution:
// status kApplied, or kSingular when the information is not regular.
void Finish(const Normal& normal, RangeFitResult* result) {
  const Eigen::LDLT<Eigen::Matrix3d> fisher(normal.fisher.Full());
  if (fisher.info() != Eigen::Success || !(fisher.vectorD().minCoeff() > 0.0)) {
    result->status = RangeFitResult::Status::kSingular;
    return;
  }
  const int dof = std::max(1, normal.beams - 3);
  const double inflation = std::max(1.0, normal.chi2 / dof);
  result->status = RangeFitResult::Status::kApplied;
  result->applied = true;
  result->beams = normal.beams;
  result->legs = CountBits(normal.legs);
  result->covariance = inflation * fisher.solve(Eigen::Matrix3d::Identity());
}

// The maximum-likelihood pose's bias to second order in the noise (Box, "Bias in nonlinear
// estimation", JRSS B 1971). Where a beam's range h_i is curved in the pose, the scatter of
// the estimate (covariance C) raises the range it predicts on average by
// e_i = tr(C H_i) / 2 (H_i the range's Hessian), and a fit held to unbiased ranges settles
// where those excesses are undone: the bias is minus the Gauss-Newton step that would fit
// ranges longer by e_i. A round leg's range is convex across its ray (the circle's depth
// profile), so its racks are placed towards the sensor, by more the fewer beams a leg gets
// (data/scans: rack-b -0.47 mm at 1-2 m, -1.1 mm at 2-3 m on the TiM571).
//   - e_i from sigma points, the pose moved by +-l_k for the columns l_k of C's Cholesky
//     factor: e_i = sum_k (h_i(pose + l_k) + h_i(pose - l_k) - 2 h_i(pose)) / 2, exact for a
//     quadratic h_i and an average of the curvature over the estimate's scatter (which the
//     Hessian at one point is not, near a silhouette).
//   - Each leg's beams get the mean of their excesses: a uniform excess moves the leg along
//     its line of sight, which is the bias; what varies from beam to beam depends on where
//     the beams fall across the leg at the estimate, not at the truth, and left in it would
//     move the pose sideways by noise (measured: mean 0, sd 0.3-0.8 mm at 1-3 m).
//   - The step b = W^-1 sum_i w_i grad h_i e_i / sigma_i^2 (W the fit's weighted normal
//     matrix, passed beams included: they hold the pose but have no excess, their cost being
//     zero on one side).
// Measured (test RoundLegsSecondOrderBiasIsCorrected and README, "Pose accuracy"): it takes
// rack-b's bias from -0.7...-1.1 mm to within +-0.4 mm at 1.5-3.2 m, and data/scans' from
// -0.74 to +0.04 mm, with the RMSE the same. It holds while the legs are held across their
// rays (by the beams that pass them, with or without an echo): with the no-echo beams left
// out, where nothing stands behind the rack, the estimate's scatter was wide enough for the
// second-order term to overstate the bias about twice at 2-3 m (-1.3 mm became +1 mm; with
// them +0.4 mm).
// Returns b; s.placed is left at `pose`. Allocation-free (the scratch's lists are reserved).
Eigen::Vector3d SecondOrderBias(const RackModel& rack, const Scan& scan, const Pose2& pose,
                                const Normal& normal, const Eigen::Matrix3d& covariance,
                                const RangeFitConfig& config, RangeFitScratch& s) {
  const Eigen::LLT<Eigen::Matrix3d> llt(covariance);
  if (llt.info() != Eigen::Success) return Eigen::Vector3d::Zero();
  const Eigen::Matrix3d L = llt.matrixL();
  const auto range_of = [&s](const RangeFitScratch::Tie& tie) {
    const RayOnRack hit =
        s.placed.CastAt(s.dirs[static_cast<std::size_t>(tie.beam)], tie.leg, tie.face);
    return hit.on_leg() ? hit.range : kNaN;  // a face turned away: no excess
  };
  // A round leg's ties (face -1) get an excess; square legs (HasRoundLeg) and passed beams
  // keep NaN, which the sums below skip.
  const auto on_round_leg = [&s](std::size_t t) { return s.ties[t].face == -1; };
  s.excess.assign(s.ties.size(), kNaN);
  s.placed.Place(rack, pose);
  for (std::size_t t = 0; t < s.ties.size(); ++t) {
    if (on_round_leg(t)) s.excess[t] = -6.0 * range_of(s.ties[t]);
  }
  for (int k = 0; k < 3; ++k) {
    for (const double sign : {1.0, -1.0}) {
      const Eigen::Vector3d l = sign * L.col(k);
      s.placed.Place(rack, Pose2(pose.x + l(0), pose.y + l(1), WrapAngle(pose.yaw + l(2))));
      for (std::size_t t = 0; t < s.ties.size(); ++t) {
        if (on_round_leg(t)) s.excess[t] += range_of(s.ties[t]);
      }
    }
  }
  // The sums over the six sigma points less six times the range: twice e_i. Each leg's mean.
  const std::size_t legs = rack.legs.size();
  s.leg_excess.assign(legs, 0.0);
  s.leg_beams.assign(legs, 0);
  for (std::size_t t = 0; t < s.ties.size(); ++t) {
    const auto leg = static_cast<std::size_t>(s.ties[t].leg);
    if (!std::isfinite(s.excess[t])) continue;
    s.leg_excess[leg] += 0.5 * s.excess[t];
    ++s.leg_beams[leg];
  }
  s.placed.Place(rack, pose);
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  for (std::size_t t = 0; t < s.ties.size(); ++t) {
    if (!std::isfinite(s.excess[t])) continue;
    const RangeFitScratch::Tie& tie = s.ties[t];
    const auto k = static_cast<std::size_t>(tie.beam);
    const RayOnRack hit = s.placed.CastAt(s.dirs[k], tie.leg, tie.face);
    const double sigma = config.noise.Sigma(hit.range);
    const double u =
        (static_cast<double>(scan.ranges[static_cast<std::size_t>(s.beams[k])]) - hit.range) /
        sigma;
    double w = 0.0;
    Rho(u, config, &w);
    const auto leg = static_cast<std::size_t>(tie.leg);
    const double e = s.leg_excess[leg] / s.leg_beams[leg];
    rhs += (w * e / (sigma * sigma)) * hit.gradient;
  }
  const Eigen::LDLT<Eigen::Matrix3d> ldlt(normal.weighted.Full());
  const Eigen::Vector3d b = ldlt.solve(rhs);
  if (ldlt.info() != Eigen::Success || !b.allFinite()) return Eigen::Vector3d::Zero();
  return b;
}

// Whether any leg is round: a flat face's range is linear in the rack's position and nearly
// so in its yaw (its second derivative there is the lever arm times the face's slant, and
// the yaw's variance some 1e-5 rad^2: micrometres), so square legs have no excess to correct.
bool HasRoundLeg(const RackModel& rack) {
  for (const RackLeg& leg : rack.legs) {
    if (leg.shape == RackLeg::Shape::kRound) return true;
  }
  return false;
}

// Whether the sensor (the sensor frame's origin) stands within the rack's legs' bounding box.
bool SensorUnderRack(const RackModel& rack, const Pose2& T_sensor_rack) {
  const Point2 p = T_sensor_rack.Inverse() * Point2(0.0, 0.0);
  double x0 = kHuge, x1 = -kHuge, y0 = kHuge, y1 = -kHuge;
  for (const RackLeg& leg : rack.legs) {
    x0 = std::min(x0, leg.center.x()), x1 = std::max(x1, leg.center.x());
    y0 = std::min(y0, leg.center.y()), y1 = std::max(y1, leg.center.y());
  }
  return p.x() > x0 && p.x() < x1 && p.y() > y0 && p.y() < y1;
}

}  // namespace

void RangeFitScratch::Reserve(std::size_t beams_per_scan, std::size_t legs, std::size_t panels) {
  placed.Reserve(legs, panels);
  beams.reserve(beams_per_scan);
  dirs.reserve(beams_per_scan);
  echo.reserve(beams_per_scan);
  ties.reserve(beams_per_scan);
  previous.reserve(beams_per_scan);
  excess.reserve(beams_per_scan);
  leg_excess.reserve(legs);
  leg_beams.reserve(legs);
}

RangeFitResult FitRanges(const RackModel& rack, const Scan& scan, const Pose2& T_sensor_rack_start,
                         const RangeFitConfig& config) {
  RangeFitScratch scratch;
  return FitRanges(rack, scan, T_sensor_rack_start, config, &scratch);
}

RangeFitResult FitRanges(const RackModel& rack, const Scan& scan, const Pose2& T_sensor_rack_start,
                         const RangeFitConfig& config, RangeFitScratch* scratch) {
  RangeFitResult result;
  result.T_sensor_rack = T_sensor_rack_start;
  if (!config.enabled || rack.legs.empty()) return result;
  RangeFitScratch& s = *scratch;

  PrepareBeams(rack, scan, T_sensor_rack_start, config, s);

  // Rounds: the beams are tied to the surfaces they meet at the current pose, and the pose
  // fitted to those ties (Gauss-Newton, Huber weights re-taken each step); again at the new
  // pose until the ties stay the same.
  Pose2 pose = T_sensor_rack_start;
  Normal normal;
  bool converged = false;
  s.previous.clear();
  bool ties_at_pose = false;  // s.ties are Select's at `pose`, and `normal` is over them
  for (int round = 0; round < config.max_rounds; ++round) {
    s.placed.Place(rack, pose);
    Select(scan, s, config);
    if (round > 0 && SameTies(s.ties, s.previous)) {
      ties_at_pose = true;
      break;
    }
    // Levenberg-Marquardt on the robust cost (a step that raises it is refused and the
    // damping raised): the cost of a round leg's few beams is not quadratic at 10 mm noise.
    converged = false;
    normal = Accumulate(scan, s, config);
    if (normal.beams < std::max(3, config.min_beams) || CountBits(normal.legs) < config.min_legs) {
      result.status = RangeFitResult::Status::kTooFewBeams;
      return result;
    }
    double lambda = 1e-4;
    for (int it = 0; it < config.max_iterations && !converged; ++it) {
      Eigen::Matrix3d damped = normal.weighted.Full();
      damped.diagonal() *= 1.0 + lambda;
      const Eigen::LDLT<Eigen::Matrix3d> ldlt(damped);
      const Eigen::Vector3d step = ldlt.solve(normal.rhs);
      if (ldlt.info() != Eigen::Success || !(ldlt.vectorD().minCoeff() > 0.0) ||
          !step.allFinite()) {
        result.status = RangeFitResult::Status::kSingular;
        return result;
      }
      // A step below the tolerance is not worth its evaluation: the pose has settled
      // (taken or refused, it would move the pose by less than the tolerance).
      if (step.head<2>().norm() < config.step_tolerance &&
          std::abs(step(2)) < config.step_tolerance) {
        converged = true;
        break;
      }
      const Pose2 next(pose.x + step(0), pose.y + step(1), WrapAngle(pose.yaw + step(2)));
      s.placed.Place(rack, next);
      const Normal at_next = Accumulate(scan, s, config);
      if (at_next.cost <= normal.cost && at_next.beams >= std::max(3, config.min_beams) &&
          CountBits(at_next.legs) >= config.min_legs) {
        // A step that gains next to nothing in likelihood ends it too: a round leg's cost
        // has a kink at each silhouette, along which LM would crawl.
        const bool flat = normal.cost - at_next.cost < config.cost_tolerance;
        pose = next;
        normal = at_next;
        lambda = std::max(1e-9, 0.1 * lambda);
        converged = flat;
      } else {
        lambda *= 10.0;
        converged = lambda > 1e8;  // no step downhill is left: a minimum
      }
    }
    s.placed.Place(rack, pose);
    // The iterations ran out: the pose is still the lowest cost found, downhill from the
    // start.
    if (!converged) break;
    std::swap(s.ties, s.previous);
  }
  if (std::hypot(pose.x - T_sensor_rack_start.x, pose.y - T_sensor_rack_start.y) >
          config.max_shift ||
      std::abs(WrapAngle(pose.yaw - T_sensor_rack_start.yaw)) > config.max_rotation) {
    result.status = RangeFitResult::Status::kMovedTooFar;
    return result;
  }

  Finish(normal, &result);
  if (!result.applied) return result;
  // The second-order bias (SecondOrderBias), corrected along the line of sight to the rack:
  // its yaw and its part across that line are what the legs' excesses leave of the beams'
  // scatter (measured on data/scans, keeping them raised the RMSE of yaw at 1-3 m and of
  // the lateral error). From under the rack the legs stand all round the sensor and no line
  // of sight to the rack is defined: no correction.
  const double distance = std::hypot(pose.x, pose.y);
  if (config.bias_correction && distance > 0.0 && HasRoundLeg(rack) &&
      !SensorUnderRack(rack, pose)) {
    s.placed.Place(rack, pose);
    // The ties at the solution, and their normal equations (those of the last round when it
    // ended on the same ties).
    if (!ties_at_pose) Select(scan, s, config);
    const Normal at_pose = ties_at_pose ? normal : Accumulate(scan, s, config);
    const Eigen::Vector3d b =
        SecondOrderBias(rack, scan, pose, at_pose, result.covariance, config, s);
    const double ux = pose.x / distance, uy = pose.y / distance;
    const double along = b(0) * ux + b(1) * uy;
    pose = Pose2(pose.x + along * ux, pose.y + along * uy, pose.yaw);
  }
  result.T_sensor_rack = pose;
  return result;
}

}  // namespace rackdet
