// What the simulator's scenarios share (simulator.cc, docking_run.cc): the seeded random
// transforms and the densely sampled path the robot drives. Private to rackdet_sim.
//
// Randomness: our own transforms of the raw 64-bit stream, so that the numbers do not depend
// on the standard library's distribution algorithms.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <random>
#include <vector>

#include "rackdet/core/types.h"

namespace rackdet::internal {

inline double Uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);  // [0, 1)
}
inline double Uniform(std::mt19937_64& rng, double lo, double hi) {
  return lo + (hi - lo) * Uniform01(rng);
}
inline int UniformInt(std::mt19937_64& rng, int lo, int hi) {  // [lo, hi]
  return lo + static_cast<int>(rng() % static_cast<std::uint64_t>(hi - lo + 1));
}
inline bool Chance(std::mt19937_64& rng, double p) { return Uniform01(rng) < p; }
// Box-Muller, one value per call (no cached second value: no hidden state).
inline double Normal(std::mt19937_64& rng) {
  const double u1 = 1.0 - Uniform01(rng);  // (0, 1]
  const double u2 = Uniform01(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
}

// Independent streams from one seed (SplitMix64 finalizer). SimulateScenario's streams:
// 0 the world, 1 the motion, 2 the scans' noise, 3 docking-run's odometry.
inline std::uint64_t DeriveSeed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// A path as densely sampled poses with their arc length.
struct Path {
  std::vector<Pose2> poses;
  std::vector<double> s;  ///< [m] cumulative arc length

  void Append(const Pose2& p) {
    if (!poses.empty()) {
      s.push_back(s.back() + std::hypot(p.x - poses.back().x, p.y - poses.back().y));
    } else {
      s.push_back(0.0);
    }
    poses.push_back(p);
  }
  double length() const { return s.empty() ? 0.0 : s.back(); }
  Pose2 At(double d) const {
    if (d <= 0.0) return poses.front();
    if (d >= length()) return poses.back();
    const std::size_t k =
        static_cast<std::size_t>(std::upper_bound(s.begin(), s.end(), d) - s.begin());
    const double seg = s[k] - s[k - 1];
    const double f = seg > 0.0 ? (d - s[k - 1]) / seg : 0.0;
    const Pose2& a = poses[k - 1];
    const Pose2& b = poses[k];
    return {a.x + f * (b.x - a.x), a.y + f * (b.y - a.y),
            WrapAngle(a.yaw + f * AngleDiff(b.yaw, a.yaw))};
  }
};

// A cubic Hermite curve from p0 (tangent m0) to p1 (tangent m1) in the frame T_world_frame,
// appended to `path` in `steps` steps, each pose heading along the curve.
inline void AppendHermite(const Pose2& T_world_frame, const Point2& p0, const Point2& m0,
                          const Point2& p1, const Point2& m1, int steps, Path* path) {
  for (int k = 0; k <= steps; ++k) {
    const double u = static_cast<double>(k) / steps, u2 = u * u, u3 = u2 * u;
    const Point2 p = (2 * u3 - 3 * u2 + 1) * p0 + (u3 - 2 * u2 + u) * m0 + (-2 * u3 + 3 * u2) * p1 +
                     (u3 - u2) * m1;
    const Point2 dp = (6 * u2 - 6 * u) * p0 + (3 * u2 - 4 * u + 1) * m0 + (-6 * u2 + 6 * u) * p1 +
                      (3 * u2 - 2 * u) * m1;
    path->Append(T_world_frame * Pose2(p.x(), p.y(), std::atan2(dp.y(), dp.x())));
  }
}

}  // namespace rackdet::internal
