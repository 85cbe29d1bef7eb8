// The leg evidence checks, the last check of a detection (ours): do the beams agree that
// its legs stand where the refined pose puts them? Negative evidence (a beam passing
// through a leg, a leg flush with a wall, an object wider than a leg, returns inside a
// rack that must be empty) refutes what the cascade and ICP accepted.
#pragma once

#include <memory>

#include "rackdet/core/types.h"

namespace rackdet {

/// The last check of a detection: do the beams agree that its legs are there?
struct LegCheckConfig {
  double core_fraction = 0.7;     ///< [-] of a leg's half width whose beams are examined
  double support_distance = 0.06; ///< [m] a return this close to the leg's near face supports it
  double through_margin = 0.10;   ///< [m] a return this far beyond the leg went through it
  int min_present = 2;            ///< legs with support a detection needs
  /// Legs in view (in the field of view and range, not hidden by another leg of the rack)
  /// that neither stand free where the rack puts them nor are hidden by something closer
  /// (flush with a surface, on an object wider than a leg, or with no return at all) that a
  /// detection may have. A rack seen whole shows every leg: 0 took the last false
  /// detections off the real recordings (a table whose fourth leg is a wall) and cost no
  /// recall on data/scans.
  int max_unexplained = 0;
  /// [m] clearance from the legs' faces and the panels within which a return does not count
  /// as inside the footprint (mixed pixels, noise).
  double interior_margin = 0.05;
  /// A rack the robot docks under is empty at the LiDAR's height: more returns than this
  /// inside its footprint (clear of legs and panels) refute it. < 0: not checked.
  /// data/scans' true detections show at most 3 (mixed pixels and stray returns).
  int max_interior = 4;
  /// [m] a leg is a post standing free: beyond its edges, on at least one side, the beams
  /// return farther than its near face by this much (or not at all). A "leg" whose
  /// surroundings continue at its depth on both sides is a wall or a panel, not a leg.
  double silhouette_margin = 0.03;
  double silhouette_span = 0.12;  ///< [m] examined on each side of a leg, beyond its edge
  /// [m] a leg's returns may span its widest silhouette plus two beam spacings plus this;
  /// a wider object there is not the leg (a table's panel, a box). < 0: not checked.
  double max_width_excess = 0.03;
  double width_step = 0.03;  ///< [m] range change between neighbouring beams that ends an object
};

/// Per leg of a rack at T_sensor_rack: supported by a return and standing free (present),
/// supported but flush with a surface around it (flush), passed through by beams that
/// return from beyond it or not at all (absent), or neither (hidden by another leg or
/// something closer, outside the field of view or range: unknown).
struct LegEvidence {
  int present = 0, absent = 0, unknown = 0;
  int occluded = 0;  ///< of the unknown: hidden by something closer than the leg
  int in_view = 0;   ///< legs in the field of view and range, not hidden by another leg
  int interior = 0;  ///< valid returns inside the footprint, clear of legs and panels
  int flush = 0;     ///< legs with support but no silhouette: part of a larger surface
  int wide = 0;      ///< legs with support on an object wider than the leg
};

/// The evidence of `scan`'s beams on the legs of `rack` at T_sensor_rack. `points` must be
/// ScanToBeamPoints(scan): the checks read ranges from the scan and points from it. Pure
/// function of its arguments; safe from any number of threads.
LegEvidence CheckLegs(const Scan& scan, const ScanPoints& points, const RackModel& rack,
                      const Pose2& T_sensor_rack, const LegCheckConfig& config = {});

namespace internal {
struct LegCheckBuffers;
}  // namespace internal

/// CheckLegs' reusable working memory: one per thread calling it. Once its buffers have
/// grown, CheckLegs with it allocates nothing.
class LegCheckScratch {
 public:
  LegCheckScratch();
  ~LegCheckScratch();
  LegCheckScratch(LegCheckScratch&&) noexcept;
  LegCheckScratch& operator=(LegCheckScratch&&) noexcept;
  /// Grows the buffers for a rack of `legs` legs at once (CheckLegs grows them as it needs).
  void Reserve(std::size_t legs);
  internal::LegCheckBuffers& buffers();

 private:
  std::unique_ptr<internal::LegCheckBuffers> impl_;
};

/// CheckLegs in `scratch`'s buffers: the same evidence.
LegEvidence CheckLegs(const Scan& scan, const ScanPoints& points, const RackModel& rack,
                      const Pose2& T_sensor_rack, const LegCheckConfig& config,
                      LegCheckScratch* scratch);
/// The same, turning the scan into points first (for callers that check one pose).
LegEvidence CheckLegs(const Scan& scan, const RackModel& rack, const Pose2& T_sensor_rack,
                      const LegCheckConfig& config = {});

/// Valid returns (`points_sensor`, the scan's valid beams) inside the footprint of a rack at
/// T_sensor_rack: the box of its legs' centres, shrunk by the largest leg's half size and
/// `margin` [m], less returns within `margin` of a panel.
int CountInteriorReturns(const Points2& points_sensor, const RackModel& rack, const Pose2& T_sensor_rack,
                         double margin);
/// The same on the scan's valid beams.
int CountInteriorReturns(const Scan& scan, const RackModel& rack, const Pose2& T_sensor_rack, double margin);

}  // namespace rackdet
