#include "rackdet/sim/simulator.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <limits>
#include <optional>
#include <sstream>
#include <stdexcept>

#include "sim/internal/docking_run.h"
#include "sim/internal/look_alike.h"
#include "sim/internal/sim_common.h"
#include "sim/internal/world.h"

namespace rackdet {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

using internal::AddFourLegs;
using internal::AddRandomClutter;
using internal::AddRandomPerson;
using internal::AddWall;
using internal::Chance;
using internal::DeriveSeed;
using internal::ExtentOf;
using internal::IsFree;
using internal::Normal;
using internal::Occupy;
using internal::Path;
using internal::PlacedRack;
using internal::PlaceRack;
using internal::RackExtent;
using internal::SceneAt;
using internal::Uniform;
using internal::Uniform01;
using internal::UniformInt;
using internal::World;

SensorSpec MakeSensor(const std::string& name, double fov_deg, double step_deg, int beams,
                      double range_min, double range_max, double hz) {
  SensorSpec s;
  s.name = name;
  s.angle_min = -DegToRad(fov_deg) / 2.0;
  s.angle_increment = DegToRad(step_deg);
  s.beam_count = beams;
  s.range_min = range_min;
  s.range_max = range_max;
  s.scan_period = 1.0 / hz;
  return s;
}

}  // namespace

// --- Sensors -------------------------------------------------------------------------------

std::vector<std::string> SensorPresetNames() { return {"tim571", "ust10lx", "r2000"}; }

std::optional<SensorSpec> SensorPreset(const std::string& name) {
  if (name == "tim571") return MakeSensor(name, 270.0, 1.0 / 3.0, 811, 0.05, 25.0, 15.0);
  if (name == "ust10lx") return MakeSensor(name, 270.0, 0.25, 1081, 0.06, 30.0, 40.0);
  if (name == "r2000") return MakeSensor(name, 360.0, 0.1, 3600, 0.1, 30.0, 50.0);
  return std::nullopt;
}

SensorSpec ParseSensor(const std::string& text) {
  if (auto preset = SensorPreset(text)) return *preset;
  std::string names;
  for (const auto& n : SensorPresetNames()) names += (names.empty() ? "" : ", ") + n;
  const std::string usage =
      "expected one of " + names +
      " or custom:<fov_deg>,<step_deg>,<beams>,<range_min_m>,<range_max_m>,<hz>";
  const std::string prefix = "custom:";
  if (text.compare(0, prefix.size(), prefix) != 0) {
    throw std::invalid_argument("unknown sensor '" + text + "': " + usage);
  }
  std::vector<double> v;
  std::stringstream ss(text.substr(prefix.size()));
  std::string field;
  while (std::getline(ss, field, ',')) {
    char* end = nullptr;
    const double d = std::strtod(field.c_str(), &end);
    if (field.empty() || *end != '\0' || !std::isfinite(d)) {
      throw std::invalid_argument("sensor '" + text + "': '" + field + "' is not a number; " +
                                  usage);
    }
    v.push_back(d);
  }
  if (v.size() != 6) throw std::invalid_argument("sensor '" + text + "': needs 6 values; " + usage);
  const double fov = v[0], step = v[1], beams = v[2], rmin = v[3], rmax = v[4], hz = v[5];
  if (!(fov > 0.0 && fov <= 360.0) || !(step > 0.0) || !(beams >= 1.0) ||
      beams != std::floor(beams) || !(rmin >= 0.0) || !(rmax > rmin) || !(hz > 0.0)) {
    throw std::invalid_argument("sensor '" + text +
                                "': need 0 < fov <= 360, step > 0, an integer beams >= 1, "
                                "0 <= range_min < range_max, hz > 0");
  }
  return MakeSensor("custom", fov, step, static_cast<int>(beams), rmin, rmax, hz);
}

// --- One scan ------------------------------------------------------------------------------

NoiseModel NoiseModel::None() {
  NoiseModel n;
  n.range_sigma = 0.0;
  n.range_sigma_proportional = 0.0;
  n.angle_jitter = 0.0;
  n.dropout_probability = 0.0;
  n.spurious_probability = 0.0;
  n.mixed_pixel_probability = 0.0;
  n.range_resolution = 0.0;
  return n;
}

