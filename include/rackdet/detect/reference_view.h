// The ICP's reference point clouds (paper II.B.3, Fig. 4) as the detector uses them: a
// rack's surface samples in the rack frame, with their outward normals. The viewpoint views
// are generated offline by ray casting (train/reference_views.h) and loaded from `.refs`
// files; the "outline" reference is every face of every leg and both sides of every panel,
// the single reference of the paper's F-Haar + single ICP baseline (Table I), and can be
// built here without a ray caster.
#pragma once

#include <string>
#include <vector>

#include "rackdet/core/types.h"

namespace rackdet {

/// Name of the full-outline reference (all faces), the single-ICP baseline.
inline constexpr const char* kOutlineReferenceName = "outline";

struct ReferenceView {
  std::string name;
  Pose2 T_rack_viewpoint;  ///< the virtual sensor in the rack frame (identity for "outline")
  Points2 points_rack;     ///< [m] surface samples in the rack frame
  /// Unit outward surface normal of each point, rack frame; empty if unknown (then the
  /// ICP's point-to-plane refinement is skipped for this view).
  Points2 normals_rack;
};

/// A point on a rack's surface, rack frame.
struct SurfaceSample {
  Point2 point;   ///< [m]
  Point2 normal;  ///< unit, outward (a panel's: one side, the +90 degree turn of a -> b)
};

/// Uniform samples at the centres of equal cells no longer than `spacing` [m]: a round leg
/// around its circle (at least 8), a square leg face by face (+x, +y, -x, -y, so adjacent
/// faces never share a corner point).
std::vector<SurfaceSample> SampleLegSurface(const RackLeg& leg, double spacing);
/// The same along a panel, one side.
std::vector<SurfaceSample> SamplePanelSurface(const RackPanel& panel, double spacing);

/// Every face of every leg and both sides of every panel, sampled every `point_spacing` [m];
/// named kOutlineReferenceName. Throws std::invalid_argument unless point_spacing > 0.
ReferenceView BuildOutlineReference(const RackModel& rack, double point_spacing = 0.001);

/// The views whose name is not kOutlineReferenceName (the proposed multi-reference set).
std::vector<ReferenceView> ViewpointReferences(const std::vector<ReferenceView>& refs);
/// The views named kOutlineReferenceName (zero or one: the single-ICP baseline).
std::vector<ReferenceView> OutlineReferences(const std::vector<ReferenceView>& refs);

}  // namespace rackdet
