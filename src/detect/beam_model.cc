// The rack model against the scan's beams (see beam_model.h).
#include "rackdet/detect/beam_model.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace rackdet {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The ray's entry into the axis-aligned square |q_x|, |q_y| <= half about the origin, the ray
// being q = o + t d in the square's frame: t of the entry (inf: no hit, or the origin is
// inside) and which axis the entry face is normal to (0 x, 1 y).
double EnterSquare(const Point2& o, const Point2& d, double half, int* axis) {
  double enter = -kInf, exit = kInf;
  for (int a = 0; a < 2; ++a) {
    if (std::abs(d[a]) < 1e-15) {
      if (std::abs(o[a]) > half) return kInf;
      continue;
    }
    const double t1 = (-half - o[a]) / d[a];
    const double t2 = (half - o[a]) / d[a];
    const double lo = std::min(t1, t2), hi = std::max(t1, t2);
    if (lo > enter) enter = lo, *axis = a;
    exit = std::min(exit, hi);
  }
  if (enter > exit || !(enter > 0.0)) return kInf;
  return enter;
}

// The first t > 0 at which o + t d meets the circle of `radius` about the origin (inf: none,
// or the origin is inside).
double EnterCircle(const Point2& o, const Point2& d, double radius) {
  const double b = o.dot(d);
  const double c = o.squaredNorm() - radius * radius;
  if (c <= 0.0) return kInf;
  const double disc = b * b - c;
  if (disc < 0.0) return kInf;
  const double t = -b - std::sqrt(disc);
  return t > 0.0 ? t : kInf;
}

// The first t > 0 at which the ray t d from the origin meets the segment a-b (inf: none).
double EnterSegment(const Point2& a, const Point2& b, const Point2& d) {
  const Point2 e = b - a;
  const double den = d.x() * e.y() - d.y() * e.x();
  if (std::abs(den) < 1e-15) return kInf;
  const double t = (a.x() * e.y() - a.y() * e.x()) / den;
  const double u = (a.x() * d.y() - a.y() * d.x()) / den;
  return t > 0.0 && u >= 0.0 && u <= 1.0 ? t : kInf;
}

constexpr double kSqrt2 = 1.4142135623730951;

}  // namespace

double RangeNoise::Sigma(double range) const {
  const double proportional = sigma_rel * range;
  return std::sqrt(sigma * sigma + proportional * proportional);  // no hypot: in the fit's loop
}

void BeamDirections(const Scan& scan, const std::vector<int>& beams, Points2* dirs) {
  dirs->resize(beams.size());
  const Point2 turn(std::cos(scan.angle_increment), std::sin(scan.angle_increment));
  for (std::size_t k = 0; k < beams.size(); ++k) {
    if (k > 0 && beams[k] == beams[k - 1] + 1) {
      const Point2& p = (*dirs)[k - 1];
      (*dirs)[k] = Point2(turn.x() * p.x() - turn.y() * p.y(), turn.y() * p.x() + turn.x() * p.y());
      continue;
    }
    const double a = scan.Angle(static_cast<std::size_t>(beams[k]));
    (*dirs)[k] = Point2(std::cos(a), std::sin(a));
  }
}

PlacedRackModel::PlacedRackModel(const RackModel& rack, const Pose2& T_sensor_rack) {
  Place(rack, T_sensor_rack);
}

void PlacedRackModel::Reserve(std::size_t legs, std::size_t panels) {
  centers_.reserve(legs);
  panels_.reserve(panels);
}

void PlacedRackModel::Place(const RackModel& rack, const Pose2& T_sensor_rack) {
  rack_ = &rack;
  T_ = T_sensor_rack;
  c_ = std::cos(T_.yaw);
  s_ = std::sin(T_.yaw);
  const PointTransform to_sensor(T_);
  centers_.resize(rack.legs.size());
  for (std::size_t i = 0; i < rack.legs.size(); ++i) centers_[i] = to_sensor(rack.legs[i].center);
  panels_.resize(rack.panels.size());
  for (std::size_t i = 0; i < rack.panels.size(); ++i)
    panels_[i] = {to_sensor(rack.panels[i].a), to_sensor(rack.panels[i].b)};
}