Scan SimulateScan(const SensorSpec& sensor, const RaycastScene& scene, const Pose2& T_world_sensor,
                  const NoiseModel& noise, std::mt19937_64& rng, double stamp,
                  std::vector<int>* beam_objects) {
  Scan scan;
  scan.stamp = stamp;
  scan.angle_min = sensor.angle_min;
  scan.angle_increment = sensor.angle_increment;
  scan.range_min = sensor.range_min;
  scan.range_max = sensor.range_max;
  const std::size_t n = sensor.beam_count > 0 ? static_cast<std::size_t>(sensor.beam_count) : 0;
  scan.ranges.assign(n, std::numeric_limits<float>::infinity());
  if (beam_objects) beam_objects->assign(n, kBeamNoReturn);
  if (n == 0) return scan;

  // A mixed pixel needs the depth at both edges of the footprint: sub-rays at the edges.
  // With the default footprint (one increment) neighbouring beams share their edge rays, at
  // the nominal half steps; the small angle jitter only moves the central ray.
  const bool mixed = noise.mixed_pixel_probability > 0.0;
  const bool shared_edges = !(noise.beam_width > 0.0);
  const double yaw0 = T_world_sensor.yaw + sensor.angle_min;
  std::vector<double> angles;
  angles.reserve(mixed ? 3 * n + 1 : n);
  for (std::size_t i = 0; i < n; ++i) {
    double a = yaw0 + static_cast<double>(i) * sensor.angle_increment;
    if (noise.angle_jitter > 0.0) a += noise.angle_jitter * Normal(rng);
    angles.push_back(a);
  }
  if (mixed && shared_edges) {
    for (std::size_t k = 0; k <= n; ++k) {
      angles.push_back(yaw0 + (static_cast<double>(k) - 0.5) * sensor.angle_increment);
    }
  } else if (mixed) {
    for (std::size_t i = 0; i < n; ++i) {
      angles.push_back(angles[i] - noise.beam_width / 2.0);
      angles.push_back(angles[i] + noise.beam_width / 2.0);
    }
  }
  const std::vector<RayHit> hits =
      CastRays(scene, Point2(T_world_sensor.x, T_world_sensor.y), angles);

  for (std::size_t i = 0; i < n; ++i) {
    const RayHit& centre = hits[i];
    double r = centre.range;
    int object = centre.hit() ? centre.object : kBeamNoReturn;
    if (object == -1) object = kBeamClutter;
    if (mixed && centre.hit()) {
      // The footprint straddles a depth edge when its edges see other surfaces far from
      // the centre's: the echo then blends the near and the far surface. (One surface seen
      // at a grazing angle is not an edge.)
      double fg = r, bg = r;
      const std::size_t left = shared_edges ? n + i : n + 2 * i;
      for (const std::size_t k : {left, left + 1}) {
        const RayHit& e = hits[k];
        if (!e.hit() || e.primitive == centre.primitive) continue;
        fg = std::min(fg, e.range);
        bg = std::max(bg, e.range);
      }
      if (bg - fg > noise.mixed_pixel_min_gap && Chance(rng, noise.mixed_pixel_probability)) {
        r = fg + Uniform01(rng) * (bg - fg);
        object = kBeamArtifact;
      }
    }
    if (noise.spurious_probability > 0.0 && Chance(rng, noise.spurious_probability)) {
      r = Uniform(rng, sensor.range_min, std::min(r, sensor.range_max));
      object = kBeamArtifact;
    }
    if (noise.dropout_probability > 0.0 && Chance(rng, noise.dropout_probability)) {
      r = kInf;
      object = kBeamNoReturn;
    }
    if (std::isfinite(r) && r <= sensor.range_max) {
      // The constant and the proportional parts are independent Gaussians: one draw of
      // their combined sigma.
      const double sigma = std::hypot(noise.range_sigma, noise.range_sigma_proportional * r);
      if (sigma > 0.0) r += sigma * Normal(rng);
      if (noise.range_resolution > 0.0)
        r = std::round(r / noise.range_resolution) * noise.range_resolution;
    }
    if (!std::isfinite(r) || r > sensor.range_max) {
      scan.ranges[i] = std::numeric_limits<float>::infinity();  // no echo
      object = kBeamNoReturn;
    } else if (r < sensor.range_min) {
      scan.ranges[i] = std::numeric_limits<float>::quiet_NaN();  // too close: invalid
      object = kBeamNoReturn;
    } else {
      scan.ranges[i] = static_cast<float>(r);
    }
    if (beam_objects) (*beam_objects)[i] = object;
  }
  return scan;
}

