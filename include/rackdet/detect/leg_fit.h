// Fitting a rack pose to its legs' exact surfaces (squares and circles of the rack model).
//
// The scan's points near the legs are fitted by least squares of their distance to the leg
// surface they came from: on a round leg | |p - c| - r |, on a square leg the distance to the
// line of the face the point's beam hit first (the sensor is the origin of the sensor frame).
// Tying a square-leg point to that face, not to the nearest part of the square, is what makes
// the fit unbiased: a point that noise pushes inside the square near a corner is nearer the
// adjacent face, so a nearest-surface (or nearest-reference-point) fit counts inward errors
// less than outward ones and settles a few millimetres towards the sensor on 5 cm legs.
//
// Two users: the evaluation's oracle floor (oracle_fit.h: points and faces chosen at the truth)
// and the detector's last stage (FitLegs: points and faces chosen at the ICP's pose, chosen
// again at the new pose until they settle). Pure computation, no state.
#pragma once

#include <memory>
#include <vector>

#include "rackdet/core/types.h"

namespace rackdet {

/// Signed distance from a rack-frame point to one leg's surface (negative inside); its
/// gradient with respect to the point (unit length) goes to *gradient when not null.
double SignedDistanceToLeg(const RackLeg& leg, const Point2& p_rack, Point2* gradient = nullptr);

/// Unsigned distance from a rack-frame point to the nearest leg surface (inf: no legs).
double DistanceToLegs(const RackModel& rack, const Point2& p_rack);

struct LegSurfaceFitConfig {
  int max_iterations = 50;        ///< Levenberg-Marquardt iterations
  double step_tolerance = 1e-10;  ///< [m or rad] stop when the update is below
};

/// Levenberg-Marquardt fit of T_sensor_rack minimizing the sum of squared point-to-leg
/// distances, started at T_sensor_rack_start. Each point is tied, at T_sensor_rack_associate,
/// to its nearest leg and, on a square leg, to the face its beam hit (the first facing face
/// the beam crosses, else the facing face nearest to the point). Fewer than 3 points or no
/// legs: returns the start.
Pose2 FitLegSurfaces(const RackModel& rack, const Points2& points_sensor,
                     const Pose2& T_sensor_rack_associate, const Pose2& T_sensor_rack_start,
                     const LegSurfaceFitConfig& config = {});

/// The detector's last stage (a documented addition to the paper's pipeline, on by default):
/// the ICP's pose polished against the rack model itself. ICP pairs each point with its
/// nearest reference point, which near a square leg's corners is the side face for points
/// that came from the front one; that leaves a 1-2 mm bias towards the sensor (data/scans:
/// up to 1.4x the oracle floor's RMSE on square legs), which this removes.
///
/// Rounds: the points within `max_distance` of a leg at the current pose are tied to their
/// targets there and fitted (Levenberg-Marquardt, Huber weights); again at the new pose until
/// it settles. Round legs: the exact circle residual constrains a 4 cm leg's centre only
/// across the beam (its silhouette, which ICP's point-to-point pairs do see, is lost), so each
/// round-leg point also keeps its position along the circle where the ICP put it, with weight
/// `round_leg_prior` (0: the plain exact fit).
struct LegFitConfig {
  bool enabled = true;
  /// [m] a point within this of a leg's surface at the current pose is fitted (3 sigma of a
  /// ~10 mm sensor; the oracle floor selects with the same distance at the truth).
  double max_distance = 0.03;
  /// [m] ... and, on a square leg, whose beam passes within this of the leg's outline: a point
  /// beside the leg (a post, the leg of a rack 1 cm away) has no face of it to be tied to.
  /// (Round legs need no such check: a point's distance to the circle is its true distance.
  /// Measured on data/scans, the check on round legs at 1 cm dropped edge points unevenly and
  /// biased x at 2-3 m to 1.29x the oracle floor.) < 0: not checked.
  double beam_tolerance = 0.01;
  int rounds = 4;            ///< associations at the new pose, at most
  int min_points = 6;        ///< fewer points near the legs: the ICP pose stands
  int min_legs = 2;          ///< legs with a point: one leg leaves the yaw unconstrained
  /// [m], [rad] a fit moving the pose further than this from the ICP's is not a polish: the
  /// ICP pose stands. Measured on data/scans: 2 cm kept a few 3 cm ICP errors the fit had
  /// corrected; 5 cm let a look-alike in clutter-negative-tim571 slide onto a table's legs.
  double max_shift = 0.04;
  double max_rotation = 0.05;
  /// [robust sigmas] Huber threshold of the residuals (mixed pixels at a leg's edges, a stray
  /// return within the gate); 0: plain least squares.
  double huber = 1.345;
  double round_leg_prior = 1.0;  ///< [-] weight of the along-circle prior, relative to a residual
  /// The solver stops at 1e-6 m or rad: a micrometre, where the range fit refines the pose
  /// after it (1e-10, the oracle's, made the same poses to within 0.01 mm on data/scans at
  /// 0.46 M instructions a scan on dock-approach-rack-a-tim571 instead of 0.35 M).
  LegSurfaceFitConfig solver{50, 1e-6};
};

struct LegFitResult {
  Pose2 T_sensor_rack;   ///< the fitted pose, or the initial one when !applied
  bool applied = false;  ///< false: too few points or legs, or it moved too far
  int points = 0;        ///< points fitted in the last round
  int legs = 0;          ///< legs with at least one of them
  int rounds = 0;        ///< associations made
  double rms = 0.0;      ///< [m] RMS point-to-target distance at the fitted pose
};

LegFitResult FitLegs(const RackModel& rack, const Points2& points_sensor,
                     const Pose2& T_sensor_rack_init, const LegFitConfig& config = {});

namespace internal {
struct LegFitBuffers;
}  // namespace internal

/// FitLegs' reusable working memory: one per thread calling it. Once its buffers have grown,
/// FitLegs with it allocates nothing.
class LegFitScratch {
 public:
  LegFitScratch();
  ~LegFitScratch();
  LegFitScratch(LegFitScratch&&) noexcept;
  LegFitScratch& operator=(LegFitScratch&&) noexcept;
  /// Grows the buffers for `points` scan points and `legs` legs at once (FitLegs grows them
  /// as it needs them).
  void Reserve(std::size_t points, std::size_t legs);
  internal::LegFitBuffers& buffers();

 private:
  std::unique_ptr<internal::LegFitBuffers> impl_;
};

/// FitLegs in `scratch`'s buffers: the same result.
LegFitResult FitLegs(const RackModel& rack, const Points2& points_sensor,
                     const Pose2& T_sensor_rack_init, const LegFitConfig& config,
                     LegFitScratch* scratch);

}  // namespace rackdet
