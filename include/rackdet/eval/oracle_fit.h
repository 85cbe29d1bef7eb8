// The evaluation's "oracle floor": the best pose a scan's own points on the rack allow.
//
// Least squares of the exact point-to-leg-surface distance (square legs: distance to the
// face the beam hit; round legs: | |p - c| - r |) over the points that truly lie on the
// legs, started at the truth. Its error is what the range noise alone costs; a pose estimator
// cannot be expected to beat it. Pure computation.
#pragma once

#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/leg_fit.h"

namespace rackdet {

/// The points of a scan that truly lie on the rack's legs, chosen geometrically: within
/// `max_distance` of a true leg surface at the truth pose. Geometry works for any recorded
/// scan with a truth pose (no simulator object ids needed); 3 cm keeps the points of a
/// sensor with up to ~10 mm range noise (3 sigma) and drops the wall and clutter beyond.
Points2 SelectPointsOnLegs(const RackModel& rack, const Points2& points_sensor,
                           const Pose2& T_sensor_rack_truth, double max_distance = 0.03);

using OracleFitConfig = LegSurfaceFitConfig;

/// FitLegSurfaces (leg_fit.h) associated at and started from the truth: each point tied at the
/// truth to its leg and, on a square leg, to the face its beam hit. With fewer than 3 points,
/// the truth.
Pose2 OracleFit(const RackModel& rack, const Points2& points_sensor_on_legs,
                const Pose2& T_sensor_rack_truth, const OracleFitConfig& config = {});

}  // namespace rackdet