Scan SimulateScanExact(const SensorSpec& sensor, const RaycastScene& scene,
                       const Pose2& T_world_sensor, double stamp, std::vector<int>* beam_objects) {
  std::mt19937_64 unused(0);
  return SimulateScan(sensor, scene, T_world_sensor, NoiseModel::None(), unused, stamp,
                      beam_objects);
}

int CountVisibleLegs(const std::vector<int>& beam_objects, int rack_index, int min_returns) {
  std::vector<int> returns(kRackPanelPart, 0);
  for (const int id : beam_objects) {
    if (ObjectRackIndex(id) != rack_index) continue;
    const int leg = ObjectLegIndex(id);
    if (leg >= 0) ++returns[static_cast<std::size_t>(leg)];
  }
  return static_cast<int>(std::count_if(returns.begin(), returns.end(),
                                        [&](int c) { return c > 0 && c >= min_returns; }));
}

std::vector<int> PointObjects(const Scan& scan, const std::vector<int>& beam_objects) {
  std::vector<int> out;
  out.reserve(scan.ranges.size());
  for (std::size_t i = 0; i < scan.ranges.size() && i < beam_objects.size(); ++i) {
    if (scan.IsValid(i)) out.push_back(beam_objects[i]);
  }
  return out;
}

// --- Scenarios -----------------------------------------------------------------------------

