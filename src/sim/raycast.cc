#include "rackdet/sim/raycast.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <stdexcept>

namespace rackdet {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

double Cross(const Point2& a, const Point2& b) { return a.x() * b.y() - a.y() * b.x(); }

// Nearest t >= 0 where origin + t * dir meets the circle, or inf. A circle that contains the
// origin is never hit: a sensor inside an object sees nothing of it.
double IntersectCircle(const RaycastScene::Circle& c, const Point2& origin, const Point2& dir) {
  const Point2 f = origin - c.center;
  const double b = f.dot(dir);
  if (b > 0.0) return kInf;  // moving away from the centre: outside it can never hit
  const double cc = f.squaredNorm() - c.radius * c.radius;
  if (cc <= 0.0) return kInf;
  const double disc = b * b - cc;
  if (disc < 0.0) return kInf;
  // The roots multiply to cc > 0, so both lie on one side; the near one is the visible face.
  const double t = -b - std::sqrt(disc);
  return t >= 0.0 ? t : kInf;
}

// Where origin + t * dir crosses the segment, or inf. A ray parallel to the segment (seen
// edge-on) does not hit it; the end points are included (with a tolerance that closes the
// rounding gap at a shared corner).
double IntersectSegment(const RaycastScene::Segment& s, const Point2& origin, const Point2& dir) {
  const Point2 e = s.b - s.a;
  double denom = Cross(dir, e);
  if (denom * denom <= 1e-30 * e.squaredNorm()) return kInf;
  const Point2 w = s.a - origin;
  double t_num = Cross(w, e);
  double u_num = Cross(w, dir);
  // t = t_num / denom, u = u_num / denom; the tests are done before dividing.
  if (denom < 0.0) {
    denom = -denom;
    t_num = -t_num;
    u_num = -u_num;
  }
  constexpr double kTol = 1e-12;
  if (t_num < 0.0 || u_num < -kTol * denom || u_num > (1.0 + kTol) * denom) return kInf;
  return t_num / denom;
}

// The primitive p of the scene's combined order: circles first, then segments. Brute force
// and binned casting both visit primitives in this order and keep the first strict minimum,
// so ties resolve identically.
void TestPrimitive(const RaycastScene& scene, std::size_t p, const Point2& origin,
                   const Point2& dir, RayHit& best) {
  const std::size_t nc = scene.circles.size();
  double t;
  int object;
  if (p < nc) {
    t = IntersectCircle(scene.circles[p], origin, dir);
    object = scene.circles[p].object;
  } else {
    t = IntersectSegment(scene.segments[p - nc], origin, dir);
    object = scene.segments[p - nc].object;
  }
  if (t < best.range) {
    best.range = t;
    best.object = object;
    best.primitive = static_cast<int>(p);
  }
}

}  // namespace

void RaycastScene::AddCircle(const Point2& c, double r, int object) {
  circles.push_back({c, r, object});
}

void RaycastScene::AddSegment(const Point2& a, const Point2& b, int object) {
  segments.push_back({a, b, object});
}

void RaycastScene::AddBox(const Pose2& T_world_box, double half_x, double half_y, int object) {
  const Point2 c[4] = {T_world_box * Point2(half_x, half_y), T_world_box * Point2(-half_x, half_y),
                       T_world_box * Point2(-half_x, -half_y),
                       T_world_box * Point2(half_x, -half_y)};
  for (int k = 0; k < 4; ++k) AddSegment(c[k], c[(k + 1) % 4], object);
}

namespace {

void AddRackTagged(RaycastScene& scene, const RackModel& rack, const Pose2& T_world_rack,
                   int object, bool per_part) {
  for (std::size_t k = 0; k < rack.legs.size(); ++k) {
    const RackLeg& leg = rack.legs[k];
    const int id = per_part ? RackPartObject(object, static_cast<int>(k)) : object;
    if (leg.shape == RackLeg::Shape::kRound) {
      scene.AddCircle(T_world_rack * leg.center, leg.size / 2.0, id);
    } else {
      // A square leg is aligned with the rack axes: a box at the leg centre, rack yaw.
      const Point2 c = T_world_rack * leg.center;
      scene.AddBox(Pose2(c.x(), c.y(), T_world_rack.yaw), leg.size / 2.0, leg.size / 2.0, id);
    }
  }
  const int panel_id = per_part ? RackPartObject(object, kRackPanelPart) : object;
  for (const RackPanel& panel : rack.panels) {
    scene.AddSegment(T_world_rack * panel.a, T_world_rack * panel.b, panel_id);
  }
}

}  // namespace

