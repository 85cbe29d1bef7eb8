// Test helper for the cascade tests: synthetic 2-D LiDAR points of small scenes (legs as
// circles, walls as segments) cast from a sensor at the origin, and windows of racks,
// look-alike tables, walls and clutter. Independent of the simulator on purpose: the
// cascade's unit tests must not move when the simulator does.
#pragma once

#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/haar_cascade.h"

namespace rackdet::testing {

struct MiniScene {
  struct Circle {
    Point2 c;
    double r;
  };
  struct Segment {
    Point2 a, b;
  };
  std::vector<Circle> circles;
  std::vector<Segment> segments;

  /// Four legs at (+-hx, +-hy) of a frame at T_sensor_obj.
  void AddFourLegs(const Pose2& T_sensor_obj, double hx, double hy, double leg_radius) {
    for (int sx : {-1, 1}) {
      for (int sy : {-1, 1}) circles.push_back({T_sensor_obj * Point2(sx * hx, sy * hy), leg_radius});
    }
  }
};

inline double Uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * (static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0));
}
inline double Gauss(std::mt19937_64& rng, double sigma) {
  // Box-Muller on our own uniforms (not <random>'s distributions) for portability.
  const double u1 = std::max(Uniform(rng, 0.0, 1.0), 1e-300), u2 = Uniform(rng, 0.0, 1.0);
  return sigma * std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
}

/// A 270 degree, 0.5 degree scan of the scene from the origin, range noise `sigma`,
/// beams dropped with probability `dropout`.
inline Points2 CastMiniScan(const MiniScene& scene, std::mt19937_64& rng, double sigma = 0.01,
                            double dropout = 0.01, double range_max = 8.0) {
  Points2 pts;
  const int beams = 541;
  for (int i = 0; i < beams; ++i) {
    const double a = DegToRad(-135.0 + 0.5 * i);
    const Point2 d(std::cos(a), std::sin(a));
    double best = std::numeric_limits<double>::infinity();
    for (const auto& c : scene.circles) {
      const double b = d.dot(c.c), disc = b * b - (c.c.squaredNorm() - c.r * c.r);
      if (disc < 0.0) continue;
      const double t = b - std::sqrt(disc);
      if (t > 1e-6) best = std::min(best, t);
    }
    for (const auto& s : scene.segments) {
      const Point2 e = s.b - s.a;
      const double den = d.x() * e.y() - d.y() * e.x();
      if (std::abs(den) < 1e-12) continue;
      const double t = (s.a.x() * e.y() - s.a.y() * e.x()) / den;
      const double u = (s.a.x() * d.y() - s.a.y() * d.x()) / den;
      if (t > 1e-6 && u >= 0.0 && u <= 1.0) best = std::min(best, t);
    }
    const bool drop = Uniform(rng, 0.0, 1.0) < dropout;
    if (best > range_max || drop) continue;
    const double r = best + Gauss(rng, sigma);
    pts.emplace_back(r * d.x(), r * d.y());
  }
  return pts;
}

/// Synthetic rack geometry (rack-a's legs: 1.1 x 0.9 m, 5 cm legs).
constexpr double kRackHalfX = 0.55, kRackHalfY = 0.45, kLegRadius = 0.025;
constexpr double kRes = 0.0528;

/// A random rack pose as seen from the sensor: distance 0.3-3.5 m (sometimes under it),
/// any yaw, within the field of view.
inline Pose2 RandomRackPose(std::mt19937_64& rng) {
  const double d = Uniform(rng, 0.0, 1.0) < 0.1 ? Uniform(rng, 0.0, 0.3) : Uniform(rng, 0.3, 3.5);
  const double bearing = Uniform(rng, -DegToRad(120.0), DegToRad(120.0));
  return {d * std::cos(bearing), d * std::sin(bearing), Uniform(rng, -kPi, kPi)};
}

/// The coarse pose the 1st classifier would report: +-half a cell, +-1 degree.
inline Pose2 Quantize(std::mt19937_64& rng, const Pose2& T) {
  return {T.x + Uniform(rng, -0.5, 0.5) * kRes, T.y + Uniform(rng, -0.5, 0.5) * kRes,
          T.yaw + Uniform(rng, -DegToRad(1.0), DegToRad(1.0))};
}