RayOnRack PlacedRackModel::Cast(const Point2& dir) const {
  RayOnRack out;
  if (!rack_) return out;
  double best = kInf;
  Point2 normal = Point2::Zero();  // sensor frame, facing the ray once chosen
  // The ray in the rack's axes: a square leg is axis-aligned there.
  const Point2 dir_rack(c_ * dir.x() + s_ * dir.y(), -s_ * dir.x() + c_ * dir.y());
  for (std::size_t i = 0; i < rack_->legs.size(); ++i) {
    const RackLeg& leg = rack_->legs[i];
    const double half = 0.5 * leg.size;
    const Point2& c = centers_[i];
    // A ray whose line passes the leg's centre further than the leg's outer radius misses
    // it: skipped before the exact test (with a margin far beyond rounding, so that no ray
    // the exact test would let hit is skipped).
    const double outer = leg.shape == RackLeg::Shape::kRound ? half : kSqrt2 * half;
    if (std::abs(c.x() * dir.y() - c.y() * dir.x()) > outer * (1.0 + 1e-9) + 1e-12) continue;
    if (leg.shape == RackLeg::Shape::kRound) {
      const double t = EnterCircle(-c, dir, half);
      if (t >= best) continue;
      best = t;
      out.what = RayOnRack::What::kLeg;
      out.leg = static_cast<int>(i);
      out.face = -1;
      out.edge_distance = kInf;
      normal = (t * dir - c) / half;
      continue;
    }
    // The sensor origin relative to the leg's centre, in the rack's axes.
    const Point2 o_rack(-(c_ * c.x() + s_ * c.y()), -(-s_ * c.x() + c_ * c.y()));
    int axis = 0;
    const double t = EnterSquare(o_rack, dir_rack, half, &axis);
    if (t >= best) continue;
    best = t;
    const int other = 1 - axis;
    const double sign = dir_rack[axis] > 0.0 ? -1.0 : 1.0;  // the face's outward normal
    Point2 n_rack = Point2::Zero();
    n_rack[axis] = sign;
    out.what = RayOnRack::What::kLeg;
    out.leg = static_cast<int>(i);
    out.face = 2 * axis + (sign > 0.0 ? 0 : 1);
    out.edge_distance = half - std::abs(o_rack[other] + t * dir_rack[other]);
    normal = Point2(c_ * n_rack.x() - s_ * n_rack.y(), s_ * n_rack.x() + c_ * n_rack.y());
  }
  for (const auto& [a, b] : panels_) {
    const double t = EnterSegment(a, b, dir);
    if (t >= best) continue;
    best = t;
    out = RayOnRack{};
    out.what = RayOnRack::What::kPanel;
  }
  if (out.what == RayOnRack::What::kNothing) return out;
  out.range = best;
  if (out.what == RayOnRack::What::kPanel) return out;
  const double nd = normal.dot(dir);  // < 0: the surface faces the ray
  out.cos_incidence = -nd;
  if (!(nd < 0.0)) {  // a tangent: the range does not move smoothly with the pose
    out.gradient.setZero();
    return out;
  }
  const Point2 arm = best * dir - Point2(T_.x, T_.y);
  out.gradient = Eigen::Vector3d(normal.x(), normal.y(),
                                 normal.y() * arm.x() - normal.x() * arm.y()) / nd;
  return out;
}

RayOnRack PlacedRackModel::CastAt(const Point2& dir, int leg_index, int face) const {
  RayOnRack out;
  if (!rack_ || leg_index < 0 || static_cast<std::size_t>(leg_index) >= rack_->legs.size())
    return out;
  const RackLeg& leg = rack_->legs[static_cast<std::size_t>(leg_index)];
  const Point2& c = centers_[static_cast<std::size_t>(leg_index)];
  const double half = 0.5 * leg.size;
  double t = kInf;
  Point2 normal;
  if (leg.shape == RackLeg::Shape::kRound) {
    t = EnterCircle(-c, dir, half);
    if (t == kInf) {
      // Past the silhouette: the range of the ray's closest approach to the circle, which
      // meets the circle's range at the tangent, so that a fit's cost stays continuous.
      const double along = c.dot(dir);
      if (!(along > 0.0) || !(c.squaredNorm() > half * half)) return out;
      out.what = RayOnRack::What::kLeg;
      out.leg = leg_index;
      out.range = along;
      out.edge_distance = kInf;
      const Point2 arm = c - Point2(T_.x, T_.y);
      out.gradient = Eigen::Vector3d(dir.x(), dir.y(), dir.y() * arm.x() - dir.x() * arm.y());
      return out;  // cos_incidence 0: a tangent or beyond
    }
    normal = (t * dir - c) / half;
  } else {
    if (face < 0 || face > 3) return out;
    const int axis = face / 2;
    Point2 n_rack = Point2::Zero();
    n_rack[axis] = face % 2 == 0 ? 1.0 : -1.0;
    normal = Point2(c_ * n_rack.x() - s_ * n_rack.y(), s_ * n_rack.x() + c_ * n_rack.y());
    const double nd = normal.dot(dir);
    if (!(nd < 0.0)) return out;
    t = normal.dot(c + half * normal) / nd;  // the line n.q = n.(c + half n)
    if (!(t > 0.0)) return out;
  }
  out.what = RayOnRack::What::kLeg;
  out.leg = leg_index;
  out.face = leg.shape == RackLeg::Shape::kRound ? -1 : face;
  out.range = t;
  out.edge_distance = kInf;
  const double nd = normal.dot(dir);
  out.cos_incidence = -nd;
  if (!(nd < 0.0)) return out;
  const Point2 arm = t * dir - Point2(T_.x, T_.y);
  out.gradient = Eigen::Vector3d(normal.x(), normal.y(),
                                 normal.y() * arm.x() - normal.x() * arm.y()) / nd;
  return out;
}

