#include "rackdet/detect/leg_checks.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <vector>

#include <Eigen/Eigenvalues>

namespace rackdet {
namespace {

constexpr int kMaxSideBeams = 24;  // examined on each side of a leg by IsFlush

// A leg of the rack as the sensor sees it.
struct LegView {
  double range, bearing, half;
  double outer;  ///< [m] half the widest silhouette the leg can cast
};

// What the beams through a leg's core returned.
struct CoreBeams {
  int support = 0, through = 0, closer = 0, beams = 0;
  Point2 support_sum = Point2::Zero();  ///< [m] sum of the supporting returns
};

// True when the returns beside a leg continue the surface its support returns lie on: the
// "leg" is a stretch of a wall or a panel. Each side is examined over `silhouette_span`
// beyond the edge, after one guard beam for mixed pixels. A side whose returns are mostly
// clearly closer than the leg is hidden by an occluder and tells nothing. On the others a
// surface must return nearly every beam (a neighbouring rack's leg beside this one covers
// a few beams, then the background shows: a silhouette). One line is fitted through the
// returns of those sides: a free-standing post is in front of it, a stretch of wall on it.
bool IsFlush(const Scan& scan, const ScanPoints& points, double bearing, double edge_angle,
             const Point2& support, const LegCheckConfig& config, Points2* surface_buffer,
             Points2* near_buffer) {
  constexpr double kReach = 0.6;  // [m] side returns farther from the leg are another object
  const double step = std::abs(scan.angle_increment);
  const double support_range = support.norm();
  const int beams =
      std::clamp(static_cast<int>(std::ceil(config.silhouette_span / (support_range * step))), 3,
                 kMaxSideBeams);
  Points2& surface = *surface_buffer;
  surface.clear();
  for (const double side : {-1.0, 1.0}) {
    Points2& near = *near_buffer;
    near.clear();
    int closer = 0, examined = 0;
    for (int k = 1; k <= beams; ++k) {
      const double a = bearing + side * (edge_angle + (k + 1) * step);
      const long i = std::lround((a - scan.angle_min) / scan.angle_increment);
      if (i < 0 || i >= static_cast<long>(scan.ranges.size())) continue;
      ++examined;
      const std::size_t u = static_cast<std::size_t>(i);
      if (!scan.IsValid(u)) continue;
      const double r = scan.ranges[u];
      if (r < support_range - config.silhouette_margin) {
        ++closer;
        continue;
      }
      const Point2& p = points.AtBeam(u);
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
double ObservedWidth(const Scan& scan, const ScanPoints& points, double bearing, const Point2& support,
                     const LegCheckConfig& config) {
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
  return (points.AtBeam(static_cast<std::size_t>(hi)) - points.AtBeam(static_cast<std::size_t>(lo))).norm();
}

// Another leg of the same rack in front of leg l (whose examined core is `core` [rad])
// hides it.
bool HiddenByAnotherLeg(const std::vector<LegView>& views, std::size_t l, double core) {
  const LegView& v = views[l];
  bool hidden = false;
  for (std::size_t o = 0; o < views.size(); ++o) {
    if (o == l || views[o].range >= v.range) continue;
    const double w = std::asin(std::min(1.0, views[o].half / views[o].range));
    if (std::abs(AngleDiff(views[o].bearing, v.bearing)) < w + core) hidden = true;
  }
  return hidden;
}

// The beams within `core` [rad] of a leg's bearing, at half a beam spacing so that none is
// skipped: which of them return from its near face, from beyond it or from in front.
CoreBeams ExamineCore(const Scan& scan, const ScanPoints& points, const LegView& v, double core,
                      double fov_min, double fov_max, const LegCheckConfig& config) {
  CoreBeams cb;
  const double near_face = v.range - v.half;
  for (double a = v.bearing - core; a <= v.bearing + core + 1e-12; a += std::abs(scan.angle_increment) / 2) {
    if (a < fov_min || a > fov_max) continue;
    const long i = std::lround((a - scan.angle_min) / scan.angle_increment);
    if (i < 0 || i >= static_cast<long>(scan.ranges.size())) continue;
    ++cb.beams;
    const float r = scan.ranges[static_cast<std::size_t>(i)];
    const bool no_echo = std::isinf(r) || (std::isfinite(r) && r > scan.range_max);
    if (scan.IsValid(static_cast<std::size_t>(i))) {
      if (std::abs(r - near_face) <= config.support_distance) {
        ++cb.support;
        cb.support_sum += points.AtBeam(static_cast<std::size_t>(i));
      }
      else if (r > v.range + v.half + config.through_margin) ++cb.through;
      else if (r < near_face) ++cb.closer;
    } else if (no_echo) {
      ++cb.through;
    }
  }
  return cb;
}

}  // namespace

namespace internal {

// CheckLegs' working memory (LegCheckScratch).
struct LegCheckBuffers {
  std::vector<LegView> views;
  Points2 surface, near;
};

}  // namespace internal

LegCheckScratch::LegCheckScratch() : impl_(std::make_unique<internal::LegCheckBuffers>()) {}
LegCheckScratch::~LegCheckScratch() = default;
LegCheckScratch::LegCheckScratch(LegCheckScratch&&) noexcept = default;
LegCheckScratch& LegCheckScratch::operator=(LegCheckScratch&&) noexcept = default;

void LegCheckScratch::Reserve(std::size_t legs) {
  internal::LegCheckBuffers& b = buffers();
  b.views.reserve(legs);
  b.surface.reserve(2 * kMaxSideBeams);  // their bounds: grown once
  b.near.reserve(kMaxSideBeams);
}

internal::LegCheckBuffers& LegCheckScratch::buffers() {
  if (impl_ == nullptr) impl_ = std::make_unique<internal::LegCheckBuffers>();  // moved from
  return *impl_;
}

int CountInteriorReturns(const Points2& points_sensor, const RackModel& rack, const Pose2& T_sensor_rack,
                         double margin) {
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
  for (const Point2& p_sensor : points_sensor) {
    const Point2 p = T_rack_sensor * p_sensor;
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

int CountInteriorReturns(const Scan& scan, const RackModel& rack, const Pose2& T_sensor_rack, double margin) {
  return CountInteriorReturns(ScanToPoints(scan), rack, T_sensor_rack, margin);
}

LegEvidence CheckLegs(const Scan& scan, const ScanPoints& points, const RackModel& rack,
                      const Pose2& T_sensor_rack, const LegCheckConfig& config) {
  LegCheckScratch scratch;
  return CheckLegs(scan, points, rack, T_sensor_rack, config, &scratch);
}

LegEvidence CheckLegs(const Scan& scan, const ScanPoints& points, const RackModel& rack,
                      const Pose2& T_sensor_rack, const LegCheckConfig& config,
                      LegCheckScratch* scratch) {
  LegEvidence ev;
  if (scan.ranges.empty() || scan.angle_increment == 0.0) return ev;
  internal::LegCheckBuffers& b = scratch->buffers();
  std::vector<LegView>& views = b.views;
  views.clear();
  scratch->Reserve(rack.legs.size());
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
    if (HiddenByAnotherLeg(views, l, core)) {
      ++ev.unknown;
      continue;
    }
    ++ev.in_view;
    const CoreBeams cb = ExamineCore(scan, points, v, core, fov_min, fov_max, config);
    if (cb.beams == 0) ++ev.unknown;
    else if (cb.support > 0 &&
             IsFlush(scan, points, v.bearing, std::asin(std::min(1.0, v.outer / v.range)),
                     cb.support_sum / cb.support, config, &b.surface, &b.near))
      ++ev.flush;
    else if (cb.support > 0 && config.max_width_excess >= 0.0 &&
             ObservedWidth(scan, points, v.bearing, cb.support_sum / cb.support, config) >
                 2.0 * v.outer + config.max_width_excess + 2.0 * v.range * std::abs(scan.angle_increment))
      ++ev.wide;
    else if (cb.support > 0) ++ev.present;
    else if (cb.through > 0) ++ev.absent;
    else if (cb.closer > 0) ++ev.occluded;
    else ++ev.unknown;
  }
  ev.interior = CountInteriorReturns(points.points, rack, T_sensor_rack, config.interior_margin);
  return ev;
}

LegEvidence CheckLegs(const Scan& scan, const RackModel& rack, const Pose2& T_sensor_rack,
                      const LegCheckConfig& config) {
  return CheckLegs(scan, ScanToBeamPoints(scan), rack, T_sensor_rack, config);
}

}  // namespace rackdet