/// A positive: the rack (sometimes with a wall behind it or a box next to it), cut at a
/// coarse pose.
inline Window RackWindow(std::mt19937_64& rng) {
  const Pose2 T = RandomRackPose(rng);
  MiniScene scene;
  scene.AddFourLegs(T, kRackHalfX, kRackHalfY, kLegRadius);
  if (Uniform(rng, 0.0, 1.0) < 0.3) {  // a wall 1-2 m behind
    const Point2 n = T.y == 0.0 && T.x == 0.0 ? Point2(1, 0) : Point2(T.x, T.y).normalized();
    const Point2 c = Point2(T.x, T.y) + n * Uniform(rng, 1.0, 2.0);
    const Point2 t(-n.y(), n.x());
    scene.segments.push_back({c - 3.0 * t, c + 3.0 * t});
  }
  return ExtractWindow(CastMiniScan(scene, rng), Quantize(rng, T), kRes);
}

/// Negatives: tables of other leg spacings, walls, clutter, and the rack itself cut far
/// off its pose (>= 3 cells or >= 15 degrees).
inline Window NegativeWindow(std::mt19937_64& rng, int kind) {
  MiniScene scene;
  const Pose2 T = RandomRackPose(rng);
  Pose2 cut = Quantize(rng, T);
  switch (kind % 4) {
    case 0: {  // a 4-leg table of clearly different spacing
      double hx = Uniform(rng, 0.15, 0.75), hy = Uniform(rng, 0.15, 0.6);
      if (std::abs(hx - kRackHalfX) < 0.12 && std::abs(hy - kRackHalfY) < 0.12) hx = 0.3;
      scene.AddFourLegs(T, hx, hy, Uniform(rng, 0.015, 0.04));
      break;
    }
    case 1: {  // a wall through or near the window
      const Point2 t(std::cos(T.yaw), std::sin(T.yaw));
      const Point2 c = Point2(T.x, T.y) + Point2(-t.y(), t.x()) * Uniform(rng, -0.4, 0.4);
      scene.segments.push_back({c - 4.0 * t, c + 4.0 * t});
      if (Uniform(rng, 0.0, 1.0) < 0.5) scene.segments.push_back({c, c + Point2(-t.y(), t.x()) * 3.0});
      break;
    }
    case 2: {  // random clutter: posts and short segments
      const int n = 3 + static_cast<int>(Uniform(rng, 0.0, 8.0));
      for (int i = 0; i < n; ++i) {
        const Point2 p = T * Point2(Uniform(rng, -0.8, 0.8), Uniform(rng, -0.7, 0.7));
        if (Uniform(rng, 0.0, 1.0) < 0.6) {
          scene.circles.push_back({p, Uniform(rng, 0.01, 0.08)});
        } else {
          const double a = Uniform(rng, -kPi, kPi), l = Uniform(rng, 0.1, 0.6);
          scene.segments.push_back({p, p + l * Point2(std::cos(a), std::sin(a))});
        }
      }
      break;
    }
    default: {  // the rack, cut well off its pose
      scene.AddFourLegs(T, kRackHalfX, kRackHalfY, kLegRadius);
      if (Uniform(rng, 0.0, 1.0) < 0.5) {
        const double a = Uniform(rng, -kPi, kPi), d = Uniform(rng, 3.0, 8.0) * kRes;
        cut = Pose2(T.x + d * std::cos(a), T.y + d * std::sin(a), T.yaw);
      } else {
        const double dyaw = Uniform(rng, DegToRad(15.0), DegToRad(75.0));
        cut = Pose2(T.x, T.y, T.yaw + (Uniform(rng, 0.0, 1.0) < 0.5 ? dyaw : -dyaw));
      }
      break;
    }
  }
  return ExtractWindow(CastMiniScan(scene, rng), cut, kRes);
}

}  // namespace rackdet::testing