namespace {

// --- Robot motion.

// A docking approach in the target's frame T_world_target (x = the direction of entry):
// a cubic Hermite curve from the start pose to a pre-dock pose on the x axis before the
// target, then straight along the x axis to the end pose under the target.
Path ApproachPath(const Pose2& T_world_target, double target_half_x, std::mt19937_64& rng) {
  const Pose2 start(-Uniform(rng, 3.0, 4.0), Uniform(rng, -0.5, 0.5),
                    DegToRad(Uniform(rng, -20.0, 20.0)));
  const double pre_x = -(target_half_x + 0.6);
  const Pose2 end(Uniform(rng, -0.02, 0.02), Uniform(rng, -0.02, 0.02), 0.0);
  Path path;
  const Point2 p0(start.x, start.y), p1(pre_x, end.y);
  const double chord = (p1 - p0).norm();
  const Point2 m0 = chord * Point2(std::cos(start.yaw), std::sin(start.yaw));
  const Point2 m1 = chord * Point2(1.0, 0.0);
  internal::AppendHermite(T_world_target, p0, m0, p1, m1, 400, &path);
  for (double x = pre_x + 0.01; x < end.x; x += 0.01)
    path.Append(T_world_target * Pose2(x, end.y, 0.0));
  path.Append(T_world_target * end);
  return path;
}

// Drives approaches one after another: cruise at 0.3-0.5 m/s, brake at 0.1 m/s^2 down to
// 2 cm/s, stop at the end, dwell 1 s, then a new approach to the next target.
std::vector<Pose2> DriveApproaches(const std::vector<Pose2>& targets,
                                   const std::vector<double>& half_x, int scans, double dt,
                                   std::mt19937_64& rng) {
  std::vector<Pose2> out;
  out.reserve(static_cast<std::size_t>(scans));
  constexpr double kBrake = 0.1;  // [m/s^2]
  constexpr double kVMin = 0.02;  // [m/s]
  const int dwell = std::max(1, static_cast<int>(std::lround(1.0 / dt)));
  for (std::size_t episode = 0; static_cast<int>(out.size()) < scans; ++episode) {
    const std::size_t t = episode % targets.size();
    const Path path = ApproachPath(targets[t], half_x[t], rng);
    const double cruise = Uniform(rng, 0.3, 0.5);
    double s = 0.0;
    while (static_cast<int>(out.size()) < scans) {
      out.push_back(path.At(s));
      const double rest = path.length() - s;
      if (rest <= 1e-4) break;
      const double v = std::clamp(std::sqrt(2.0 * kBrake * rest), kVMin, cruise);
      s = std::min(path.length(), s + v * dt);
    }
    for (int k = 0; k < dwell && static_cast<int>(out.size()) < scans; ++k)
      out.push_back(path.At(path.length()));
  }
  return out;
}

// --- The worlds.

const RackModel& FindRack(const ScenarioConfig& c, int* index) {
  for (std::size_t i = 0; i < c.racks.size(); ++i) {
    if (c.racks[i].name == c.target_rack) {
      *index = static_cast<int>(i);
      return c.racks[i];
    }
  }
  throw std::invalid_argument("target rack '" + c.target_rack +
                              "' is not among the rack models given");
}

// Whether an item at T (free within `radius` of its centre) and its approach corridor, 4.5 m
// back along its -x axis, are free, the corridor's start inside the room [-hx, hx] x [-hy, hy].
bool ApproachClear(const World& w, const Pose2& T, double radius, double hx, double hy) {
  const Point2 start = T * Point2(-4.5, 0.0);
  if (std::abs(start.x()) > hx - 0.5 || std::abs(start.y()) > hy - 0.5) return false;
  bool free = IsFree(w, Point2(T.x, T.y), radius);
  for (double d = 0.5; free && d <= 4.5; d += 0.5) free = IsFree(w, T * Point2(-d, 0.0), 0.9);
  return free;
}

// Keeps the corridor of a head-on approach to the rack at T (footprint half length half_x)
// clear of what is placed after it.
void OccupyRackCorridor(World& w, const Pose2& T, double half_x) {
  Occupy(w, T * Pose2(-2.7 - half_x / 2.0, 0.0, 0.0), 2.3 - half_x / 2.0 + 0.3, 1.0);
}

// The target rack at the world origin (entry along +x, from -x), neighbours beside it, a
// back wall, a side wall, another rack type or two, clutter and people around.
World DockWorld(const ScenarioConfig& c, std::mt19937_64& rng) {
  int target = 0;
  const RackModel& model = FindRack(c, &target);
  const RackExtent e = ExtentOf(model);
  const int n_types = static_cast<int>(c.racks.size());
  World w;
  PlaceRack(w, c.racks, target, Pose2(0.0, 0.0, 0.0));
  OccupyRackCorridor(w, Pose2(0.0, 0.0, 0.0), e.half_x);  // the approach corridor stays clear
  for (const double side : {1.0, -1.0}) {
    if (!Chance(rng, 0.65)) continue;
    const int m = Chance(rng, 0.7) ? target : UniformInt(rng, 0, n_types - 1);
    const RackExtent en = ExtentOf(c.racks[static_cast<std::size_t>(m)]);
    const double y = side * (e.half_y + Uniform(rng, 0.3, 0.8) + en.half_y);
    const double yaw = DegToRad(Uniform(rng, -2.0, 2.0)) + (Chance(rng, 0.5) ? kPi : 0.0);
    PlaceRack(w, c.racks, m, Pose2(Uniform(rng, -0.1, 0.1), y, yaw));
  }
  const double back = e.half_x + Uniform(rng, 1.0, 3.0);
  const double side_y = (Chance(rng, 0.5) ? 1.0 : -1.0) * Uniform(rng, 3.0, 5.0);
  AddWall(w, Point2(back, -8.0), Point2(back, 8.0));
  AddWall(w, Point2(-8.0, side_y), Point2(back, side_y));
  const double y0 = side_y > 0 ? -8.0 : side_y + 0.1, y1 = side_y > 0 ? side_y - 0.1 : 8.0;
  // Another rack or two anywhere free (may be of another type), facing anywhere.
  const int extra = UniformInt(rng, 0, 2);
  for (int k = 0; k < extra; ++k) {
    const int m = UniformInt(rng, 0, n_types - 1);
    const RackExtent en = ExtentOf(c.racks[static_cast<std::size_t>(m)]);
    for (int attempt = 0; attempt < 40; ++attempt) {
      const Point2 p(Uniform(rng, -8.0, back - en.half_x - 0.2), Uniform(rng, y0, y1));
      if (!IsFree(w, p, std::hypot(en.half_x, en.half_y) + 0.2)) continue;
      PlaceRack(w, c.racks, m, Pose2(p.x(), p.y(), Uniform(rng, -kPi, kPi)));
      break;
    }
  }
  const int clutter = UniformInt(rng, 4, 8);
  for (int k = 0; k < clutter; ++k) AddRandomClutter(w, rng, -8.0, back - 0.1, y0, y1);
  const int people = UniformInt(rng, 0, 2);
  for (int k = 0; k < people; ++k) AddRandomPerson(w, rng, -7.0, back - 0.3, y0 + 0.3, y1 - 0.3);
  return w;
}

// A row of racks along +x with the aisle on -y: racks of every type, mostly turned across
// the aisle; a wall behind, shelving across the aisle, clutter and people in it.
struct AisleWorld {
  World world;
  double x_end = 0.0;    ///< [m] end of the row
  double aisle_y = 0.0;  ///< [m] the shelving front across the aisle (negative)
};

AisleWorld MakeAisleWorld(const ScenarioConfig& c, std::mt19937_64& rng) {
  if (c.racks.empty())
    throw std::invalid_argument("the aisle scenario needs at least one rack model");
  AisleWorld a;
  World& w = a.world;
  const int n = UniformInt(rng, 6, 9);
  std::vector<int> types(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    types[static_cast<std::size_t>(i)] =
        i < static_cast<int>(c.racks.size())
            ? i
            : UniformInt(rng, 0, static_cast<int>(c.racks.size()) - 1);
  }
  for (int i = n - 1; i > 0; --i)
    std::swap(types[static_cast<std::size_t>(i)],
              types[static_cast<std::size_t>(UniformInt(rng, 0, i))]);
  double x = 0.0, depth = 0.0;
  for (int i = 0; i < n; ++i) {
    const int m = types[static_cast<std::size_t>(i)];
    const RackExtent e = ExtentOf(c.racks[static_cast<std::size_t>(m)]);
    const bool across = Chance(rng, 0.7);
    const double along = across ? e.half_y : e.half_x;  // half extent along the row
    const double deep = across ? e.half_x : e.half_y;   // half extent across the aisle
    x += along;
    const double yaw = (across ? kPi / 2.0 : 0.0) + DegToRad(Uniform(rng, -3.0, 3.0)) +
                       (Chance(rng, 0.5) ? kPi : 0.0);
    PlaceRack(w, c.racks, m, Pose2(x, deep + Uniform(rng, 0.0, 0.15), WrapAngle(yaw)));
    depth = std::max(depth, 2.0 * deep + 0.15);
    x += along + Uniform(rng, 0.3, 1.2);
  }
  a.x_end = x;
  AddWall(w, Point2(-6.0, depth + Uniform(rng, 0.3, 0.8)), Point2(x + 6.0, depth + 0.5));
  // Shelving across the aisle: fronts with gaps between bays.
  a.aisle_y = -Uniform(rng, 2.6, 3.5);
  for (double bx = -6.0; bx < x + 6.0;) {
    const double len = Uniform(rng, 1.5, 3.0);
    AddWall(w, Point2(bx, a.aisle_y), Point2(bx + len, a.aisle_y));
    bx += len + (Chance(rng, 0.4) ? Uniform(rng, 0.2, 0.8) : 0.0);
  }
  // The robot's lane stays clear; clutter stands along the shelving.
  Occupy(w, Pose2(x / 2.0, -1.15, 0.0), x / 2.0 + 6.0, 0.55);
  const int clutter = UniformInt(rng, 3, 6);
  for (int k = 0; k < clutter; ++k)
    AddRandomClutter(w, rng, -5.0, x + 5.0, a.aisle_y + 0.1, a.aisle_y + 1.0);
  const int people = UniformInt(rng, 0, 2);
  for (int k = 0; k < people; ++k) AddRandomPerson(w, rng, -4.0, x + 4.0, a.aisle_y + 0.4, -0.3);
  return a;
}

std::vector<Pose2> DriveAisle(const AisleWorld& a, int scans, double dt, std::mt19937_64& rng) {
  std::vector<Pose2> out;
  out.reserve(static_cast<std::size_t>(scans));
  for (int episode = 0; static_cast<int>(out.size()) < scans; ++episode) {
    const bool forward = episode % 2 == 0;
    const double lane = -Uniform(rng, 0.8, 1.5);
    const double v = Uniform(rng, 0.4, 0.6);
    const double sway = Uniform(rng, 0.0, 0.04), period = Uniform(rng, 6.0, 12.0),
                 phase = Uniform(rng, 0.0, 2.0 * kPi);
    const double x0 = forward ? -3.0 : a.x_end + 3.0;
    const double len = a.x_end + 6.0;
    for (double s = 0.0; s <= len && static_cast<int>(out.size()) < scans; s += v * dt) {
      const double w = 2.0 * kPi / (period * v);  // sway per metre
      const double y = lane + sway * std::sin(w * s + phase);
      const double dy = sway * w * std::cos(w * s + phase);
      const double x = forward ? x0 + s : x0 - s;
      const double yaw = forward ? std::atan(dy) : WrapAngle(kPi - std::atan(dy));
      out.emplace_back(x, y, yaw);
    }
  }
  return out;
}

// A room with tables (whose leg spacings are unlike any rack's), chairs, pallets, boxes,
// posts and people; no rack.
World ClutterWorld(const ScenarioConfig& c, std::mt19937_64& rng) {
  World w;
  const double hx = Uniform(rng, 6.0, 8.0), hy = Uniform(rng, 4.5, 6.0);
  const double door = Uniform(rng, -hx + 1.0, hx - 2.5);
  AddRoomWalls(w, hx, hy, door);
  auto rack_like = [&](double sx, double sy) {
    for (const RackModel& r : c.racks) {
      const RackExtent e = ExtentOf(r);
      const double kTol = 0.15;  // [m]
      if (std::abs(sx - e.spacing_x) < kTol && std::abs(sy - e.spacing_y) < kTol) return true;
      if (std::abs(sx - e.spacing_y) < kTol && std::abs(sy - e.spacing_x) < kTol) return true;
    }
    return false;
  };
  const int tables = UniformInt(rng, 2, 4);
  for (int k = 0; k < tables; ++k) {
    double sx = 0.0, sy = 0.0;
    do {
      sx = Uniform(rng, 0.5, 1.8);
      sy = Uniform(rng, 0.45, 1.0);
    } while (rack_like(sx, sy));
    const bool round = Chance(rng, 0.5);
    const double leg = Uniform(rng, 0.03, 0.06);
    for (int attempt = 0; attempt < 60; ++attempt) {
      const Pose2 T(Uniform(rng, -hx + 1.0, hx - 1.0), Uniform(rng, -hy + 1.0, hy - 1.0),
                    Uniform(rng, -kPi, kPi));
      if (!ApproachClear(w, T, std::hypot(sx, sy) / 2.0 + 0.2, hx, hy)) continue;
      AddFourLegs(w, T, sx, sy, round, leg);
      Occupy(w, T, sx / 2.0 + leg, sy / 2.0 + leg);
      const Pose2 corridor = T * Pose2(-2.4 - sx / 4.0, 0.0, 0.0);
      Occupy(w, corridor, 2.1 - sx / 4.0 + 0.1, 0.8);
      w.tables.push_back(T);
      w.table_half_x.push_back(sx / 2.0 + leg);
      break;
    }
  }
  const int items = UniformInt(rng, 8, 14);
  for (int k = 0; k < items; ++k)
    AddRandomClutter(w, rng, -hx + 0.3, hx - 0.3, -hy + 0.3, hy - 0.3);
  const int people = UniformInt(rng, 1, 3);
  for (int k = 0; k < people; ++k)
    AddRandomPerson(w, rng, -hx + 0.5, hx - 0.5, -hy + 0.5, hy - 0.5);
  if (w.tables.empty()) {  // nothing to drive under: drive through the room instead
    w.tables.push_back(Pose2(hx - 1.0, 0.0, 0.0));
    w.table_half_x.push_back(0.3);
  }
  return w;
}

// forest: 'Embedded speed''s worst case. A grid of 200 free-standing posts of the racks' leg
// shapes and sizes (jittered, randomly turned), at a pitch near the racks' leg spacings, with
// 2-3 racks among them, each with its approach corridor clear; a room around it.
World ForestWorld(const ScenarioConfig& c, std::mt19937_64& rng) {
  constexpr int kCols = 24, kRows = 14, kPosts = 200;
  int target = 0;
  FindRack(c, &target);
  const int n_types = static_cast<int>(c.racks.size());
  World w;
  const double pitch = Uniform(rng, 0.5, 0.8);  // [m] between neighbouring posts
  const double hx = 0.5 * kCols * pitch + 1.0, hy = 0.5 * kRows * pitch + 1.0;
  AddRoomWalls(w, hx, hy, Uniform(rng, -hx + 1.0, hx - 2.5));
  const int racks = UniformInt(rng, 2, 3);
  for (int k = 0; k < racks; ++k) {
    const int m = k == 0 ? target : UniformInt(rng, 0, n_types - 1);
    const RackExtent e = ExtentOf(c.racks[static_cast<std::size_t>(m)]);
    for (int attempt = 0; attempt < 100; ++attempt) {
      const Pose2 T(Uniform(rng, -hx + 1.5, hx - 1.5), Uniform(rng, -hy + 1.5, hy - 1.5),
                    Uniform(rng, -kPi, kPi));
      if (!ApproachClear(w, T, std::hypot(e.half_x, e.half_y) + 0.3, hx, hy)) continue;
      PlaceRack(w, c.racks, m, T);
      OccupyRackCorridor(w, T, e.half_x);
      w.tables.push_back(T);  // the approaches' targets
      w.table_half_x.push_back(e.half_x);
      break;
    }
  }
  std::vector<const RackLeg*> legs;  // one of each rack type's legs: the posts' shapes
  for (const RackModel& r : c.racks) {
    if (!r.legs.empty()) legs.push_back(&r.legs.front());
  }
  if (legs.empty()) return w;
  int posts = 0;
  for (int i = 0; i < kCols && posts < kPosts; ++i) {
    for (int j = 0; j < kRows && posts < kPosts; ++j) {
      const Point2 p(-hx + 1.0 + (i + 0.5) * pitch + Uniform(rng, -0.05, 0.05),
                     -hy + 1.0 + (j + 0.5) * pitch + Uniform(rng, -0.05, 0.05));
      const RackLeg& leg = *legs[static_cast<std::size_t>(UniformInt(rng, 0, static_cast<int>(legs.size()) - 1))];
      const double yaw = Uniform(rng, -kPi, kPi);
      if (!IsFree(w, p, leg.size + 0.1)) continue;
      if (leg.shape == RackLeg::Shape::kRound) {
        w.statics.AddCircle(p, leg.size / 2.0, kBeamClutter);
      } else {
        w.statics.AddBox(Pose2(p.x(), p.y(), yaw), leg.size / 2.0, leg.size / 2.0, kBeamClutter);
      }
      Occupy(w, Pose2(p.x(), p.y(), 0.0), leg.size, leg.size);
      ++posts;
    }
  }
  return w;
}

std::vector<Pose2> UnderRackPoses(int scans, double dt, std::mt19937_64& rng) {
  const double ox = Uniform(rng, -0.05, 0.05), oy = Uniform(rng, -0.05, 0.05);
  const double base_yaw = (Chance(rng, 0.5) ? 0.0 : kPi) + DegToRad(Uniform(rng, -3.0, 3.0));
  const double p1 = Uniform(rng, 0.0, 2.0 * kPi), p2 = Uniform(rng, 0.0, 2.0 * kPi),
               p3 = Uniform(rng, 0.0, 2.0 * kPi);
  std::vector<Pose2> out;
  out.reserve(static_cast<std::size_t>(scans));
  for (int k = 0; k < scans; ++k) {
    const double t = k * dt;
    out.emplace_back(ox + 0.06 * std::sin(2.0 * kPi * 0.11 * t + p1),
                     oy + 0.04 * std::sin(2.0 * kPi * 0.07 * t + p2),
                     WrapAngle(base_yaw + DegToRad(5.0) * std::sin(2.0 * kPi * 0.05 * t + p3)));
  }
  return out;
}

void CheckConfig(const ScenarioConfig& config) {
  const SensorSpec& sensor = config.sensor;
  if (sensor.beam_count <= 0 || !(sensor.scan_period > 0.0) || !(sensor.range_max > 0.0)) {
    throw std::invalid_argument("sensor '" + sensor.name +
                                "' needs beams, a scan period and a range");
  }
  if (config.scans < 0) throw std::invalid_argument("scans must be >= 0");
}

// docking-run's motion to the target, world rack 0 of DockWorld.
internal::DockingMotion DockingMotionOf(const ScenarioConfig& config, const World& world,
                                        std::mt19937_64& motion_rng) {
  const PlacedRack& target = world.racks[0];
  const RackExtent e = ExtentOf(config.racks[static_cast<std::size_t>(target.model)]);
  return internal::DockingMotion(target.T_world_rack, e.half_x, motion_rng);
}

}  // namespace

