// The Cramér-Rao bound of a rack's pose from one scan: the accuracy target of `rackdet eval`.
//
// Each beam i whose noise-free first hit is a leg of the rack measures r_i = h_i(pose) + n_i,
// n_i ~ N(0, sigma(h_i)^2), with h_i the exact ray-cast range of beam i against the rack at
// T_sensor_rack. The Fisher information of (x, y, yaw) of T_sensor_rack is
// J = sum_i grad h_i grad h_i^T / sigma_i^2 and diag(J^-1) bounds the variance of any unbiased
// estimator of the pose from these ranges.
//
// The gradient is analytic for both leg surfaces, a square leg's face (a segment) and a round
// leg (a circle): with d the beam's unit direction, p the hit point and n the surface's unit
// normal there, a pose change moves the surface's material point at p by v, which changes the
// range by n.v / n.d; so grad h = (n_x, n_y, n.perp(p - t)) / n.d, t the rack origin and
// perp(u) = (-u_y, u_x). (A circle's tangential motion leaves the surface where it is.)
//
// Beams that count (ScanCrb), each judged at the truth, without noise:
//   - the first hit of the beam's ray, against every rack placed (legs and panels: the scan's
//     other truth racks occlude), is a leg of this rack, within the scan's range limits;
//   - no edge: on a square leg the hit is at least CrbConfig::edge_margin from the ends of
//     its face (a corner or the leg's silhouette, where the range is not smooth in the pose);
//   - no graze: the angle between the beam and the surface normal is at most
//     CrbConfig::max_incidence (near the tangent, and so near a round leg's silhouette, the
//     range is not a smooth function of the pose at the noise's scale);
//   - with CrbConfig::measured_gate_sigmas > 0, the recorded range of that beam is valid and
//     within that many sigma of the noise-free leg range: what is not among the racks placed
//     (people, clutter, walls) and hides the leg, dropouts, spurious returns and the mixed
//     pixels at a leg's silhouette are not counted.
// A rack has a bound when J is well conditioned and the bound stays local (max_spread).
//
// Pure computation; thread-safe (no state).
#pragma once

#include <Eigen/Core>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/beam_model.h"  // RangeNoise

namespace rackdet {

/// Which beams count (see the file comment).
struct CrbConfig {
  double max_incidence = DegToRad(75.0);  ///< [rad] beam to surface normal, at most
  double edge_margin = 0.002;  ///< [m] a hit on a square leg's face this close to its end: skipped
  /// Recorded range within this many sigma of the noise-free one; 0: ranges not looked at.
  double measured_gate_sigmas = 5.0;
  /// J's smallest eigenvalue below this fraction of its largest (yaw in rad scaled by 1 m):
  /// no bound. Catches fewer than 3 beams, a single face, a single round leg.
  double min_eigen_ratio = 1e-9;
  /// The bound is local (each beam tied to the surface it hits at the truth): a bound whose
  /// standard deviation in x or y, or in yaw times the farthest leg's distance from the rack
  /// origin, exceeds this fraction of the smallest leg's size is no bound.
  double max_spread = 0.5;
};

/// A rack placed in the sensor frame. `model` is not owned.
struct PlacedRack {
  const RackModel* model = nullptr;
  Pose2 T_sensor_rack;
};

/// The bound for one rack. Pose components are x [m], y [m], yaw [rad] of T_sensor_rack.
struct RackCrb {
  bool bounded = false;         ///< J is well conditioned: `covariance` holds J^-1
  int beams = 0;                ///< beams that count
  std::vector<int> beam_index;  ///< which: indices into the scan's beams, increasing
  Eigen::Matrix3d information = Eigen::Matrix3d::Zero();  ///< J [1/m^2, 1/(m rad), 1/rad^2]
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();   ///< J^-1 when bounded, else zero
};

/// One ray against one rack alone: its noise-free first hit and the gradient of the range.
struct BeamHit {
  bool hit = false;        ///< the ray hits a leg of the rack (not a panel)
  int leg = -1;            ///< index into RackModel::legs
  int primitive = -1;      ///< which surface: a round leg, or one face of a square leg
  double range = 0.0;      ///< [m]
  double incidence = 0.0;  ///< [rad] between the ray and the surface normal
  Eigen::Vector3d gradient = Eigen::Vector3d::Zero();  ///< d range / d (x [m], y [m], yaw [rad])
};

/// The rays from the sensor origin along `angles` [rad, sensor frame] against the rack at
/// `T_sensor_rack` (legs and panels), one BeamHit per ray. For fitters and tests of the model.
std::vector<BeamHit> CastBeamsAtRack(const RackModel& rack, const Pose2& T_sensor_rack,
                                     const std::vector<double>& angles);

/// The bound of every rack in `racks` (the others occlude it) from `scan`: its beam angles,
/// range limits and, with a gate, its recorded ranges. One RackCrb per rack, in order.
std::vector<RackCrb> ScanCrb(const std::vector<PlacedRack>& racks, const Scan& scan,
                             const RangeNoise& noise, const CrbConfig& config = {});

/// The bound from an information matrix J summed over `beams` beams: its inverse when there
/// are at least 3 beams and J is well conditioned (CrbConfig::min_eigen_ratio).
RackCrb CrbFromInformation(const Eigen::Matrix3d& information, int beams,
                           double min_eigen_ratio = CrbConfig{}.min_eigen_ratio);

}  // namespace rackdet
