// Exact 2-D ray casting against a scene of primitives: the geometry under the simulator and
// the reference-view generator. Pure computation.
#pragma once

#include <limits>
#include <vector>

#include "rackdet/types.h"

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
};

struct RayHit {
  double range = std::numeric_limits<double>::infinity();  ///< [m] inf = nothing hit
  int object = -1;  ///< object id of the primitive hit
  bool hit() const { return range < std::numeric_limits<double>::infinity(); }
};

/// The nearest intersection of the ray origin + t * direction (t >= 0, |direction| = 1)
/// with the scene. Only the faces a ray can reach are ever returned, so occlusion is exact.
RayHit CastRay(const RaycastScene& scene, const Point2& origin, const Point2& direction);

}  // namespace rackdet