double PlacedRackModel::LegReach(std::size_t leg_index, const Point2& dir,
                                 Eigen::Vector3d* gradient) const {
  const RackLeg& leg = rack_->legs[leg_index];
  const Point2& c = centers_[leg_index];
  const Point2 origin(T_.x, T_.y);
  // s(v) = cross(v, dir) is a point's signed distance from the ray's line; a point v moving
  // with the rack has d s / d(x, y, yaw) = (dir_y, -dir_x, -dir.(v - t)).
  const auto s_grad = [&](const Point2& v) {
    return Eigen::Vector3d(dir.y(), -dir.x(), -dir.dot(v - origin));
  };
  const double half = 0.5 * leg.size;
  if (leg.shape == RackLeg::Shape::kRound) {
    const double cross = c.x() * dir.y() - c.y() * dir.x();
    if (gradient) *gradient = (cross < 0.0 ? 1.0 : -1.0) * s_grad(c);  // of half - |cross|
    return half - std::abs(cross);
  }
  // A square: its corners' distances from the line; it is cleared by moving the nearer
  // extreme corner across it.
  Point2 lo_v = c, hi_v = c;
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const double a : {-half, half}) {
    for (const double b : {-half, half}) {
      const Point2 v(c.x() + c_ * a - s_ * b, c.y() + s_ * a + c_ * b);
      const double sv = v.x() * dir.y() - v.y() * dir.x();
      if (sv < lo) lo = sv, lo_v = v;
      if (sv > hi) hi = sv, hi_v = v;
    }
  }
  if (hi <= -lo) {
    if (gradient) *gradient = s_grad(hi_v);
    return hi;
  }
  if (gradient) *gradient = -s_grad(lo_v);
  return -lo;
}

void PlacedRackModel::BeamsNearLegs(const Scan& scan, double margin,
                                    std::vector<int>* beams) const {
  if (!rack_ || !(scan.angle_increment > 0.0)) return;
  const std::size_t first = beams->size();
  const long n = static_cast<long>(scan.ranges.size());
  const double inc = scan.angle_increment;
  for (std::size_t i = 0; i < rack_->legs.size(); ++i) {
    const RackLeg& leg = rack_->legs[i];
    const double reach =
        0.5 * leg.size * (leg.shape == RackLeg::Shape::kSquare ? std::sqrt(2.0) : 1.0) + margin;
    const double dist = centers_[i].norm();
    if (!(dist > reach)) continue;
    const double half_angle = std::asin(reach / dist);
    const double centre = std::atan2(centers_[i].y(), centers_[i].x());
    // The leg's angular interval relative to angle_min, in [0, 2 pi); and once more a turn
    // lower, for an interval that crosses angle_min from below.
    double rel = std::fmod(centre - half_angle - scan.angle_min, 2.0 * kPi);
    if (rel < 0.0) rel += 2.0 * kPi;
    for (const double lo : {rel, rel - 2.0 * kPi}) {
      const long k0 = std::max(0L, static_cast<long>(std::ceil(lo / inc)));
      const long k1 = std::min(n - 1, static_cast<long>(std::floor((lo + 2.0 * half_angle) / inc)));
      for (long k = k0; k <= k1; ++k) beams->push_back(static_cast<int>(k));
    }
  }
  std::sort(beams->begin() + static_cast<long>(first), beams->end());
  beams->erase(std::unique(beams->begin() + static_cast<long>(first), beams->end()), beams->end());
}

}  // namespace rackdet