void RaycastScene::AddRack(const RackModel& rack, const Pose2& T_world_rack, int object) {
  AddRackTagged(*this, rack, T_world_rack, object, false);
}

void RaycastScene::AddRackParts(const RackModel& rack, const Pose2& T_world_rack, int rack_index) {
  if (rack.legs.size() > static_cast<std::size_t>(kRackPanelPart)) {
    throw std::invalid_argument("AddRackParts: rack '" + rack.name + "' has more than " +
                                std::to_string(kRackPanelPart) + " legs");
  }
  AddRackTagged(*this, rack, T_world_rack, rack_index, true);
}

RayHit CastRay(const RaycastScene& scene, const Point2& origin, const Point2& direction) {
  RayHit best;
  for (std::size_t p = 0; p < scene.size(); ++p) TestPrimitive(scene, p, origin, direction, best);
  return best;
}

std::vector<RayHit> CastRays(const RaycastScene& scene, const Point2& origin,
                             const std::vector<double>& angles) {
  // Angular bins over [-pi, pi); each primitive goes into every bin its subtended arc (plus a
  // margin far above rounding) touches, so a ray only tests the primitives of its bin.
  constexpr int kBins = 2048;
  constexpr double kMargin = 1e-6;  // [rad]
  const double bin_per_rad = kBins / (2.0 * kPi);
  auto bin_of = [&](double a) {
    int b = static_cast<int>(std::floor((WrapAngle(a) + kPi) * bin_per_rad));
    return std::clamp(b, 0, kBins - 1);
  };

  const std::size_t n = scene.size();
  const std::size_t nc = scene.circles.size();
  // Per primitive: first bin and bin count (wrapping), or count 0 when it can never be hit.
  std::vector<int> first(n, 0), count(n, 0);
  for (std::size_t p = 0; p < n; ++p) {
    double lo, hi;
    if (p < nc) {
      const auto& c = scene.circles[p];
      const Point2 d = c.center - origin;
      const double dist = d.norm();
      if (dist <= c.radius) continue;  // contains the origin: never hit (IntersectCircle)
      const double mid = std::atan2(d.y(), d.x());
      const double half = std::asin(std::min(1.0, c.radius / dist));
      lo = mid - half;
      hi = mid + half;
    } else {
      const auto& s = scene.segments[p - nc];
      const Point2 da = s.a - origin, db = s.b - origin;
      const Point2 e = s.b - s.a;
      const double len2 = e.squaredNorm();
      const double u = len2 > 0.0 ? std::clamp(-da.dot(e) / len2, 0.0, 1.0) : 0.0;
      if ((da + u * e).norm() < 1e-9) {
        // The origin lies on the segment: its arc is ambiguous, test it for every ray.
        first[p] = 0;
        count[p] = kBins;
        continue;
      }
      const double aa = std::atan2(da.y(), da.x());
      const double delta = AngleDiff(std::atan2(db.y(), db.x()), aa);  // the arc is < pi
      lo = std::min(aa, aa + delta);
      hi = std::max(aa, aa + delta);
    }
    lo -= kMargin;
    hi += kMargin;
    const double span = hi - lo;
    if (span >= 2.0 * kPi - 2.0 / bin_per_rad) {
      first[p] = 0;
      count[p] = kBins;
      continue;
    }
    const int b0 = bin_of(lo);
    int b1 = bin_of(hi);
    if (b1 < b0) b1 += kBins;
    first[p] = b0;
    count[p] = std::min(kBins, b1 - b0 + 1);
  }

  // Compressed rows: each bin's primitives in increasing index order.
  std::vector<int> offsets(kBins + 1, 0);
  for (std::size_t p = 0; p < n; ++p) {
    for (int k = 0; k < count[p]; ++k) ++offsets[(first[p] + k) % kBins + 1];
  }
  for (int b = 0; b < kBins; ++b) offsets[b + 1] += offsets[b];
  std::vector<int> fill(offsets.begin(), offsets.end() - 1);
  std::vector<std::size_t> items(static_cast<std::size_t>(offsets[kBins]));
  for (std::size_t p = 0; p < n; ++p) {
    for (int k = 0; k < count[p]; ++k) items[fill[(first[p] + k) % kBins]++] = p;
  }

  std::vector<RayHit> hits(angles.size());
  for (std::size_t r = 0; r < angles.size(); ++r) {
    const Point2 dir(std::cos(angles[r]), std::sin(angles[r]));
    const int b = bin_of(angles[r]);
    RayHit best;
    for (int k = offsets[b]; k < offsets[b + 1]; ++k)
      TestPrimitive(scene, items[k], origin, dir, best);
    hits[r] = best;
  }
  return hits;
}

}  // namespace rackdet
