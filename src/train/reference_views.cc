// Reference views by ray casting (see reference_views.h).
#include "rackdet/train/reference_views.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#include "rackdet/sim/raycast.h"

namespace rackdet {
namespace {

// The samples of one part (a leg or a panel) and the scene that may hide them.
struct Part {
  std::vector<SurfaceSample> samples;
  RaycastScene scene;
  bool two_sided = false;  // a panel is seen from either side, a leg face only from outside
};

std::vector<Part> Parts(const RackModel& rack, double spacing, bool inter_leg_occlusion) {
  RaycastScene whole;
  whole.AddRack(rack, Pose2(), 0);
  std::vector<Part> parts;
  for (const RackLeg& leg : rack.legs) {
    Part part;
    part.samples = SampleLegSurface(leg, spacing);
    if (inter_leg_occlusion) {
      part.scene = whole;
    } else {
      RackModel alone;
      alone.legs.push_back(leg);
      part.scene.AddRack(alone, Pose2(), 0);
    }
    parts.push_back(std::move(part));
  }
  for (const RackPanel& panel : rack.panels) {
    Part part;
    part.samples = SamplePanelSurface(panel, spacing);
    part.two_sided = true;
    if (inter_leg_occlusion) {
      part.scene = whole;
    } else {
      part.scene.AddSegment(panel.a, panel.b, 0);
    }
    parts.push_back(std::move(part));
  }
  return parts;
}

void CheckSpacing(const ReferenceViewConfig& config) {
  if (!(config.point_spacing > 0.0) || !std::isfinite(config.point_spacing)) {
    throw std::invalid_argument("reference views: point_spacing must be > 0");
  }
}

}  // namespace

std::vector<NamedViewpoint> DefaultViewpoints(const RackModel& rack, double view_distance) {
  double x0 = 0.0, x1 = 0.0, y0 = 0.0, y1 = 0.0;
  bool first = true;
  const auto grow = [&](const Point2& p, double r) {
    if (first) {
      x0 = p.x() - r, x1 = p.x() + r, y0 = p.y() - r, y1 = p.y() + r;
      first = false;
      return;
    }
    x0 = std::min(x0, p.x() - r), x1 = std::max(x1, p.x() + r);
    y0 = std::min(y0, p.y() - r), y1 = std::max(y1, p.y() + r);
  };
  for (const RackLeg& leg : rack.legs) grow(leg.center, 0.5 * leg.size);
  for (const RackPanel& panel : rack.panels) grow(panel.a, 0.0), grow(panel.b, 0.0);
  const double cx = 0.5 * (x0 + x1), cy = 0.5 * (y0 + y1);
  const double d = view_distance;
  const auto looking_at_centre = [&](const std::string& name, double x, double y) {
    return NamedViewpoint{name, Pose2(x, y, std::atan2(cy - y, cx - x))};
  };
  // One viewpoint per region of the 3 x 3 grid cut by the legs' faces (header comment).
  return {
      looking_at_centre("front", x0 - d, cy),
      looking_at_centre("front-left", x0 - d, y1 + 0.5 * d),
      looking_at_centre("front-right", x0 - d, y0 - 0.5 * d),
      looking_at_centre("left", cx, y1 + d),
      looking_at_centre("right", cx, y0 - d),
      NamedViewpoint{"under", Pose2(cx, cy, 0.0)},
      looking_at_centre("back", x1 + d, cy),
      looking_at_centre("back-left", x1 + d, y1 + 0.5 * d),
      looking_at_centre("back-right", x1 + d, y0 - 0.5 * d),
  };
}

std::vector<ReferenceView> BuildReferenceViews(const RackModel& rack,
                                               const ReferenceViewConfig& config) {
  CheckSpacing(config);
  const std::vector<NamedViewpoint> viewpoints =
      config.viewpoints.empty() ? DefaultViewpoints(rack, config.view_distance) : config.viewpoints;
  const std::vector<Part> parts = Parts(rack, config.point_spacing, config.inter_leg_occlusion);

  std::vector<ReferenceView> views;
  for (const NamedViewpoint& vp : viewpoints) {
    ReferenceView view;
    view.name = vp.name;
    view.T_rack_viewpoint = vp.T_rack_viewpoint;
    const Point2 origin(vp.T_rack_viewpoint.x, vp.T_rack_viewpoint.y);
    for (const Part& part : parts) {
      for (const SurfaceSample& s : part.samples) {
        const Point2 to = s.point - origin;
        const double range = to.norm();
        if (range <= 0.0) continue;
        Point2 normal = s.normal;
        const double facing = -normal.dot(to) / range;
        if (std::abs(facing) < 1e-9) continue;  // seen exactly edge-on
        if (facing < 0.0) {
          if (!part.two_sided) continue;
          normal = -normal;
        }
        // The beam through the sample: visible if nothing in the scene is hit before it.
        const RayHit hit = CastRay(part.scene, origin, to / range);
        if (!hit.hit() || hit.range < range - 1e-7) continue;
        view.points_rack.push_back(s.point);
        view.normals_rack.push_back(normal);
      }
    }
    views.push_back(std::move(view));
  }
  return views;
}

}  // namespace rackdet
