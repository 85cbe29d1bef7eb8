#include "rackdet/detect/detector.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>

#include <Eigen/Eigenvalues>

#include "rackdet/core/thread_pool.h"

namespace rackdet {

namespace {

using Clock = std::chrono::steady_clock;

double MsSince(Clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
}

bool IcpMethod(DetectionMethod m) {
  return m == DetectionMethod::kFHaarSingleIcp || m == DetectionMethod::kProposed;
}

}  // namespace

namespace {

// True when the returns beside a leg continue the surface its support returns lie on: the
// "leg" is a stretch of a wall or a panel. Each side is examined over `silhouette_span`
// beyond the edge, after one guard beam for mixed pixels. A side whose returns are mostly
// clearly closer than the leg is hidden by an occluder and tells nothing. On the others a
// surface must return nearly every beam (a neighbouring rack's leg beside this one covers
// a few beams, then the background shows: a silhouette). One line is fitted through the
// returns of those sides: a free-standing post is in front of it, a stretch of wall on it.
bool IsFlush(const Scan& scan, double bearing, double edge_angle, const Point2& support,
             const LegCheckConfig& config) {
  constexpr double kReach = 0.6;  // [m] side returns farther from the leg are another object
  const double step = std::abs(scan.angle_increment);
  const double support_range = support.norm();
  const int beams = std::clamp(
      static_cast<int>(std::ceil(config.silhouette_span / (support_range * step))), 3, 24);
  std::vector<Point2> surface;
  for (const double side : {-1.0, 1.0}) {
    std::vector<Point2> near;
    int closer = 0, examined = 0;
    for (int k = 1; k <= beams; ++k) {
      const double a = bearing + side * (edge_angle + (k + 1) * step);
      const long i = std::lround((a - scan.angle_min) / scan.angle_increment);
      if (i < 0 || i >= static_cast<long>(scan.ranges.size())) continue;
      ++examined;
      const std::size_t u = static_cast<std::size_t>(i);
      if (!scan.IsValid(u)) continue;
      const double r = scan.ranges[u], t = scan.Angle(u);
      if (r < support_range - config.silhouette_margin) {
        ++closer;
        continue;
      }
      const Point2 p(r * std::cos(t), r * std::sin(t));
      if ((p - support).norm() <= kReach) near.push_back(p);
    }
    // Beams stopped by something in front tell nothing of this side; if those are most of
    // them the side is occluded. Of the others nearly all must return from the surface.
    const int open = examined - closer;
    if (open < 2 || closer * 2 > examined) continue;
    if (near.size() * 4 < static_cast<std::size_t>(open) * 3) return false;  // a silhouette
    surface.insert(surface.end(), near.begin(), near.end());
  }
  if (surface.size() < 3) return false;
  // Total least squares line through the side returns; they must themselves lie on it.
  Point2 mean = Point2::Zero();
  for (const Point2& p : surface) mean += p;
  mean /= static_cast<double>(surface.size());
  Eigen::Matrix2d cov = Eigen::Matrix2d::Zero();
  for (const Point2& p : surface) cov += (p - mean) * (p - mean).transpose();
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> eig(cov);
  const Point2 normal = eig.eigenvectors().col(0);  // of the smallest eigenvalue
  const double rms = std::sqrt(std::max(0.0, eig.eigenvalues()(0)) / static_cast<double>(surface.size()));
  return rms < config.silhouette_margin && std::abs((support - mean).dot(normal)) < config.silhouette_margin;
}

// The width [m] of the object a leg's support returns lie on: the run of consecutive valid
// beams around the leg's bearing whose ranges stay within support_distance of each other
// (a depth jump ends it), from its first to its last return.
double ObservedWidth(const Scan& scan, double bearing, const Point2& support, const LegCheckConfig& config) {
  const long n = static_cast<long>(scan.ranges.size());
  const long c = std::lround((bearing - scan.angle_min) / scan.angle_increment);
  if (c < 0 || c >= n) return 0.0;
  // Start at the core beam closest in range to the support.
  long start = -1;
  double best = std::numeric_limits<double>::infinity();
  for (long i = std::max(0L, c - 2); i <= std::min(n - 1, c + 2); ++i) {
    if (!scan.IsValid(static_cast<std::size_t>(i))) continue;
    const double d = std::abs(scan.ranges[static_cast<std::size_t>(i)] - support.norm());
    if (d < best) best = d, start = i;
  }
  if (start < 0 || best > config.support_distance) return 0.0;
  long lo = start, hi = start;
  const auto continues = [&](long from, long to) {
    return to >= 0 && to < n && scan.IsValid(static_cast<std::size_t>(to)) &&
           std::abs(scan.ranges[static_cast<std::size_t>(to)] - scan.ranges[static_cast<std::size_t>(from)]) <=
               config.width_step;
  };
  while (continues(lo, lo - 1) && start - lo < 64) --lo;
  while (continues(hi, hi + 1) && hi - start < 64) ++hi;
  const auto point = [&](long i) {
    const double r = scan.ranges[static_cast<std::size_t>(i)], t = scan.Angle(static_cast<std::size_t>(i));
    return Point2(r * std::cos(t), r * std::sin(t));
  };
  return (point(hi) - point(lo)).norm();
}

}  // namespace

int CountInteriorReturns(const Scan& scan, const RackModel& rack, const Pose2& T_sensor_rack, double margin) {
  if (rack.legs.empty()) return 0;
  // The footprint: the box of the legs' centres, less each leg's half size and the margin.
  double x0 = rack.legs[0].center.x(), x1 = x0, y0 = rack.legs[0].center.y(), y1 = y0, half = 0.0;
  for (const RackLeg& leg : rack.legs) {
    x0 = std::min(x0, leg.center.x());
    x1 = std::max(x1, leg.center.x());
    y0 = std::min(y0, leg.center.y());
    y1 = std::max(y1, leg.center.y());
    half = std::max(half, leg.size / 2);
  }
  x0 += half + margin, x1 -= half + margin, y0 += half + margin, y1 -= half + margin;
  if (x0 >= x1 || y0 >= y1) return 0;
  const Pose2 T_rack_sensor = T_sensor_rack.Inverse();
  int count = 0;
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    if (!scan.IsValid(i)) continue;
    const double a = scan.Angle(i), r = scan.ranges[i];
    const Point2 p = T_rack_sensor * Point2(r * std::cos(a), r * std::sin(a));
    if (p.x() <= x0 || p.x() >= x1 || p.y() <= y0 || p.y() >= y1) continue;
    bool on_panel = false;
    for (const RackPanel& panel : rack.panels) {
      const Eigen::Vector2d ab = panel.b - panel.a;
      const double t = std::clamp((p - panel.a).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
      if ((panel.a + t * ab - p).norm() < margin) on_panel = true;
    }
    if (!on_panel) ++count;
  }
  return count;
}

LegEvidence CheckLegs(const Scan& scan, const RackModel& rack, const Pose2& T_sensor_rack,
                      const LegCheckConfig& config) {
  LegEvidence ev;
  if (scan.ranges.empty() || scan.angle_increment == 0.0) return ev;
  struct LegView {
    double range, bearing, half;
    double outer;  ///< [m] half the widest silhouette the leg can cast
  };
  std::vector<LegView> views;
  for (const RackLeg& leg : rack.legs) {
    const Point2 c = T_sensor_rack * leg.center;
    const double outer = leg.shape == RackLeg::Shape::kSquare ? leg.size / std::sqrt(2.0) : leg.size / 2;
    views.push_back({c.norm(), std::atan2(c.y(), c.x()), leg.size / 2, outer});
  }
  const double fov_min = std::min(scan.angle_min, scan.Angle(scan.ranges.size() - 1));
  const double fov_max = std::max(scan.angle_min, scan.Angle(scan.ranges.size() - 1));
  for (std::size_t l = 0; l < views.size(); ++l) {
    const LegView& v = views[l];
    if (v.range <= v.half + 0.05 || v.range > scan.range_max || v.bearing < fov_min || v.bearing > fov_max) {
      ++ev.unknown;
      continue;
    }
    // Only the core of the leg's angular extent: edge beams may be mixed pixels.
    const double core = std::asin(std::min(1.0, config.core_fraction * v.half / v.range));
    // Another leg of the same rack in front of this one hides it.
    bool hidden = false;
    for (std::size_t o = 0; o < views.size(); ++o) {
      if (o == l || views[o].range >= v.range) continue;
      const double w = std::asin(std::min(1.0, views[o].half / views[o].range));
      if (std::abs(AngleDiff(views[o].bearing, v.bearing)) < w + core) hidden = true;
    }
    if (hidden) {
      ++ev.unknown;
      continue;
    }
    ++ev.in_view;
    int support = 0, through = 0, closer = 0, beams = 0;
    Point2 support_sum = Point2::Zero();
    const double near_face = v.range - v.half;
    for (double a = v.bearing - core; a <= v.bearing + core + 1e-12; a += std::abs(scan.angle_increment) / 2) {
      if (a < fov_min || a > fov_max) continue;
      const long i = std::lround((a - scan.angle_min) / scan.angle_increment);
      if (i < 0 || i >= static_cast<long>(scan.ranges.size())) continue;
      ++beams;
      const float r = scan.ranges[static_cast<std::size_t>(i)];
      const bool no_echo = std::isinf(r) || (std::isfinite(r) && r > scan.range_max);
      if (scan.IsValid(static_cast<std::size_t>(i))) {
        if (std::abs(r - near_face) <= config.support_distance) {
          ++support;
          const double t = scan.Angle(static_cast<std::size_t>(i));
          support_sum += Point2(r * std::cos(t), r * std::sin(t));
        }
        else if (r > v.range + v.half + config.through_margin) ++through;
        else if (r < near_face) ++closer;
      } else if (no_echo) {
        ++through;
      }
    }
    if (beams == 0) ++ev.unknown;
    else if (support > 0 &&
             IsFlush(scan, v.bearing, std::asin(std::min(1.0, v.outer / v.range)), support_sum / support, config))
      ++ev.flush;
    else if (support > 0 && config.max_width_excess >= 0.0 &&
             ObservedWidth(scan, v.bearing, support_sum / support, config) >
                 2.0 * v.outer + config.max_width_excess + 2.0 * v.range * std::abs(scan.angle_increment))
      ++ev.wide;
    else if (support > 0) ++ev.present;
    else if (through > 0) ++ev.absent;
    else if (closer > 0) ++ev.occluded;
    else ++ev.unknown;
  }
  ev.interior = CountInteriorReturns(scan, rack, T_sensor_rack, config.interior_margin);
  return ev;
}

const char* VerdictName(RoiVerdict v) {
  switch (v) {
    case RoiVerdict::kCascade: return "cascade";
    case RoiVerdict::kIcpDiverged: return "icp-diverged";
    case RoiVerdict::kFewInliers: return "few-inliers";
    case RoiVerdict::kFitError: return "fit-error";
    case RoiVerdict::kIcpShift: return "icp-shift";
    case RoiVerdict::kLegAbsent: return "leg-absent";
    case RoiVerdict::kFewLegs: return "few-legs";
    case RoiVerdict::kUnexplained: return "leg-unexplained";
    case RoiVerdict::kInterior: return "interior";
    case RoiVerdict::kDuplicate: return "duplicate";
    case RoiVerdict::kExplainedAway: return "explained-away";
    case RoiVerdict::kDetected: return "detected";
  }
  return "?";
}

const char* MethodName(DetectionMethod m) {
  switch (m) {
    case DetectionMethod::kTraditionalHaar: return "haar";
    case DetectionMethod::kFHaar: return "f-haar";
    case DetectionMethod::kFHaarSingleIcp: return "f-haar-icp";
    case DetectionMethod::kProposed: return "proposed";
  }
  return "?";
}

bool ParseMethod(const std::string& name, DetectionMethod* m) {
  for (DetectionMethod c : {DetectionMethod::kTraditionalHaar, DetectionMethod::kFHaar,
                            DetectionMethod::kFHaarSingleIcp, DetectionMethod::kProposed}) {
    if (name == MethodName(c)) {
      *m = c;
      return true;
    }
  }
  return false;
}

double CanonicalYaw(double yaw, double period, const std::optional<double>& prior) {
  if (prior) return *prior + AngleDiff(yaw, *prior, period);
  // (-period/2, period/2]; for an asymmetric rack that is WrapAngle's (-pi, pi].
  return AngleDiff(yaw, 0.0, period);
}

Detector::Detector(std::vector<RackPipeline> racks, const DetectorConfig& config) : config_(config) {
  if (racks.empty()) throw std::invalid_argument("Detector needs at least one rack type");
  racks_.reserve(racks.size());
  for (std::size_t i = 0; i < racks.size(); ++i) {
    RackPipeline& p = racks[i];
    if (p.cascade.stage_count() == 0) {
      throw std::invalid_argument("rack " + p.model.name + ": the cascade has no stages");
    }
    if (std::abs(p.cascade.resolution() - config.raster.resolution) > 1e-9) {
      throw std::invalid_argument("rack " + p.model.name + ": the cascade was trained at " +
                                  std::to_string(p.cascade.resolution()) +
                                  " m/cell but the raster resolution is " +
                                  std::to_string(config.raster.resolution));
    }
    std::vector<ReferenceView> views = ViewpointReferences(p.references);
    std::vector<ReferenceView> outline = OutlineReferences(p.references);
    if (views.empty()) views.push_back(BuildOutlineReference(p.model));
    if (outline.empty()) outline.push_back(BuildOutlineReference(p.model));
    TemplateMatcher matcher(p.model, static_cast<int>(i), config.raster, config.matcher);
    MultiReferenceIcp multi(std::move(views), config.icp);
    // The outline holds every face, so back-facing pairs are not rejected there: with the
    // rejection on, the outline baseline does worse than the paper's single ICP would.
    IcpConfig outline_config = config.icp;
    outline_config.reject_back_facing = false;
    MultiReferenceIcp single(std::move(outline), outline_config);
    models_.push_back(p.model);
    racks_.push_back(Rack{std::move(p), std::move(matcher), std::move(multi), std::move(single)});
  }
}

std::vector<std::string> Detector::rack_names() const {
  std::vector<std::string> names;
  for (const RackModel& m : models_) names.push_back(m.name);
  return names;
}

bool Detector::Wanted(int rack_index, const SearchHint& hint) const {
  return hint.rack.empty() || hint.rack == models_[static_cast<std::size_t>(rack_index)].name;
}

DetectionResult Detector::Detect(const Scan& scan, ThreadPool& pool, const SearchHint& hint) const {
  return Run(ScanToPoints(scan), &scan, pool, hint);
}

DetectionResult Detector::DetectPoints(const Points2& points, ThreadPool& pool, const SearchHint& hint) const {
  return Run(points, nullptr, pool, hint);
}

// The Traditional Haar baseline of Table I: no 1st classifier, so the cascade is evaluated
// at every raster cell for every heading. For each heading the points are turned into the
// heading's frame and binned on a grid whose cells are the window's cells, so the window at
// a grid offset is exactly ExtractWindow() at that cell's pose, and one integral image of
// the grid serves every offset (Haar features are differences of rectangle sums, which do
// not change when the same constant offset is added to the whole summed-area table).
std::vector<Candidate> Detector::SlideCascade(int rack_index, const Points2& points) const {
  const Rack& rack = racks_[static_cast<std::size_t>(rack_index)];
  const double res = config_.raster.resolution;
  const double half = config_.raster.half_extent;
  const int headings = rack.matcher.heading_count();
  const double step = rack.matcher.heading_step();
  // Rotated points leave the square, so the grid covers its circumscribed square.
  const int grid = static_cast<int>(std::ceil(2 * half * std::sqrt(2.0) / res)) + kWindowCols;
  const double origin = -0.5 * grid * res;
  const int stride = grid + 1;
  std::vector<std::vector<Candidate>> per_heading(static_cast<std::size_t>(headings));
  for (int k = 0; k < headings; ++k) {
    const double yaw = k * step;
    const double c = std::cos(yaw), s = std::sin(yaw);
    std::vector<std::uint8_t> occ(static_cast<std::size_t>(grid) * grid, 0);
    for (const Point2& p : points) {
      // p_heading = R(-yaw) p
      const double u = (c * p.x() + s * p.y() - origin) / res;
      const double v = (-s * p.x() + c * p.y() - origin) / res;
      if (u < 0 || v < 0 || u >= grid || v >= grid) continue;
      occ[static_cast<std::size_t>(static_cast<int>(v)) * grid + static_cast<int>(u)] = 1;
    }
    std::vector<std::int32_t> sat(static_cast<std::size_t>(stride) * (grid + 1), 0);
    for (int row = 0; row < grid; ++row) {
      std::int32_t acc = 0;
      for (int col = 0; col < grid; ++col) {
        acc += occ[static_cast<std::size_t>(row) * grid + col];
        sat[static_cast<std::size_t>(row + 1) * stride + col + 1] =
            sat[static_cast<std::size_t>(row) * stride + col + 1] + acc;
      }
    }
    IntegralImage ii;
    for (int row0 = 0; row0 + kWindowRows <= grid; ++row0) {
      for (int col0 = 0; col0 + kWindowCols <= grid; ++col0) {
        // The window's centre in the heading frame, then in the sensor frame: only centres
        // within the raster's extent are searched, as for the 1st classifier.
        const double cx = origin + (col0 + kWindowCols / 2.0) * res;
        const double cy = origin + (row0 + kWindowRows / 2.0) * res;
        const double x = c * cx - s * cy, y = s * cx + c * cy;
        if (std::abs(x) >= half || std::abs(y) >= half) continue;
        for (int r = 0; r < kIntegralRows; ++r) {
          const std::int32_t* src = &sat[static_cast<std::size_t>(row0 + r) * stride + col0];
          std::copy(src, src + kIntegralCols, &ii.sum[static_cast<std::size_t>(r) * kIntegralCols]);
        }
        const CascadeResult cr = rack.pipeline.cascade.Evaluate(ii);
        if (!cr.accepted) continue;
        Candidate cand;
        cand.rack_index = rack_index;
        cand.T_sensor_rack = Pose2(x, y, WrapAngle(yaw));
        cand.score = cr.score;
        cand.heading_index = k;
        cand.col = col0;
        cand.row = row0;
        per_heading[static_cast<std::size_t>(k)].push_back(cand);
      }
    }
  }
  std::vector<Candidate> all;
  for (auto& v : per_heading) all.insert(all.end(), v.begin(), v.end());
  std::sort(all.begin(), all.end());
  return all;
}

Detection Detector::Refine(const Rack& rack, const RoiOutcome& roi, const Points2& points,
                           RoiVerdict* verdict) const {
  Detection d;
  d.rack = rack.pipeline.model.name;
  d.T_sensor_rack = roi.T_sensor_rack;
  d.score = roi.cascade_score;
  d.match_score = roi.match_score;
  *verdict = RoiVerdict::kDetected;
  if (!IcpMethod(config_.method)) return d;
  const MultiReferenceIcp& icp =
      config_.method == DetectionMethod::kProposed ? rack.multi_icp : rack.single_icp;
  const IcpResult r = icp.Refine(points, roi.T_sensor_rack);
  d.T_sensor_rack = r.T_sensor_rack;
  d.fit_error = r.fit_error;
  d.reference = r.reference;
  d.reference_name = r.reference_name;
  d.icp_iterations = r.iterations;
  d.inliers = r.inliers;
  d.converged = r.converged;
  const double shift = std::hypot(r.T_sensor_rack.x - roi.T_sensor_rack.x,
                                  r.T_sensor_rack.y - roi.T_sensor_rack.y);
  const double range = std::hypot(r.T_sensor_rack.x, r.T_sensor_rack.y);
  if (!r.converged) *verdict = RoiVerdict::kIcpDiverged;
  else if (r.inliers < config_.min_inliers) *verdict = RoiVerdict::kFewInliers;
  else if (r.fit_error > config_.max_fit_error + config_.max_fit_error_per_m * range) *verdict = RoiVerdict::kFitError;
  else if (shift > config_.max_icp_shift) *verdict = RoiVerdict::kIcpShift;
  if (*verdict == RoiVerdict::kDetected && config_.method == DetectionMethod::kProposed &&
      config_.leg_fit.enabled) {
    const LegFitResult fit = FitLegs(rack.pipeline.model, points, d.T_sensor_rack, config_.leg_fit);
    d.T_sensor_rack = fit.T_sensor_rack;
    d.leg_fit = fit.applied;
  }
  return d;
}

namespace {

using LegDiscs = std::vector<std::pair<Point2, double>>;  // leg centre [m], half size [m]

// See the comment at the call in Detector::Run. `order` holds the ROIs that passed every
// check; those excluded are removed from it and marked explained away.
void ExcludeCoincidentRacks(std::vector<int>& order, const std::vector<Detection>& refined,
                            const std::vector<LegEvidence>& evidence, const std::vector<LegDiscs>& legs,
                            std::vector<RoiOutcome>& rois, const DetectorConfig& config) {
  const auto at = [](const auto& v, int i) -> const auto& { return v[static_cast<std::size_t>(i)]; };
  const auto centre_distance = [&](int a, int b) {
    const Pose2& ta = at(refined, a).T_sensor_rack;
    const Pose2& tb = at(refined, b).T_sensor_rack;
    return std::hypot(ta.x - tb.x, ta.y - tb.y);
  };
  const auto coincide = [&](int a, int b) {
    for (const auto& [ca, ha] : at(legs, a)) {
      for (const auto& [cb, hb] : at(legs, b)) {
        if ((ca - cb).norm() < config.coincident_leg * (ha + hb)) return true;
      }
    }
    return false;
  };
  const auto relative_fit = [&](int i) {
    const Pose2& t = at(refined, i).T_sensor_rack;
    return at(refined, i).fit_error / (config.max_fit_error + config.max_fit_error_per_m * std::hypot(t.x, t.y));
  };
  // One hypothesis per rack: the first ROI (in ROI order) of each duplicate group.
  std::vector<int> reps, rep_of;
  for (const int i : order) {
    int r = -1;
    for (std::size_t k = 0; k < reps.size() && r < 0; ++k) {
      if (centre_distance(reps[k], i) < config.duplicate_radius) r = static_cast<int>(k);
    }
    if (r < 0) {
      r = static_cast<int>(reps.size());
      reps.push_back(i);
    }
    rep_of.push_back(r);
  }
  const std::size_t n = reps.size();
  std::vector<std::vector<char>> excludes(n, std::vector<char>(n, 0));
  for (std::size_t a = 0; a < n; ++a) {
    for (std::size_t b = a + 1; b < n; ++b) excludes[a][b] = excludes[b][a] = coincide(reps[a], reps[b]);
  }
  // The groups of mutually exclusive hypotheses (connected components), each solved alone.
  std::vector<char> kept(n, 1), seen(n, 0);
  for (std::size_t start = 0; start < n; ++start) {
    if (seen[start]) continue;
    std::vector<std::size_t> group{start};
    seen[start] = 1;
    for (std::size_t g = 0; g < group.size(); ++g) {
      for (std::size_t o = 0; o < n; ++o) {
        if (!seen[o] && excludes[group[g]][o]) seen[o] = 1, group.push_back(o);
      }
    }
    if (group.size() == 1) continue;
    std::sort(group.begin(), group.end());
    // How well a hypothesis (or, summed, a set of them) explains the scan: more legs
    // standing free, then fewer flush with a wall, then the smaller relative fit error.
    struct Key {
      int present = -1, flush = 0;
      double fit = 0.0;
      bool operator>(const Key& o) const {
        if (present != o.present) return present > o.present;
        if (flush != o.flush) return flush < o.flush;
        return fit < o.fit;
      }
    };
    const auto key_of = [&](std::size_t member) {
      const int i = reps[group[member]];
      return Key{at(evidence, i).present, at(evidence, i).flush, relative_fit(i)};
    };
    std::vector<char> choice(group.size(), 0);
    constexpr std::size_t kExhaustive = 16;  // groups are 2-4 hypotheses in practice
    if (group.size() <= kExhaustive) {
      Key best;
      std::uint32_t best_mask = 0;
      for (std::uint32_t mask = 1; mask < (1u << group.size()); ++mask) {
        Key key{0, 0, 0.0};
        bool consistent = true;
        for (std::size_t a = 0; a < group.size() && consistent; ++a) {
          if (!(mask >> a & 1u)) continue;
          for (std::size_t b = a + 1; b < group.size(); ++b) {
            if ((mask >> b & 1u) && excludes[group[a]][group[b]]) consistent = false;
          }
          const Key member = key_of(a);
          key.present += member.present;
          key.flush += member.flush;
          key.fit += member.fit;
        }
        if (consistent && key > best) best = key, best_mask = mask;
      }
      for (std::size_t a = 0; a < group.size(); ++a) choice[a] = (best_mask >> a & 1u) ? 1 : 0;
    } else {  // greedy: most legs standing free first
      std::vector<std::size_t> by_evidence(group.size());
      for (std::size_t a = 0; a < group.size(); ++a) by_evidence[a] = a;
      std::stable_sort(by_evidence.begin(), by_evidence.end(),
                       [&](std::size_t a, std::size_t b) { return key_of(a) > key_of(b); });
      for (const std::size_t a : by_evidence) {
        bool free = true;
        for (std::size_t b = 0; b < group.size(); ++b) free = free && !(choice[b] && excludes[group[a]][group[b]]);
        choice[a] = free;
      }
    }
    for (std::size_t a = 0; a < group.size(); ++a) kept[group[a]] = choice[a];
  }
  std::vector<int> remaining;
  for (std::size_t k = 0; k < order.size(); ++k) {
    if (kept[static_cast<std::size_t>(rep_of[k])]) remaining.push_back(order[k]);
    else rois[static_cast<std::size_t>(order[k])].verdict = RoiVerdict::kExplainedAway;
  }
  order.swap(remaining);
}

}  // namespace

DetectionResult Detector::Run(const Points2& points, const Scan* scan, ThreadPool& pool,
                              const SearchHint& hint) const {
  DetectionResult result;
  const int rack_count = static_cast<int>(racks_.size());
  std::vector<double> periods;
  for (const RackModel& m : models_) periods.push_back(m.YawPeriod());

  // 1st classifier (or, for the Traditional Haar baseline, the sliding cascade).
  std::vector<Candidate> candidates;
  auto t0 = Clock::now();
  if (config_.method == DetectionMethod::kTraditionalHaar) {
    for (int r = 0; r < rack_count; ++r) {
      if (!Wanted(r, hint)) continue;
      const std::vector<Candidate> c = SlideCascade(r, points);
      candidates.insert(candidates.end(), c.begin(), c.end());
    }
    result.cascade_ms = MsSince(t0);
  } else {
    const BinaryImage image = Rasterize(points, config_.raster);  // Eq. (4)
    result.raster_ms = MsSince(t0);
    t0 = Clock::now();
    const SearchHint* window = hint.T_sensor_rack ? &hint : nullptr;
    for (int r = 0; r < rack_count; ++r) {
      if (!Wanted(r, hint)) continue;
      const std::vector<Candidate> c = racks_[static_cast<std::size_t>(r)].matcher.Match(image, pool, window);
      candidates.insert(candidates.end(), c.begin(), c.end());
    }
    result.match_ms = MsSince(t0);
  }
  result.candidates = static_cast<int>(candidates.size());

  // Merge ROIs: one region per rack hypothesis, with its best pose.
  t0 = Clock::now();
  std::sort(candidates.begin(), candidates.end());
  const std::vector<Candidate> rois = MergeCandidates(candidates, config_.merge, periods);
  result.merge_ms = MsSince(t0);

  // 2nd classifier: the cascade on the 25x21 window aligned with each ROI's heading. A ROI
  // stands for every candidate merged into it: when the window at its best pose is
  // rejected (the matcher's best heading can be a few degrees off when legs of a
  // neighbouring rack or clutter add hits), the next candidates of the ROI are tried, best
  // first, up to roi_attempts. The sliding baseline has already applied the cascade.
  t0 = Clock::now();
  result.rois.resize(rois.size());
  const bool slid = config_.method == DetectionMethod::kTraditionalHaar;
  pool.ParallelFor(static_cast<int>(rois.size()), [&](int i) {
    const Candidate& roi = rois[static_cast<std::size_t>(i)];
    RoiOutcome& o = result.rois[static_cast<std::size_t>(i)];
    o.rack_index = roi.rack_index;
    o.T_sensor_rack = roi.T_sensor_rack;
    if (slid) {
      o.cascade_score = roi.score;
      o.accepted = true;
      return;
    }
    o.match_score = roi.score;
    const HaarCascade& cascade = racks_[static_cast<std::size_t>(roi.rack_index)].pipeline.cascade;
    const double period = periods[static_cast<std::size_t>(roi.rack_index)];
    // The cascade's own decision is score >= accept_score(); a slack of k lets a window
    // through that fails only its last k stages (the ICP and leg checks come after).
    const double accept_score = cascade.accept_score() - config_.cascade_slack;
    int attempts = 0;
    bool first = true;
    for (const Candidate& c : candidates) {  // sorted best first
      if (attempts >= config_.roi_attempts) break;
      if (c.rack_index != roi.rack_index) continue;
      if (std::hypot(c.T_sensor_rack.x - roi.T_sensor_rack.x, c.T_sensor_rack.y - roi.T_sensor_rack.y) >
              config_.merge.radius ||
          std::abs(AngleDiff(c.T_sensor_rack.yaw, roi.T_sensor_rack.yaw, period)) > config_.merge.yaw_tolerance) {
        continue;
      }
      ++attempts;
      const CascadeResult cr = cascade.Evaluate(ExtractWindow(points, c.T_sensor_rack, cascade.resolution()));
      const bool accepted = cr.score >= accept_score;
      if (first || accepted) {
        o.T_sensor_rack = c.T_sensor_rack;
        o.match_score = c.score;
        o.cascade_score = cr.score;
        o.accepted = accepted;
        first = false;
      }
      if (accepted) break;
    }
    // The matcher's poses lie on its grid (a raster cell, a heading step), the cascade was
    // trained on windows within half a cell of the truth: a ROI rejected at its best pose
    // is tried at the eight poses roi_jitter cells around it, in the rack's frame.
    if (!first && !o.accepted && config_.roi_jitter > 0.0) {
      const Pose2 base = o.T_sensor_rack;
      const double step = config_.roi_jitter * cascade.resolution();
      const double c = std::cos(base.yaw), s = std::sin(base.yaw);
      for (int a = -1; a <= 1 && !o.accepted; ++a) {
        for (int b = -1; b <= 1 && !o.accepted; ++b) {
          if (a == 0 && b == 0) continue;
          const Pose2 p(base.x + step * (c * a - s * b), base.y + step * (s * a + c * b), base.yaw);
          const CascadeResult cr = cascade.Evaluate(ExtractWindow(points, p, cascade.resolution()));
          if (cr.score >= accept_score) {
            o.T_sensor_rack = p;
            o.cascade_score = cr.score;
            o.accepted = true;
          }
        }
      }
    }
    if (first) {  // the ROI's own pose is not among the candidates (should not happen)
      const CascadeResult cr = cascade.Evaluate(ExtractWindow(points, roi.T_sensor_rack, cascade.resolution()));
      o.cascade_score = cr.score;
      o.accepted = cr.score >= accept_score;
    }
  });
  if (!slid) result.cascade_ms = MsSince(t0);

  // Pose refinement of the accepted ROIs, one slot each.
  t0 = Clock::now();
  std::vector<Detection> refined(rois.size());
  std::vector<char> ok(rois.size(), 0);
  std::vector<LegEvidence> evidence(rois.size());
  pool.ParallelFor(static_cast<int>(rois.size()), [&](int i) {
    RoiOutcome& o = result.rois[static_cast<std::size_t>(i)];
    o.T_refined = o.T_sensor_rack;
    if (!o.accepted) return;
    RoiVerdict verdict = RoiVerdict::kDetected;
    const Rack& rack = racks_[static_cast<std::size_t>(o.rack_index)];
    refined[static_cast<std::size_t>(i)] = Refine(rack, o, points, &verdict);
    o.T_refined = refined[static_cast<std::size_t>(i)].T_sensor_rack;
    o.fit_error = refined[static_cast<std::size_t>(i)].fit_error;
    if (verdict == RoiVerdict::kDetected && scan && config_.check_legs) {
      // Negative evidence: a beam that passes through where a leg should stand refutes
      // the rack, whatever the cascade said; and a rack shows at least two of its legs.
      const LegEvidence ev =
          CheckLegs(*scan, rack.pipeline.model, refined[static_cast<std::size_t>(i)].T_sensor_rack, config_.legs);
      evidence[static_cast<std::size_t>(i)] = ev;
      // Every leg in view that nothing closer hides must show, standing free: legs flush
      // with a wall, on a wider object or without a return do not count.
      if (ev.absent > 0) verdict = RoiVerdict::kLegAbsent;
      else if (ev.present < config_.legs.min_present) verdict = RoiVerdict::kFewLegs;
      else if (ev.in_view - ev.present - ev.occluded > config_.legs.max_unexplained) verdict = RoiVerdict::kUnexplained;
      else if (config_.legs.max_interior >= 0 && ev.interior > config_.legs.max_interior) verdict = RoiVerdict::kInterior;
    }
    o.verdict = verdict;
    ok[static_cast<std::size_t>(i)] = verdict == RoiVerdict::kDetected;
  });
  result.icp_ms = MsSince(t0);
  for (const RoiOutcome& o : result.rois) result.accepted += o.accepted ? 1 : 0;

  // One detection per rack: the best-scored wins (ties: lower fit error, then ROI order).
  std::vector<int> order;
  for (int i = 0; i < static_cast<int>(rois.size()); ++i) {
    if (ok[static_cast<std::size_t>(i)]) order.push_back(i);
  }
  // Two racks cannot share a leg: detections with a leg where another has one conflict.
  // A phantom pieced together from neighbours' legs conflicts with each of them, so the
  // detections with the fewest conflicts go first, then those with more legs standing free
  // (a phantom that borrows a wall for legs shows fewer), then the cascade's score.
  const auto legs_of = [&](int i) {
    LegDiscs legs;
    const RackModel& model =
        racks_[static_cast<std::size_t>(result.rois[static_cast<std::size_t>(i)].rack_index)].pipeline.model;
    for (const RackLeg& leg : model.legs) {
      legs.emplace_back(refined[static_cast<std::size_t>(i)].T_sensor_rack * leg.center, leg.size / 2);
    }
    return legs;
  };
  const auto share_leg = [&](const LegDiscs& a, const LegDiscs& b) {
    for (const auto& [ca, ha] : a) {
      for (const auto& [cb, hb] : b) {
        if ((ca - cb).norm() < ha + hb + config_.leg_clearance) return true;
      }
    }
    return false;
  };
  const auto centre_distance = [&](int a, int b) {
    const Pose2& ta = refined[static_cast<std::size_t>(a)].T_sensor_rack;
    const Pose2& tb = refined[static_cast<std::size_t>(b)].T_sensor_rack;
    return std::hypot(ta.x - tb.x, ta.y - tb.y);
  };
  std::vector<LegDiscs> legs(rois.size());
  for (int i : order) legs[static_cast<std::size_t>(i)] = legs_of(i);
  // Two legs cannot stand in one place. Detections with a leg in the same spot (not merely
  // touching: centres closer than coincident_leg of their summed half sizes) exclude each
  // other: one of them is a phantom pieced together from its neighbours' legs. Of each
  // group of such detections the consistent subset that explains the most legs standing
  // free is kept (ties: fewer legs flush with a wall, then the smaller sum of fit errors,
  // each relative to its range's limit, then the lower ROI indices). Detections of one rack
  // (closer than duplicate_radius) are one hypothesis here, represented by the first in ROI
  // order; the duplicate step below chooses among them.
  ExcludeCoincidentRacks(order, refined, evidence, legs, result.rois, config_);
  // Conflicts are counted per rack, not per ROI: several ROIs on one rack are one conflict.
  std::vector<int> conflicts(rois.size(), 0);
  for (int i : order) {
    std::vector<int> counted;
    for (int j : order) {
      if (i == j || centre_distance(i, j) < config_.duplicate_radius ||
          !share_leg(legs[static_cast<std::size_t>(i)], legs[static_cast<std::size_t>(j)])) {
        continue;
      }
      bool same_rack = false;
      for (int c : counted) same_rack = same_rack || centre_distance(c, j) < config_.duplicate_radius;
      if (!same_rack) counted.push_back(j);
    }
    conflicts[static_cast<std::size_t>(i)] = static_cast<int>(counted.size());
  }
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    const std::size_t ua = static_cast<std::size_t>(a), ub = static_cast<std::size_t>(b);
    if (conflicts[ua] != conflicts[ub]) return conflicts[ua] < conflicts[ub];
    if (evidence[ua].flush != evidence[ub].flush) return evidence[ua].flush < evidence[ub].flush;
    if (evidence[ua].present != evidence[ub].present) return evidence[ua].present > evidence[ub].present;
    if (refined[ua].score != refined[ub].score) return refined[ua].score > refined[ub].score;
    return refined[ua].fit_error < refined[ub].fit_error;
  });
  std::vector<int> kept_rois;
  for (int i : order) {
    Detection d = refined[static_cast<std::size_t>(i)];
    bool duplicate = false;
    for (const Detection& kept : result.detections) {
      if (std::hypot(kept.T_sensor_rack.x - d.T_sensor_rack.x, kept.T_sensor_rack.y - d.T_sensor_rack.y) <
          config_.duplicate_radius) {
        duplicate = true;
        break;
      }
    }
    if (duplicate) {
      result.rois[static_cast<std::size_t>(i)].verdict = RoiVerdict::kDuplicate;
      continue;
    }
    // A detection gives way to one it shares a leg with only if that one is better
    // explained: fewer conflicts or fewer legs flush with a wall. Two equally good ones
    // stay (two racks standing side by side with touching legs).
    bool explained_away = false;
    for (int k : kept_rois) {
      const std::size_t ui = static_cast<std::size_t>(i), uk = static_cast<std::size_t>(k);
      if ((conflicts[uk] < conflicts[ui] || evidence[uk].flush < evidence[ui].flush) &&
          share_leg(legs[ui], legs[uk])) {
        explained_away = true;
      }
    }
    if (explained_away) {
      result.rois[static_cast<std::size_t>(i)].verdict = RoiVerdict::kExplainedAway;
      continue;
    }
    kept_rois.push_back(i);
    const double period = periods[static_cast<std::size_t>(result.rois[static_cast<std::size_t>(i)].rack_index)];
    std::optional<double> prior;
    if (hint.T_sensor_rack) prior = hint.T_sensor_rack->yaw;
    d.T_sensor_rack.yaw = CanonicalYaw(d.T_sensor_rack.yaw, period, prior);
    result.detections.push_back(d);
  }
  return result;
}

}  // namespace rackdet
