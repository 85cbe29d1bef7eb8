// Exact 2-D ray casting against a scene of primitives: the geometry under the simulator and
// the reference-view generator. Pure computation.
#pragma once

#include <limits>
#include <vector>

#include "rackdet/core/types.h"

namespace rackdet {

/// A scene of world-frame primitives that stop a beam: circles (round legs, posts, people's
/// legs) and segments (walls, faces of square legs, boxes, panels). Each primitive carries
/// an object id so a hit can be traced back to what produced it (-1 for clutter).
struct RaycastScene {
  struct Circle {
    Point2 center = Point2::Zero();
    double radius = 0.0;
    int object = -1;
  };
  struct Segment {
    Point2 a = Point2::Zero();
    Point2 b = Point2::Zero();
    int object = -1;
  };
  std::vector<Circle> circles;
  std::vector<Segment> segments;

  void AddCircle(const Point2& c, double r, int object = -1);
  void AddSegment(const Point2& a, const Point2& b, int object = -1);
  /// An oriented rectangle: centre, half sizes along its own axes, its yaw in the world.
  void AddBox(const Pose2& T_world_box, double half_x, double half_y, int object = -1);
  /// Adds a rack's legs and panels at T_world_rack, all tagged with `object`.
  void AddRack(const RackModel& rack, const Pose2& T_world_rack, int object);
  /// Adds a rack like AddRack, but tags each part on its own: leg k gets
  /// RackPartObject(rack_index, k), every panel RackPartObject(rack_index, kRackPanelPart).
  /// Needs rack.legs.size() <= kRackPanelPart.
  void AddRackParts(const RackModel& rack, const Pose2& T_world_rack, int rack_index);

  std::size_t size() const { return circles.size() + segments.size(); }
};

// Object ids of rack parts (what AddRackParts and the simulator tag with):
//   object = rack_index * kRackObjectStride + part, part = leg index (0..14) or
//   kRackPanelPart (15) for panels. Ids < 0 are not rack parts (-1 = clutter, walls).
constexpr int kRackObjectStride = 16;
constexpr int kRackPanelPart = 15;
inline int RackPartObject(int rack_index, int part) {
  return rack_index * kRackObjectStride + part;
}
/// The rack index of a rack-part object id, -1 for anything else.
inline int ObjectRackIndex(int object) { return object < 0 ? -1 : object / kRackObjectStride; }
/// The leg index of a rack-part object id, -1 for panels and anything else.
inline int ObjectLegIndex(int object) {
  if (object < 0) return -1;
  const int part = object % kRackObjectStride;
  return part == kRackPanelPart ? -1 : part;
}

struct RayHit {
  double range = std::numeric_limits<double>::infinity();  ///< [m] inf = nothing hit
  int object = -1;                                         ///< object id of the primitive hit
  /// Which primitive was hit: its index in scene.circles, or circles.size() + its index in
  /// scene.segments; -1 for no hit.
  int primitive = -1;
  bool hit() const { return range < std::numeric_limits<double>::infinity(); }
};

/// The nearest intersection of the ray origin + t * direction (t >= 0, |direction| = 1)
/// with the scene. Only the faces a ray can reach are ever returned, so occlusion is exact.
RayHit CastRay(const RaycastScene& scene, const Point2& origin, const Point2& direction);

/// Casts a fan of rays from one origin, ray k along world angle `angles[k]` [rad] (direction
/// (cos, sin)). Returns exactly what CastRay returns ray by ray (same ranges, same object on
/// ties), but bins the primitives by the angle they subtend from `origin`, so a scan costs
/// about O(rays + primitives) instead of O(rays * primitives).
std::vector<RayHit> CastRays(const RaycastScene& scene, const Point2& origin,
                             const std::vector<double>& angles);

}  // namespace rackdet
