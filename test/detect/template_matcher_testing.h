// Scenes and comparisons shared by the template matcher's tests.
#pragma once

#include <algorithm>
#include <cmath>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/raster.h"
#include "rackdet/detect/template_matcher.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/sim/raycast.h"

namespace rackdet {
namespace testing_matcher {

inline RackModel LoadModel(const std::string& name) {
  return LoadRackModel(std::string(RACKDET_SOURCE_DIR) + "/models/" + name + ".rack");
}

/// A 270 deg, 0.25 deg LiDAR (1081 beams) at the sensor origin with Gaussian range noise.
/// `legs_seen`: the distinct rack legs (AddRackParts ids) that returned a point in the image.
inline Points2 ScanScene(const RaycastScene& scene, std::mt19937& rng, double noise = 0.01,
                         std::vector<int>* legs_seen = nullptr) {
  std::vector<double> angles;
  for (int i = 0; i < 1081; ++i) angles.push_back(DegToRad(-135.0 + 0.25 * i));
  const std::vector<RayHit> hits = CastRays(scene, Point2::Zero(), angles);
  std::normal_distribution<double> n(0.0, noise);
  Points2 points;
  for (std::size_t i = 0; i < hits.size(); ++i) {
    if (!hits[i].hit() || hits[i].range > 30.0) continue;
    const double r = hits[i].range + n(rng);
    points.emplace_back(r * std::cos(angles[i]), r * std::sin(angles[i]));
    const int leg = ObjectLegIndex(hits[i].object);
    if (legs_seen != nullptr && leg >= 0 && std::fabs(points.back().x()) < 4.0 &&
        std::fabs(points.back().y()) < 4.0 &&
        std::find(legs_seen->begin(), legs_seen->end(), leg) == legs_seen->end()) {
      legs_seen->push_back(leg);
    }
  }
  return points;
}

/// A random rack pose 0.5-3.5 m away within the field of view, the sensor outside the
/// rack's footprint (it is not docking under it).
inline Pose2 RandomRackPose(const RackModel& rack, std::mt19937& rng) {
  std::uniform_real_distribution<double> range(0.5, 3.5), bearing(DegToRad(-120), DegToRad(120)),
      yaw(-kPi, kPi);
  for (;;) {
    const double r = range(rng), b = bearing(rng);
    const Pose2 T(r * std::cos(b), r * std::sin(b), yaw(rng));
    const Point2 sensor_in_rack = T.Inverse() * Point2(0.0, 0.0);
    double hx = 0.0, hy = 0.0;
    for (const RackLeg& leg : rack.legs) {
      hx = std::max(hx, std::fabs(leg.center.x()) + leg.size);
      hy = std::max(hy, std::fabs(leg.center.y()) + leg.size);
    }
    if (std::fabs(sensor_in_rack.x()) < hx + 0.1 && std::fabs(sensor_in_rack.y()) < hy + 0.1)
      continue;
    return T;
  }
}

inline std::string Describe(const Pose2& p) {
  std::ostringstream s;
  s << "(" << p.x << ", " << p.y << ", " << RadToDeg(p.yaw) << " deg)";
  return s.str();
}

inline std::string Describe(const Candidate& c) {
  std::ostringstream s;
  s << Describe(c.T_sensor_rack) << " score " << c.score << " heading " << c.heading_index
    << " cell " << c.col << "," << c.row << " rack " << c.rack_index;
  return s.str();
}

inline bool SameCandidates(const std::vector<Candidate>& a, const std::vector<Candidate>& b,
                           std::string* why) {
  if (a.size() != b.size()) {
    *why = "sizes " + std::to_string(a.size()) + " vs " + std::to_string(b.size());
    return false;
  }
  for (std::size_t i = 0; i < a.size(); ++i) {
    const Candidate &x = a[i], &y = b[i];
    if (x.score != y.score || x.heading_index != y.heading_index || x.col != y.col ||
        x.row != y.row || x.rack_index != y.rack_index || x.T_sensor_rack.x != y.T_sensor_rack.x ||
        x.T_sensor_rack.y != y.T_sensor_rack.y || x.T_sensor_rack.yaw != y.T_sensor_rack.yaw) {
      *why = "at " + std::to_string(i) + ": " + Describe(x) + " vs " + Describe(y);
      return false;
    }
  }
  return true;
}

inline BinaryImage RandomImage(std::mt19937& rng, double density, const RasterConfig& raster) {
  BinaryImage image = Rasterize({}, raster);
  std::bernoulli_distribution occupied(density);
  for (auto& v : image.data) v = occupied(rng) ? 1 : 0;
  return image;
}

// A scene with two racks, walls and clutter; used for the thread and window tests.
struct ClutterScene {
  Pose2 rack_pose_a, rack_pose_b;
  BinaryImage image;
};

inline ClutterScene MakeClutterScene(const RackModel& rack, std::mt19937& rng) {
  ClutterScene s;
  s.rack_pose_a = Pose2(2.0, 0.8, 0.3);
  s.rack_pose_b = Pose2(1.2, -2.2, -1.2);
  RaycastScene scene;
  scene.AddRack(rack, s.rack_pose_a, 0);
  scene.AddRack(rack, s.rack_pose_b, 1);
  scene.AddSegment(Point2(3.6, -3.0), Point2(3.6, 3.0));
  scene.AddSegment(Point2(-2.0, 3.0), Point2(3.6, 3.0));
  scene.AddBox(Pose2(-1.5, -1.5, 0.4), 0.3, 0.2);
  scene.AddCircle(Point2(0.5, 1.5), 0.06);
  scene.AddCircle(Point2(0.7, 1.6), 0.06);
  s.image = Rasterize(ScanScene(scene, rng), RasterConfig{});
  return s;
}

}  // namespace testing_matcher
}  // namespace rackdet
