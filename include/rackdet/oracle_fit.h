// The evaluation's "oracle floor": the best pose a scan's own points on the rack allow.
//
// Least squares of the exact point-to-leg-surface distance (square legs: distance to the
// face the beam hit; round legs: | |p - c| - r |) over the points that truly lie on the
// legs, started at the truth. Its error is what the range noise alone costs; a pose estimator
// cannot be expected to beat it. Pure computation.
#pragma once

#include <vector>

#include "rackdet/types.h"

namespace rackdet {

/// Signed distance from a rack-frame point to one leg's surface (negative inside); its
/// gradient with respect to the point (unit length) goes to *gradient when not null.
double SignedDistanceToLeg(const RackLeg& leg, const Point2& p_rack, Point2* gradient = nullptr);

/// Unsigned distance from a rack-frame point to the nearest leg surface (inf: no legs).
double DistanceToLegs(const RackModel& rack, const Point2& p_rack);

/// The points of a scan that truly lie on the rack's legs, chosen geometrically: within
/// `max_distance` of a true leg surface at the truth pose. Geometry works for any recorded
/// scan with a truth pose (no simulator object ids needed); 3 cm keeps the points of a
/// sensor with up to ~10 mm range noise (3 sigma) and drops the wall and clutter beyond.
Points2 SelectPointsOnLegs(const RackModel& rack, const Points2& points_sensor,
                           const Pose2& T_sensor_rack_truth, double max_distance = 0.03);

struct OracleFitConfig {
  int max_iterations = 50;
  double step_tolerance = 1e-10;  ///< [m or rad] stop when the update is below
};

/// Levenberg-Marquardt fit of T_sensor_rack minimizing the sum of squared point-to-leg
/// distances, started at (and, with fewer than 3 points, returning) the truth. Each point
/// is tied at the truth to its leg and, on a square leg, to the face its beam hit (the sensor
/// is the origin of the sensor frame): the distance to that face's line, i.e. the distance to
/// the square's boundary without its corner bias (a noisy point pushed inside near a corner
/// would otherwise measure to the neighbouring face). Round legs: | |p - c| - r |.
Pose2 OracleFit(const RackModel& rack, const Points2& points_sensor_on_legs,
                const Pose2& T_sensor_rack_truth, const OracleFitConfig& config = {});

}  // namespace rackdet
