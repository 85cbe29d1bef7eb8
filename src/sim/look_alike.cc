#include "sim/internal/look_alike.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <functional>
#include <stdexcept>

#include "sim/internal/look_alike_items.h"
#include "sim/internal/sim_common.h"

namespace rackdet::internal {

namespace {

constexpr double kLaneHalfWidth = 0.6;  // [m] kept free along y = 0 for the passes
constexpr double kCorridor = 3.0;       // [m] kept free before a dock target's face

// Whether the rectangle (half extents hx, hy at T) is clear of everything occupied.
bool BoxIsFree(const World& w, const Pose2& T, double hx, double hy) {
  const int nx = static_cast<int>(std::ceil(hx / 0.05)),
            ny = static_cast<int>(std::ceil(hy / 0.05));
  for (int i = -nx; i <= nx; ++i) {
    for (int j = -ny; j <= ny; ++j) {
      const Point2 p(std::clamp(i * 0.05, -hx, hx), std::clamp(j * 0.05, -hy, hy));
      if (!IsFree(w, T * p, 0.04)) return false;
    }
  }
  return true;
}

void Add(World& w, const LookAlikeItem& it, const Pose2& T) {
  it.add(w, T);
  Occupy(w, T, it.half_x + 0.05, it.half_y + 0.05);
}

// Whether `it` at T (x pointing away from the lane, entered from it) and its approach
// corridor (*corridor, kCorridor x 1.4 m before its face) are free and inside the area.
bool DockFits(const World& w, const LookAlikeItem& it, const Pose2& T, double hy, Pose2* corridor) {
  if (std::abs(T.y) - it.half_x < kLaneHalfWidth + 0.2 || std::abs(T.y) + it.half_x > hy - 0.3)
    return false;
  *corridor = T * Pose2(-(it.half_x + kCorridor / 2.0), 0.0, 0.0);
  if (std::abs(corridor->y) + kCorridor / 2.0 > hy - 0.3) return false;
  return BoxIsFree(w, T, it.half_x + 0.1, it.half_y + 0.1) &&
         BoxIsFree(w, *corridor, kCorridor / 2.0, 0.7);
}

// Places `it` at T and its dock target if it fits (DockFits), its corridor kept free.
bool TryDock(World& w, const LookAlikeItem& it, const Pose2& T, double hy,
             std::vector<DockTarget>* docks) {
  Pose2 corridor;
  if (!DockFits(w, it, T, hy, &corridor)) return false;
  Add(w, it, T);
  Occupy(w, corridor, kCorridor / 2.0, 0.7);
  docks->push_back({T, it.half_x, it.stop_x});
  return true;
}

// A random pose 1.3-3.2 m beside the lane facing away from it, for a dock target.
Pose2 DockPose(std::mt19937_64& rng, double hx) {
  const double side = RandomSign(rng);
  const double y = side * Uniform(rng, 1.3, 3.2);
  const double x = Uniform(rng, -hx + 1.5, hx - 1.5);
  return Pose2(x, y, WrapAngle(side * kPi / 2.0 + DegToRad(Uniform(rng, -5.0, 5.0))));
}

// Tries spots beside the lane for `it` (TryDock). False if none is found.
bool PlaceDock(World& w, std::mt19937_64& rng, const LookAlikeItem& it, double hx, double hy,
               std::vector<DockTarget>* docks) {
  for (int attempt = 0; attempt < 60; ++attempt) {
    if (TryDock(w, it, DockPose(rng, hx), hy, docks)) return true;
  }
  return false;
}

// Tries spots anywhere in the area (facing anywhere) for `it`. False if none is found.
bool PlaceAnywhere(World& w, std::mt19937_64& rng, const LookAlikeItem& it, double hx, double hy,
                   Pose2* where = nullptr) {
  for (int attempt = 0; attempt < 60; ++attempt) {
    const double x = Uniform(rng, -hx + 0.5, hx - 0.5);
    const double y = Uniform(rng, -hy + 0.5, hy - 0.5);
    const Pose2 T(x, y, Uniform(rng, -kPi, kPi));
    if (!BoxIsFree(w, T, it.half_x + 0.1, it.half_y + 0.1)) continue;
    Add(w, it, T);
    if (where) *where = T;
    return true;
  }
  return false;
}

// A rack of another size beside a real rack (along its y axis, 0.35-0.8 m apart, on
// either side), where there is room for it; with `docks`, facing as the rack does and
// approached head-on (TryDock).
void AddOtherRackBeside(World& w, std::mt19937_64& rng, const std::vector<RackModel>& racks,
                        const PlacedRack& rack, double hy,
                        std::vector<DockTarget>* docks = nullptr) {
  const RackExtent e = ExtentOf(racks[static_cast<std::size_t>(rack.model)]);
  const LookAlikeItem other = DrawOtherRack(racks, rng);
  for (int attempt = 0; attempt < 10; ++attempt) {
    const double side = RandomSign(rng);
    const double y = side * (e.half_y + Uniform(rng, 0.35, 0.8) + other.half_y);
    const double x = Uniform(rng, -0.1, 0.1);
    const double yaw = DegToRad(Uniform(rng, -3.0, 3.0)) + (docks || Chance(rng, 0.5) ? 0.0 : kPi);
    const Pose2 T = rack.T_world_rack * Pose2(x, y, WrapAngle(yaw));
    if (docks) {
      if (TryDock(w, other, T, hy, docks)) return;
      continue;
    }
    if (!BoxIsFree(w, T, other.half_x + 0.05, other.half_y + 0.05)) continue;
    Add(w, other, T);
    return;
  }
}

// A real rack approached head-on with a rack of another size beside it, approached
// head-on too where there is room: a look-alike right beside a real rack. (The rack's
// corridor is kept free only afterwards: the two corridors may touch.)
bool PlaceRackDockWithOther(World& w, std::mt19937_64& rng, const std::vector<RackModel>& racks,
                            int model, LookAlikeWorld* a) {
  const LookAlikeItem rack = RackItem(racks, model);
  for (int attempt = 0; attempt < 60; ++attempt) {
    const Pose2 T = DockPose(rng, a->half_x);
    Pose2 corridor;
    if (!DockFits(w, rack, T, a->half_y, &corridor)) continue;
    Add(w, rack, T);
    a->rack_docks.push_back({T, rack.half_x, rack.stop_x});
    AddOtherRackBeside(w, rng, racks, w.racks.back(), a->half_y, &a->look_alike_docks);
    Occupy(w, corridor, kCorridor / 2.0, 0.7);
    return true;
  }
  return false;
}

// A row of square uprights (5-8 cm) at a 0.9-2.7 m pitch from T's origin along its x axis
// over `length`; placed only where free.
void AddShelvingRow(World& w, std::mt19937_64& rng, const Pose2& T, double length) {
  const double pitch = Uniform(rng, 0.9, 2.7), size = Uniform(rng, 0.05, 0.08);
  const int posts = std::max(2, static_cast<int>(length / pitch) + 1);
  const double span = (posts - 1) * pitch;
  const Pose2 strip = T * Pose2(span / 2.0, 0.0, 0.0);
  if (!BoxIsFree(w, strip, span / 2.0 + size / 2.0, size / 2.0 + 0.1)) return;
  for (int k = 0; k < posts; ++k) {
    const Point2 c = T * Point2(k * pitch, 0.0);
    w.statics.AddBox(Pose2(c.x(), c.y(), T.yaw), size / 2.0, size / 2.0,
                     LookAlikeObject(LookAlike::kShelving));
  }
  Occupy(w, strip, span / 2.0 + size / 2.0 + 0.1, size / 2.0 + 0.2);
}

// A person standing or walking anywhere in the area, clear of the racks (and, standing,
// of everything else).
void AddPerson(World& w, std::mt19937_64& rng, bool walking, double hx, double hy) {
  for (int attempt = 0; attempt < 40; ++attempt) {
    Person p;
    p.a.x() = Uniform(rng, -hx + 0.5, hx - 0.5);
    p.a.y() = Uniform(rng, -hy + 0.5, hy - 0.5);
    p.b.x() = Uniform(rng, -hx + 0.5, hx - 0.5);
    p.b.y() = Uniform(rng, -hy + 0.5, hy - 0.5);
    p.speed = walking ? Uniform(rng, 0.6, 1.3) : 0.0;
    p.phase = Uniform(rng, 0.0, 10.0);
    p.object = LookAlikeObject(LookAlike::kPerson);
    if (!WalkClearOfRacks(w, p) || (!walking && !IsFree(w, p.a, 0.2))) continue;
    w.people.push_back(p);
    return;
  }
}

// Follows `path` at up to `cruise`, braking at 0.1 m/s^2 down to 2 cm/s to stop at its end,
// then dwells 1 s there (as dock-approach's approaches do).
void DrivePath(const Path& path, double cruise, int scans, double dt, std::vector<Pose2>* out) {
  constexpr double kBrake = 0.1;  // [m/s^2]
  constexpr double kVMin = 0.02;  // [m/s]
  double s = 0.0;
  while (static_cast<int>(out->size()) < scans) {
    out->push_back(path.At(s));
    const double rest = path.length() - s;
    if (rest <= 1e-4) break;
    s = std::min(path.length(), s + std::clamp(std::sqrt(2.0 * kBrake * rest), kVMin, cruise) * dt);
  }
  const int dwell = std::max(1, static_cast<int>(std::lround(1.0 / dt)));
  for (int k = 0; k < dwell && static_cast<int>(out->size()) < scans; ++k)
    out->push_back(path.At(path.length()));
}

// A head-on approach: from 1.8-2.6 m before the target's face (+-0.4 m, +-15 deg) a cubic
// Hermite curve onto its x axis, then straight on to the stop.
void DriveDock(const DockTarget& d, int scans, double dt, std::mt19937_64& rng,
               std::vector<Pose2>* out) {
  const double distance = Uniform(rng, 1.8, 2.6), lateral = Uniform(rng, -0.4, 0.4);
  const double heading = DegToRad(Uniform(rng, -15.0, 15.0));
  const double end_x = d.stop_x + Uniform(rng, -0.02, 0.02), end_y = Uniform(rng, -0.02, 0.02);
  const Pose2 start(-(d.half_x + distance), lateral, heading);
  const Point2 end(end_x, end_y);
  const double pre_x = std::min(-(d.half_x + 0.8), d.stop_x - 0.3);
  const double cruise = Uniform(rng, 0.3, 0.5);
  Path path;
  const Point2 p0(start.x, start.y), p1(pre_x, end.y());
  const double chord = (p1 - p0).norm();
  AppendHermite(d.T_world_target, p0, chord * Point2(std::cos(start.yaw), std::sin(start.yaw)), p1,
                chord * Point2(1.0, 0.0), 400, &path);
  for (double x = pre_x + 0.01; x < end.x(); x += 0.01)
    path.Append(d.T_world_target * Pose2(x, end.y(), 0.0));
  path.Append(d.T_world_target * Pose2(end.x(), end.y(), 0.0));
  DrivePath(path, cruise, scans, dt, out);
}

// 4-7 m along the lane past the real rack `past` (its x within the middle half of the
// pass) at 0.4-0.7 m/s, either way, swaying a little (as the aisle's).
void DrivePass(const LookAlikeWorld& a, const PlacedRack& past, int scans, double dt,
               std::mt19937_64& rng, std::vector<Pose2>* out) {
  const double lane = Uniform(rng, -0.3, 0.3);
  const double v = Uniform(rng, 0.4, 0.7), len = Uniform(rng, 4.0, 7.0);
  const double sway = Uniform(rng, 0.0, 0.04), period = Uniform(rng, 6.0, 12.0),
               phase = Uniform(rng, 0.0, 2.0 * kPi);
  const bool forward = Chance(rng, 0.5);
  const double lo = -a.half_x + 1.5, hi = a.half_x - 1.5;
  const double mid = std::clamp(past.T_world_rack.x + Uniform(rng, -0.25, 0.25) * len,
                                lo + len / 2.0, hi - len / 2.0);
  const double x0 = forward ? mid - len / 2.0 : mid + len / 2.0;
  const double w = 2.0 * kPi / (period * v);  // sway per metre
  for (double s = 0.0; s <= len && static_cast<int>(out->size()) < scans; s += v * dt) {
    const double y = lane + sway * std::sin(w * s + phase);
    const double dy = sway * w * std::cos(w * s + phase);
    out->emplace_back(forward ? x0 + s : x0 - s, y,
                      forward ? std::atan(dy) : WrapAngle(kPi - std::atan(dy)));
  }
}

template <typename T>
void Shuffle(std::vector<T>* v, std::mt19937_64& rng) {
  for (int i = static_cast<int>(v->size()) - 1; i > 0; --i)
    std::swap((*v)[static_cast<std::size_t>(i)],
              (*v)[static_cast<std::size_t>(UniformInt(rng, 0, i))]);
}

// The real racks: every type once, then any, in random order. The first, and about half of
// the others, are approached head-on (placed here: their corridors cross the lane, which is
// kept free only afterwards); most have a rack of another size beside them. Returns the
// types of the others, to be placed anywhere.
std::vector<int> PlaceRackDocks(const ScenarioConfig& c, std::mt19937_64& rng, LookAlikeWorld* a) {
  World& w = a->world;
  const int n_types = static_cast<int>(c.racks.size());
  const int n_racks = std::max(UniformInt(rng, 2, 3), n_types);
  std::vector<int> types(static_cast<std::size_t>(n_racks));
  for (int i = 0; i < n_racks; ++i)
    types[static_cast<std::size_t>(i)] = i < n_types ? i : UniformInt(rng, 0, n_types - 1);
  Shuffle(&types, rng);
  std::vector<int> later;
  for (int i = 0; i < n_racks; ++i) {
    const int m = types[static_cast<std::size_t>(i)];
    if (i == 0) {
      if (!PlaceRackDockWithOther(w, rng, c.racks, m, a)) later.push_back(m);
    } else if (Chance(rng, 0.5) &&
               PlaceDock(w, rng, RackItem(c.racks, m), a->half_x, a->half_y, &a->rack_docks)) {
      if (Chance(rng, 0.75)) AddOtherRackBeside(w, rng, c.racks, w.racks.back(), a->half_y);
    } else {
      later.push_back(m);
    }
  }
  return later;
}

}  // namespace

LookAlikeWorld MakeLookAlikeWorld(const ScenarioConfig& c, std::mt19937_64& rng) {
  if (c.racks.empty())
    throw std::invalid_argument("the look-alike scenario needs at least one rack model");
  LookAlikeWorld a;
  World& w = a.world;
  const double hx = a.half_x = Uniform(rng, 9.0, 11.0);
  const double hy = a.half_y = Uniform(rng, 5.5, 6.5);
  const double door = Uniform(rng, -hx + 1.0, hx - 2.5);
  AddRoomWalls(w, hx, hy, door);
  // Shelving along one or both long walls, the wall 0.3-0.9 m behind the uprights.
  const double first_side = RandomSign(rng);
  const int wall_rows = UniformInt(rng, 1, 2);
  for (int k = 0; k < wall_rows; ++k) {
    const double side = k == 0 ? first_side : -first_side;
    const double length = Uniform(rng, 6.0, 2.0 * hx - 3.0);
    const double x0 = Uniform(rng, -hx + 0.5, hx - 0.5 - length);
    AddShelvingRow(w, rng, Pose2(x0, side * (hy - Uniform(rng, 0.3, 0.9)), 0.0), length);
  }

  const std::vector<int> later = PlaceRackDocks(c, rng, &a);
  // One of each of these look-alikes approached head-on.
  PlaceDock(w, rng, DrawPallet(rng), hx, hy, &a.look_alike_docks);
  PlaceDock(w, rng, DrawTable(c.racks, rng), hx, hy, &a.look_alike_docks);
  PlaceDock(w, rng, DrawCart(rng), hx, hy, &a.look_alike_docks);
  PlaceDock(w, rng, DrawOtherRack(c.racks, rng), hx, hy, &a.look_alike_docks);
  Shuffle(&a.look_alike_docks, rng);

  Occupy(w, Pose2(0.0, 0.0, 0.0), hx - 1.0, kLaneHalfWidth);
  for (const int m : later) {
    if (PlaceAnywhere(w, rng, RackItem(c.racks, m), hx, hy) && Chance(rng, 0.75))
      AddOtherRackBeside(w, rng, c.racks, w.racks.back(), hy);
  }
  // Free-standing shelving: nothing close behind the uprights.
  const int free_rows = UniformInt(rng, 1, 2);
  for (int k = 0; k < free_rows; ++k) {
    const double length = Uniform(rng, 2.5, 5.0);
    const double x0 = Uniform(rng, -hx + 1.0, hx - 1.0 - length);
    const double side = RandomSign(rng);
    const double y = side * Uniform(rng, 1.5, hy - 1.5);
    AddShelvingRow(w, rng, Pose2(x0, y, DegToRad(Uniform(rng, -3.0, 3.0))), length);
  }
  // The rest, anywhere.
  const int pallets = UniformInt(rng, 1, 3), tables = UniformInt(rng, 1, 2),
            chairs = UniformInt(rng, 2, 4), carts = UniformInt(rng, 1, 2),
            others = UniformInt(rng, 1, 2);
  for (int k = 0; k < pallets; ++k) PlaceAnywhere(w, rng, DrawPallet(rng), hx, hy);
  for (int k = 0; k < tables; ++k) PlaceAnywhere(w, rng, DrawTable(c.racks, rng), hx, hy);
  for (int k = 0; k < chairs; ++k) PlaceAnywhere(w, rng, DrawChair(rng), hx, hy);
  for (int k = 0; k < carts; ++k) PlaceAnywhere(w, rng, DrawCart(rng), hx, hy);
  for (int k = 0; k < others; ++k) PlaceAnywhere(w, rng, DrawOtherRack(c.racks, rng), hx, hy);
  // People: one standing, one walking, more either way.
  const int people = UniformInt(rng, 2, 4);
  for (int k = 0; k < people; ++k) AddPerson(w, rng, k == 1 || (k > 1 && Chance(rng, 0.6)), hx, hy);
  return a;
}

std::vector<Pose2> DriveLookAlike(const LookAlikeWorld& a, int scans, double dt,
                                  std::mt19937_64& rng) {
  std::vector<Pose2> out;
  out.reserve(static_cast<std::size_t>(std::max(0, scans)));
  std::size_t next_look_alike = 0, next_rack = 0, next_pass = 0;
  const std::vector<PlacedRack>& racks = a.world.racks;
  for (int episode = 0; static_cast<int>(out.size()) < scans; ++episode) {
    const std::vector<DockTarget>& look = a.look_alike_docks;
    const std::vector<DockTarget>& rack = a.rack_docks;
    if (episode % 4 == 0 && !look.empty()) {
      DriveDock(look[next_look_alike++ % look.size()], scans, dt, rng, &out);
    } else if (episode % 4 == 2 && !rack.empty()) {
      DriveDock(rack[next_rack++ % rack.size()], scans, dt, rng, &out);
    } else if (!racks.empty()) {
      DrivePass(a, racks[next_pass++ % racks.size()], scans, dt, rng, &out);
    } else {
      DrivePass(a, PlacedRack{}, scans, dt, rng, &out);
    }
  }
  return out;
}

}  // namespace rackdet::internal
