// Multi-reference ICP (paper II.B.3, eqs. (7)-(9), Fig. 4): refines the cascade's coarse
// rack pose against several reference views of the rack and keeps the best fit.
//
// Per reference (eq. (7)): the scan points within the references' radius (plus a margin) of
// the coarse rack origin are taken into the coarse ("init", the paper's T') rack frame; each
// iteration pairs every point with its nearest reference point (k-d tree), keeps the pairs
// closer than a gate that shrinks from `initial_max_distance` towards `final_max_distance`
// (and never above sigma_factor x the robust sigma of the current distances), and applies
// the closed-form SE(2) least-squares update (centroids + atan2 of the cross-covariance),
// limited to a trust region (a step never moves further than the gate or turns more than
// max_rotation_step), until the update is below tolerance with the gate fully shrunk. Once
// the gate is narrow, pairs whose reference surface faces away from the sensor are dropped
// (a LiDAR never sees a face from behind; this stops the front arc of a round leg settling
// on a back arc, or a scan matching a view from the other side).
//
// Refinement (documented addition, on by default): once point-to-point has converged, a
// few Gauss-Newton point-to-plane iterations against the same nearest reference points
// and their exact surface normals remove what is left of point-to-point's bias: nearest-
// point residuals lie partly along the face (sampling, noise near the face ends), which
// point-to-plane ignores, so the fit approaches the exact point-to-surface least squares.
// It is still the paper's ICP (same correspondences, same references, same gate).
//
// Selection (eq. (8)): the paper keeps the reference with the smallest average distance
// error. Inlier RMS alone would favour a reference that explains fewer points (it just drops
// the others as outliers), so every reference is scored on the same cropped point set by the
// truncated mean  (1/N) sum_i min(d_i, selection_distance)^2 ; lowest wins, ties to the lowest
// index, only converged fits compete (if none converged, the best unconverged is returned
// with converged = false).
//
// Composition (eq. (9)): T_sensor_rack = T_sensor_rack_init * T_init_rack, where
// T_init_rack = T_rack_init^-1 is the inverse of the ICP's transform (eq. (8)).
//
// Contract: the trees are built once in the constructor; Refine() and RefineWith() are
// const, keep no state and may run concurrently from any number of threads. Results do not
// depend on threads. Per-scan failures (too few points) are values (converged = false).
#pragma once

#include <string>
#include <vector>

#include "rackdet/core/kdtree.h"
#include "rackdet/core/types.h"
#include "rackdet/detect/reference_view.h"

namespace rackdet {

struct IcpConfig {
  double crop_margin = 0.15;           ///< [m] beyond the farthest reference point
  int max_iterations = 50;             ///< point-to-point iterations per reference
  /// [m] first correspondence gate: reaches a leg displaced by a 5 cm / 5 deg initial error
  /// (up to ~11 cm); clutter closer than this behind the legs can still pull the first steps.
  double initial_max_distance = 0.15;
  double final_max_distance = 0.03;    ///< [m] smallest gate (~3 sigma of the range noise)
  double gate_shrink = 0.8;            ///< [-] gate factor per iteration
  double sigma_factor = 3.0;           ///< [-] gate <= this x robust sigma of the distances
  double translation_tolerance = 1e-4;  ///< [m] converged when the update is below ...
  double rotation_tolerance = 1e-4;     ///< [rad] ... both tolerances
  int min_inliers = 6;                 ///< fewer pairs: not converged
  /// Drop pairs whose reference surface faces away from the sensor (needs normals): a LiDAR
  /// never sees a face from behind. Off reproduces the plain ICP of the paper's baseline.
  bool reject_back_facing = true;
  double facing_max_distance = 0.06;   ///< [m] ... applied once the gate is this narrow
  bool point_to_plane = true;          ///< the refinement above (needs reference normals)
  int point_to_plane_iterations = 10;
  double max_rotation_step = 0.1;      ///< [rad] trust region of one point-to-point step
  /// [m] a larger point-to-plane step abandons the refinement (keeps point-to-point). On
  /// small round legs point-to-point settles up to ~2 cm off along the face (its pairs are
  /// the nearest of sparse samples): 0.01 abandoned those corrections, 0.02 keeps them
  /// (data/scans: scene/band cells above 1.25x the oracle floor 9 -> 6 of 29).
  double refinement_max_step = 0.02;
  /// [rad] the same for the step's rotation. 0.02 would take 2 more cells under 1.25x, but
  /// lets a few round-leg fits among mixed pixels and spurious returns swing by 2-3 deg
  /// (icp_test's WallMixedPixelsAndSpuriousPointsDoNotBiasRoundLegs on armhf's realization).
  double refinement_max_rotation = 0.01;
  double selection_distance = 0.05;    ///< [m] truncation of the eq. (8) selection score
};

struct IcpResult {
  Pose2 T_sensor_rack;      ///< eq. (9) when converged, else the initial pose
  bool converged = false;
  int iterations = 0;       ///< point-to-point + point-to-plane iterations of this fit
  int inliers = 0;          ///< pairs within the final gate
  double fit_error = 0.0;   ///< [m] RMS point-to-point distance of the inliers
  int reference = -1;       ///< index of the reference used (the winner for Refine)
  std::string reference_name;
  int points = 0;           ///< scan points within the crop radius
  double selection_cost = 0.0;  ///< [m^2] the eq. (8) score above (lower is better)
};

class MultiReferenceIcp {
 public:
  /// Throws std::invalid_argument when there is no reference, a reference has no points,
  /// or its normals are neither empty nor one per point.
  MultiReferenceIcp(std::vector<ReferenceView> references, const IcpConfig& config);

  /// Eq. (8): every reference, the best fit wins.
  IcpResult Refine(const Points2& points_sensor, const Pose2& T_sensor_rack_init) const;
  /// Eq. (7) against one reference (0 <= reference < size()).
  IcpResult RefineWith(int reference, const Points2& points_sensor,
                       const Pose2& T_sensor_rack_init) const;

  int size() const { return static_cast<int>(references_.size()); }
  const std::vector<ReferenceView>& references() const { return references_; }
  const IcpConfig& config() const { return config_; }
  double crop_radius() const { return crop_radius_; }  ///< [m]

 private:
  IcpResult Fit(int reference, const Points2& points_init, const Pose2& T_sensor_rack_init) const;
  Points2 Crop(const Points2& points_sensor, const Pose2& T_sensor_rack_init) const;

  std::vector<ReferenceView> references_;
  std::vector<KdTree2> trees_;
  IcpConfig config_;
  double crop_radius_ = 0.0;
};

}  // namespace rackdet