std::vector<std::string> ScenarioNames() {
  return {"dock-approach", "under-rack", "aisle",      "clutter-negative",
          "docking-run",   "look-alike", "forest"};
}

int DockingRunScans(const ScenarioConfig& config, double dwell) {
  CheckConfig(config);
  std::mt19937_64 world_rng(DeriveSeed(config.seed, 0));
  std::mt19937_64 motion_rng(DeriveSeed(config.seed, 1));
  const World world = DockWorld(config, world_rng);
  const double end = DockingMotionOf(config, world, motion_rng).arrival() + std::max(0.0, dwell);
  return static_cast<int>(std::ceil(end / config.sensor.scan_period)) + 1;
}

std::vector<SimFrame> SimulateScenario(const ScenarioConfig& config) {
  std::vector<SimFrame> frames;
  frames.reserve(static_cast<std::size_t>(std::max(0, config.scans)));
  SimulateScenario(config, [&](SimFrame&& f) { frames.push_back(std::move(f)); });
  return frames;
}

void SimulateScenario(const ScenarioConfig& config, const std::function<void(SimFrame&&)>& sink) {
  CheckConfig(config);
  const SensorSpec& sensor = config.sensor;
  const double dt = sensor.scan_period;
  std::mt19937_64 world_rng(DeriveSeed(config.seed, 0));
  std::mt19937_64 motion_rng(DeriveSeed(config.seed, 1));
  std::mt19937_64 noise_rng(DeriveSeed(config.seed, 2));

  World world;
  std::vector<Pose2> poses;  // T_world_base of each scan
  std::optional<internal::DockingMotion> docking;
  std::optional<internal::WheelOdometry> odometry;
  const std::string& name = config.scenario;
  if (name == "dock-approach" || name == "under-rack") {
    world = DockWorld(config, world_rng);
    if (name == "dock-approach") {
      const RackExtent e = ExtentOf(config.racks[static_cast<std::size_t>(world.racks[0].model)]);
      poses =
          DriveApproaches({world.racks[0].T_world_rack}, {e.half_x}, config.scans, dt, motion_rng);
    } else {
      poses = UnderRackPoses(config.scans, dt, motion_rng);
    }
  } else if (name == "aisle") {
    AisleWorld a = MakeAisleWorld(config, world_rng);
    poses = DriveAisle(a, config.scans, dt, motion_rng);
    world = std::move(a.world);
  } else if (name == "clutter-negative") {
    world = ClutterWorld(config, world_rng);
    poses = DriveApproaches(world.tables, world.table_half_x, config.scans, dt, motion_rng);
  } else if (name == "forest") {
    world = ForestWorld(config, world_rng);
    poses = DriveApproaches(world.tables, world.table_half_x, config.scans, dt, motion_rng);
  } else if (name == "look-alike") {
    internal::LookAlikeWorld a = internal::MakeLookAlikeWorld(config, world_rng);
    poses = internal::DriveLookAlike(a, config.scans, dt, motion_rng);
    world = std::move(a.world);
  } else if (name == "docking-run") {
    world = DockWorld(config, world_rng);
    docking.emplace(DockingMotionOf(config, world, motion_rng));
    for (int k = 0; k < config.scans; ++k)
      poses.push_back(docking->At(static_cast<double>(k) * dt));
    // A stream of its own, so that the other streams draw as they did before odometry.
    std::mt19937_64 odom_rng(DeriveSeed(config.seed, 3));
    odometry.emplace(odom_rng);
  } else {
    std::string names;
    for (const auto& n : ScenarioNames()) names += (names.empty() ? "" : ", ") + n;
    throw std::invalid_argument("unknown scenario '" + name + "' (expected one of " + names + ")");
  }

  // Composing with the identity would still round the yaw (WrapAngle): without a mounting
  // the sensor takes the base's poses as they are, as it did before mountings.
  const Pose2& T_base_sensor = config.T_base_sensor;
  const bool mounted = T_base_sensor.x != 0.0 || T_base_sensor.y != 0.0 || T_base_sensor.yaw != 0.0;
  for (std::size_t k = 0; k < poses.size(); ++k) {
    SimFrame f;
    const double t = static_cast<double>(k) * dt;
    f.T_world_base = poses[k];
    f.T_world_sensor = mounted ? poses[k] * T_base_sensor : poses[k];
    if (odometry) odometry->SamplesUpTo(t, *docking, &f.odom);
    const RaycastScene scene = SceneAt(world, t);
    f.scan =
        SimulateScan(sensor, scene, f.T_world_sensor, config.noise, noise_rng, t, &f.beam_objects);
    const Pose2 T_sensor_world = f.T_world_sensor.Inverse();
    for (std::size_t r = 0; r < world.racks.size(); ++r) {
      const Pose2 T_sensor_rack = T_sensor_world * world.racks[r].T_world_rack;
      if (std::hypot(T_sensor_rack.x, T_sensor_rack.y) > sensor.range_max) continue;
      const int index = static_cast<int>(r);
      f.truth.push_back(
          {config.racks[static_cast<std::size_t>(world.racks[r].model)].name, T_sensor_rack});
      f.truth_rack_index.push_back(index);
      f.legs_visible.push_back(CountVisibleLegs(f.beam_objects, index, config.min_leg_returns));
    }
    sink(std::move(f));
  }
}

}  // namespace rackdet
