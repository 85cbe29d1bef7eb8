// The ICP's reference point clouds (paper II.B.3, Fig. 4): the rack as the docking robot's
// LiDAR sees it from several viewpoints, generated from the rack model by ray casting.
//
// Each view samples the leg (and panel) faces visible from its viewpoint densely and
// uniformly (default 1 mm along the surface, no noise), with the exact outward surface
// normal of every point, in the rack frame. Visibility is decided by casting a ray from the
// viewpoint to every surface sample (RaycastScene/CastRay).
//
// Why these viewpoints: a square leg shows a face iff the viewer is on that face's outer
// side, so over all four legs the visible face set depends only on which of 3 x 3 regions
// (x before / between / past the legs, y likewise) the viewer is in. The default views are
// one per region: front, front-left, front-right, left, right, under, back, back-left,
// back-right. The robot drives along the rack's x axis from the front (x < 0, looking +x)
// and ends under it. By default occlusion between legs is ignored (each leg is cast alone):
// which parts a leg hides depends on the exact viewpoint, and a reference missing a face
// the scan sees biases the ICP, while an extra face the scan lacks costs nothing.
//
// The "outline" reference is every face of every leg: the single reference of the paper's
// F-Haar + single ICP baseline (Table I).
#pragma once

#include <string>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/reference_view.h"

namespace rackdet {

struct NamedViewpoint {
  std::string name;
  Pose2 T_rack_viewpoint;
};

struct ReferenceViewConfig {
  double point_spacing = 0.001;  ///< [m] sample spacing along each surface
  /// [m] how far outside the legs' bounding box the default viewpoints stand.
  double view_distance = 1.5;
  bool inter_leg_occlusion = false;  ///< true: cast all legs together (see file comment)
  /// Viewpoints to build; empty: DefaultViewpoints(rack, view_distance).
  std::vector<NamedViewpoint> viewpoints;
};

/// The nine region viewpoints named above, each looking at the rack centre (under: +x).
std::vector<NamedViewpoint> DefaultViewpoints(const RackModel& rack, double view_distance);

/// One reference per viewpoint, in the config's (or the default) order. Views that see
/// nothing are kept (with no points) so that indices follow the viewpoints.
std::vector<ReferenceView> BuildReferenceViews(const RackModel& rack,
                                               const ReferenceViewConfig& config);

}  // namespace rackdet
