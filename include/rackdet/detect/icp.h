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
// Candidates (documented addition, on by default): which views can win depends on where the
// sensor is relative to the rack (reference_views.h: one view per region of the 3 x 3 grid
// cut by the legs' faces). Refine fits only the views whose region is the coarse pose's
// sensor region or shares an edge with it (view_neighbourhood): from the front, the front,
// front-left, front-right and under views; from a corner, three views; from under the rack,
// the under view and the four beside it (not the corners: the range fit after the leg fit
// sets the final pose, and fitting them there changed no figure of rackdet eval on
// data/scans). Views are placed in
// the grid by their viewpoints against the bounding box of all views' points (the legs).
// Besides the cost, this keeps a far view from winning by a shifted match: the right view's
// faces seen from the left are the left faces a leg's width away.
//
// Correspondences: the nearest reference point within the gate, from a NearestGrid2 per
// reference (exact, the same point the k-d tree finds; kdtree_search = true uses the trees).
//
// Composition (eq. (9)): T_sensor_rack = T_sensor_rack_init * T_init_rack, where
// T_init_rack = T_rack_init^-1 is the inverse of the ICP's transform (eq. (8)).
//
// Contract: the lookups are built once in the constructor; Refine() and RefineWith() are
// const and may run concurrently from any number of threads. Their working memory comes
// from a pool the object owns (one buffer set per concurrent caller, grown on first use and
// reused, so steady-state calls do not allocate); results do not depend on threads or on
// which buffers a call gets. Per-scan failures (too few points) are values (converged = false).
#pragma once

#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "rackdet/core/kdtree.h"
#include "rackdet/core/nearest_grid.h"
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
  /// [m] converged when the update is below this and rotation_tolerance. The leg fit and
  /// the range fit refine the pose after the ICP, whose part is the pairing and the choice
  /// of view: 1e-4 polished each fit for ~4 more iterations (ICP 1.02 -> 0.70 M instructions
  /// a scan on dock-approach-rack-a-tim571), and its final steps, pairs flipping in and
  /// out of the gate, left round-leg fits with a larger fit error (recall 99.54 -> 99.66 %
  /// on data/scans, 99.31 -> 99.43 % and 99.37 -> 99.48 % on seed offsets 500 and 300).
  double translation_tolerance = 1e-3;
  double rotation_tolerance = 1e-3;     ///< [rad] ... both tolerances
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
  /// Candidates: the views whose region is within this many steps (along rows and columns)
  /// of the sensor's region in the 3 x 3 grid; < 0 fits every view (the paper's eq. (8)
  /// over all nine).
  int view_neighbourhood = 1;
  /// Correspondences from the k-d trees instead of the lookup grids: the same nearest points
  /// (ties aside), many times slower; kept as the reference the grids are tested against.
  bool kdtree_search = false;
  double grid_cell = 0.05;  ///< [m] cell of the lookup grids
};

struct IcpResult {
  Pose2 T_sensor_rack;      ///< eq. (9) when converged, else the initial pose
  bool converged = false;
  int iterations = 0;       ///< point-to-point + point-to-plane iterations of this fit
  int inliers = 0;          ///< pairs within the final gate
  double fit_error = 0.0;   ///< [m] RMS point-to-point distance of the inliers
  /// Index of the reference used (the winner for Refine); its name is
  /// references()[reference].name.
  int reference = -1;
  int points = 0;           ///< scan points within the crop radius
  double selection_cost = 0.0;  ///< [m^2] the eq. (8) score above (lower is better)
};

struct IcpScratch;  // Refine's working memory (icp.cc)

class MultiReferenceIcp {
 public:
  /// Throws std::invalid_argument when there is no reference, a reference has no points,
  /// or its normals are neither empty nor one per point.
  MultiReferenceIcp(std::vector<ReferenceView> references, const IcpConfig& config);

  /// Eq. (8) over the candidate references (CandidateReferences), the best fit wins. With
  /// `runner_up`, also the best converged fit of another view there (converged false when
  /// there is none): the detector tries its pose when the beams refute the winner's.
  IcpResult Refine(const Points2& points_sensor, const Pose2& T_sensor_rack_init,
                   IcpResult* runner_up = nullptr) const;
  /// Eq. (7) against one reference (0 <= reference < size()).
  IcpResult RefineWith(int reference, const Points2& points_sensor,
                       const Pose2& T_sensor_rack_init) const;

  /// Grows the pool to `callers` buffer sets for scans of `points` points (the buffers
  /// Refine would otherwise grow on first use), so that later calls do not allocate.
  void Reserve(std::size_t points, int callers) const;

  int size() const { return static_cast<int>(references_.size()); }
  const std::vector<ReferenceView>& references() const { return references_; }
  const IcpConfig& config() const { return config_; }
  double crop_radius() const { return crop_radius_; }  ///< [m]
  /// The references Refine fits from this coarse pose, ascending (all of them when
  /// view_neighbourhood < 0, or when none is near the sensor's region).
  std::vector<int> CandidateReferences(const Pose2& T_sensor_rack_init) const;

 private:
  // Free buffers for Refine, one set per concurrent caller. Copies and moves start empty:
  // buffers are never shared between objects.
  class ScratchPool {
   public:
    ScratchPool();
    ScratchPool(const ScratchPool&);
    ScratchPool& operator=(const ScratchPool&);
    ~ScratchPool();
    std::unique_ptr<IcpScratch> Take();
    void Give(std::unique_ptr<IcpScratch> scratch);
    // At least `callers` free sets, each grown for `points` points.
    void Reserve(std::size_t points, int callers);

   private:
    std::mutex mutex_;
    std::vector<std::unique_ptr<IcpScratch>> free_;
  };
  class Lease;

  IcpResult Fit(int reference, const Points2& points_init, const Pose2& T_sensor_rack_init,
                IcpScratch& scratch) const;
  class Correspondences;  // one fit's correspondence search (icp.cc)
  Pose2 PointToPlane(const ReferenceView& view, const Correspondences& match,
                     const Pose2& T_point_to_point, double gate, const Points2* normals,
                     const Point2& sensor_init, IcpScratch& scratch, int* iterations) const;
  void Crop(const Points2& points_sensor, const Pose2& T_sensor_rack_init, Points2* out) const;
  bool IsCandidate(int reference, int sensor_region) const;
  int Region(double x, double y) const;  // 3 x (x column) + (y row), each 0, 1 or 2

  std::vector<ReferenceView> references_;
  std::vector<NearestGrid2> grids_;  // one per reference (empty with kdtree_search)
  std::vector<KdTree2> trees_;       // one per reference with kdtree_search
  std::vector<int> regions_;         // each reference's viewpoint region
  double box_x0_ = 0.0, box_x1_ = 0.0, box_y0_ = 0.0, box_y1_ = 0.0;  // [m] legs, rack frame
  IcpConfig config_;
  double crop_radius_ = 0.0;
  mutable ScratchPool pool_;
};

}  // namespace rackdet
