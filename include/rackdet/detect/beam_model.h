// The rack model against the scan's beams: where each beam meets the rack at a pose, and how
// that range moves when the pose does.
//
// A beam is a ray from the sensor (the origin of the sensor frame) along its angle. Against
// a rack at T_sensor_rack it first meets a leg (a square aligned with the rack's axes, or a
// circle), a panel, or nothing. On a leg, with d the ray's unit direction, p the hit point and
// n the surface's unit normal there (facing the ray, n.d < 0), a pose change (dx, dy, dyaw)
// moves the surface's material point at p by v = (dx, dy) + dyaw * perp(p - t), t the rack
// origin and perp(u) = (-u_y, u_x); the range changes by n.v / n.d. So
//   d range / d(x, y, yaw) = (n_x, n_y, n.perp(p - t)) / n.d.
// (A circle's motion along its tangent leaves the surface where it is; a square face's
// motion along itself too, away from its ends.) This is what the range fit (range_fit.h)
// linearizes, and what eval's Cramér-Rao bound (eval/crb.h) sums, there on the simulator's
// independent ray cast: the tests check that the two agree.
//
// Pure computation, no allocation after the buffers have grown; thread-safe (no state).
#pragma once

#include <Eigen/Core>
#include <utility>
#include <vector>

#include "rackdet/core/types.h"

namespace rackdet {

/// A sensor's range noise: two independent Gaussians, a constant one and one growing with
/// the range, sigma(r) = sqrt(sigma^2 + (sigma_rel * r)^2). The simulator draws its noise so
/// (sim/simulator.h, NoiseModel); for a real sensor the configuration gives it (README,
/// "Measuring a sensor's noise").
struct RangeNoise {
  double sigma = 0.010;              ///< [m] constant part
  double sigma_rel = 0.002;          ///< [-] per metre of range
  double Sigma(double range) const;  ///< [m] at `range` [m]
};

/// Where one ray meets a rack.
struct RayOnRack {
  enum class What { kNothing, kLeg, kPanel };
  What what = What::kNothing;
  int leg = -1;            ///< index into RackModel::legs (kLeg)
  int face = -1;           ///< on a square leg: 0 +x, 1 -x, 2 +y, 3 -y (rack frame); -1 round
  double range = 0.0;      ///< [m] along the ray (kLeg, kPanel)
  double cos_incidence = 0.0;  ///< [-] cosine of the angle between ray and surface normal
  /// [m] on a square leg's face, the hit's distance to the nearer end of the face (a corner);
  /// on a round leg, the distance from the hit to the silhouette along the circle's chord
  /// direction is not meaningful: +inf.
  double edge_distance = 0.0;
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();  ///< d range / d (x [m], y [m], yaw [rad])

  bool on_leg() const { return what == What::kLeg; }
};

/// The unit directions (sensor frame) of `scan`'s beams `beams` into *dirs: one sine and
/// cosine per run of consecutive beams, the others turned by one increment from the last.
void BeamDirections(const Scan& scan, const std::vector<int>& beams, Points2* dirs);

/// A rack placed in the sensor frame, ready for rays: the rotation and each leg's centre
/// taken once per pose.
class PlacedRackModel {
 public:
  PlacedRackModel() = default;
  /// `rack` is not owned and must outlive this.
  PlacedRackModel(const RackModel& rack, const Pose2& T_sensor_rack);
  void Place(const RackModel& rack, const Pose2& T_sensor_rack);
  /// Grows the buffers for racks of up to `legs` legs and `panels` panels (Place then
  /// allocates nothing).
  void Reserve(std::size_t legs, std::size_t panels);

  /// The first part of the rack the ray from the sensor origin along the unit direction
  /// `dir` (sensor frame) meets.
  RayOnRack Cast(const Point2& dir) const;

  /// The ray against one surface only: leg `leg`'s circle, or the line through its square's
  /// face `face` (RayOnRack::face), whatever else is in the way and wherever the face ends;
  /// kNothing when it runs parallel to the line or away from it. A fit
  /// holds each beam to the surface it was found on with this, so that its cost stays smooth
  /// while the pose moves (edge_distance is not computed: +inf). A ray past a round leg's
  /// silhouette gets the range of its closest approach to the circle (continuous with the
  /// circle's at the tangent), cos_incidence 0 and that range's gradient.
  RayOnRack CastAt(const Point2& dir, int leg, int face) const;

  /// How far leg `leg` reaches across the line of the ray along `dir` [m]: > 0, the line
  /// crosses the leg's outline, and moving the leg this far across the ray clears it; < 0,
  /// the line passes the leg by that much. (Whether the leg is ahead is not looked at.) Its
  /// gradient over the pose (x, y, yaw) goes to *gradient when not null.
  double LegReach(std::size_t leg, const Point2& dir, Eigen::Vector3d* gradient = nullptr) const;

  /// Appends to *beams the indices of `scan`'s beams whose ray passes within `margin` [m] of
  /// a leg (a superset of the beams that can hit one), increasing and each once. Legs the
  /// sensor stands within `margin` of are skipped (no ray from inside them is defined).
  void BeamsNearLegs(const Scan& scan, double margin, std::vector<int>* beams) const;

  const Pose2& pose() const { return T_; }
  const Point2& leg_center(std::size_t leg) const { return centers_[leg]; }  ///< sensor frame
  const RackModel* rack() const { return rack_; }

 private:
  const RackModel* rack_ = nullptr;
  Pose2 T_;
  double c_ = 1.0, s_ = 0.0;  // cos, sin of T_.yaw
  std::vector<Point2> centers_;  // each leg's centre, sensor frame
  std::vector<std::pair<Point2, Point2>> panels_;  // each panel's ends, sensor frame
};

}  // namespace rackdet
