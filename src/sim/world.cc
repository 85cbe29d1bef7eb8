#include "sim/internal/world.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "sim/internal/sim_common.h"

namespace rackdet::internal {

namespace {
constexpr double kInf = std::numeric_limits<double>::infinity();
}  // namespace

RackExtent ExtentOf(const RackModel& rack) {
  RackExtent e;
  double min_x = kInf, max_x = -kInf, min_y = kInf, max_y = -kInf;
  for (const RackLeg& leg : rack.legs) {
    e.half_x = std::max(e.half_x, std::abs(leg.center.x()) + leg.size / 2.0);
    e.half_y = std::max(e.half_y, std::abs(leg.center.y()) + leg.size / 2.0);
    min_x = std::min(min_x, leg.center.x());
    max_x = std::max(max_x, leg.center.x());
    min_y = std::min(min_y, leg.center.y());
    max_y = std::max(max_y, leg.center.y());
  }
  for (const RackPanel& p : rack.panels) {
    for (const Point2& q : {p.a, p.b}) {
      e.half_x = std::max(e.half_x, std::abs(q.x()));
      e.half_y = std::max(e.half_y, std::abs(q.y()));
    }
  }
  if (!rack.legs.empty()) {
    e.spacing_x = max_x - min_x;
    e.spacing_y = max_y - min_y;
  }
  return e;
}

bool Overlaps(const Rect& r, const Point2& c, double radius) {
  const Point2 p = r.T_world_rect.Inverse() * c;
  const Point2 q(std::clamp(p.x(), -r.half_x, r.half_x), std::clamp(p.y(), -r.half_y, r.half_y));
  return (p - q).norm() < radius;
}

bool IsFree(const World& w, const Point2& c, double radius) {
  for (const Rect& r : w.occupied) {
    if (Overlaps(r, c, radius)) return false;
  }
  return true;
}

void Occupy(World& w, const Pose2& T, double half_x, double half_y) {
  w.occupied.push_back({T, half_x, half_y});
}

void AddWall(World& w, const Point2& a, const Point2& b) {
  w.statics.AddSegment(a, b, kBeamClutter);
  const Point2 mid = (a + b) / 2.0;
  const Point2 d = b - a;
  Occupy(w, Pose2(mid.x(), mid.y(), std::atan2(d.y(), d.x())), d.norm() / 2.0, 0.05);
}

void AddRoomWalls(World& w, double hx, double hy, double door) {
  AddWall(w, Point2(-hx, -hy), Point2(hx, -hy));
  AddWall(w, Point2(hx, -hy), Point2(hx, hy));
  AddWall(w, Point2(hx, hy), Point2(door + 1.5, hy));
  AddWall(w, Point2(door, hy), Point2(-hx, hy));
  AddWall(w, Point2(-hx, hy), Point2(-hx, -hy));
}

void PlaceRack(World& w, const std::vector<RackModel>& models, int model, const Pose2& T) {
  const int index = static_cast<int>(w.racks.size());
  w.racks.push_back({model, T});
  w.statics.AddRackParts(models[static_cast<std::size_t>(model)], T, index);
  const RackExtent e = ExtentOf(models[static_cast<std::size_t>(model)]);
  Occupy(w, T, e.half_x + 0.25, e.half_y + 0.25);  // keep clutter a little away
  w.rack_footprints.push_back({T, e.half_x, e.half_y});
}

// Four legs at (+-sx/2, +-sy/2) of T: tables and chairs.
void AddFourLegs(World& w, const Pose2& T, double sx, double sy, bool round, double size,
                 int object) {
  for (int i = 0; i < 4; ++i) {
    const Point2 c = T * Point2((i & 1 ? 0.5 : -0.5) * sx, (i & 2 ? 0.5 : -0.5) * sy);
    if (round) {
      w.statics.AddCircle(c, size / 2.0, object);
    } else {
      w.statics.AddBox(Pose2(c.x(), c.y(), T.yaw), size / 2.0, size / 2.0, object);
    }
  }
}

// Tries to place one random clutter item (box, post, barrel, pallet, chair) inside the
// region [x0, x1] x [y0, y1]; skips it if no free spot is found.
void AddRandomClutter(World& w, std::mt19937_64& rng, double x0, double x1, double y0, double y1) {
  const int kind = UniformInt(rng, 0, 5);
  double hx = 0.0, hy = 0.0;
  switch (kind) {
    case 0:
      hx = Uniform(rng, 0.15, 0.6);
      hy = Uniform(rng, 0.15, 0.5);
      break;  // box
    case 1:
      hx = hy = Uniform(rng, 0.03, 0.12);
      break;  // round post
    case 2:
      hx = hy = Uniform(rng, 0.05, 0.12);
      break;  // square post
    case 3:
      hx = hy = Uniform(rng, 0.25, 0.3);
      break;  // barrel
    case 4:
      hx = 0.6;
      hy = Uniform(rng, 0.4, 0.5);
      break;  // loaded pallet
    default:
      hx = hy = Uniform(rng, 0.2, 0.23);
      break;  // chair
  }
  const double radius = std::hypot(hx, hy) + 0.1;
  for (int attempt = 0; attempt < 40; ++attempt) {
    const Point2 c(Uniform(rng, x0, x1), Uniform(rng, y0, y1));
    const double yaw = Uniform(rng, -kPi, kPi);
    if (!IsFree(w, c, radius)) continue;
    const Pose2 T(c.x(), c.y(), yaw);
    switch (kind) {
      case 1:
      case 3:
        w.statics.AddCircle(c, hx, kBeamClutter);
        break;
      case 5:
        AddFourLegs(w, T, 2.0 * hx, 2.0 * hy, true, 0.025);
        break;
      default:
        w.statics.AddBox(T, hx, hy, kBeamClutter);
        break;
    }
    Occupy(w, T, hx, hy);
    return;
  }
}

// A person's walk (or standing place) keeps their legs out of every rack's footprint: the
// space between a rack's legs at scan height is under its lowest shelf, where nobody stands.
bool WalkClearOfRacks(const World& w, const Person& p) {
  constexpr double kClearance = 0.25;  // [m] legs 0.1 m beside the path, 0.15 m stride, 0.06 m radius
  const double len = p.speed > 0.0 ? (p.b - p.a).norm() : 0.0;
  const int steps = std::max(1, static_cast<int>(std::ceil(len / 0.05)));
  for (int i = 0; i <= steps; ++i) {
    const double s = p.speed > 0.0 ? static_cast<double>(i) / steps : 0.0;
    const Point2 c = p.a + s * (p.b - p.a);
    for (const Rect& r : w.rack_footprints) {
      if (Overlaps(r, c, kClearance)) return false;
    }
  }
  return true;
}

// A person walking in [x0, x1] x [y0, y1], clear of the racks; skipped if none is found.
void AddRandomPerson(World& w, std::mt19937_64& rng, double x0, double x1, double y0, double y1) {
  for (int attempt = 0; attempt < 40; ++attempt) {
    Person p;
    p.a = Point2(Uniform(rng, x0, x1), Uniform(rng, y0, y1));
    p.b = Point2(Uniform(rng, x0, x1), Uniform(rng, y0, y1));
    p.speed = Chance(rng, 0.25) ? 0.0 : Uniform(rng, 0.6, 1.3);
    p.phase = Uniform(rng, 0.0, 10.0);
    if (!WalkClearOfRacks(w, p)) continue;
    w.people.push_back(p);
    return;
  }
}

// The static scene plus the people's legs at time t.
RaycastScene SceneAt(const World& w, double t) {
  RaycastScene scene = w.statics;
  for (const Person& p : w.people) {
    const Point2 d = p.b - p.a;
    const double len = d.norm();
    Point2 pos = p.a, dir(1.0, 0.0);
    double stride = 0.0;
    if (p.speed > 0.0 && len > 1e-6) {
      double s = std::fmod(p.phase + p.speed * t, 2.0 * len);
      dir = d / len;
      if (s > len) {
        s = 2.0 * len - s;
        dir = -dir;
      }
      pos = p.a + (d / len) * s;
      // Legs swing +-0.15 m, one stride (two steps) per 1.3 m walked.
      stride = 0.15 * std::sin(2.0 * kPi * (p.phase + p.speed * t) / 1.3);
    }
    const Point2 side(-dir.y(), dir.x());
    scene.AddCircle(pos + 0.1 * side + stride * dir, 0.06, p.object);
    scene.AddCircle(pos - 0.1 * side - stride * dir, 0.06, p.object);
  }
  return scene;
}

}  // namespace rackdet::internal
