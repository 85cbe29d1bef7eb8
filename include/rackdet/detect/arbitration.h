// One detection per rack (ours, after the paper's pipeline): of the hypotheses that passed
// every check, detections of one rack collapse to the best, phantoms pieced together from
// their neighbours' legs give way to the racks that own the legs, and the yaw of a
// symmetric rack is reported in one canonical range.
#pragma once

#include <memory>
#include <optional>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/detector_config.h"
#include "rackdet/detect/hypothesis.h"

namespace rackdet {

/// The detections among `hypotheses` (those with ok set, their `refined`, `evidence` and
/// `legs` filled), best first; every ok hypothesis not reported gets the verdict
/// kExplainedAway or kDuplicate in its outcome. In order:
///  1. Two legs cannot stand in one place. Detections with a leg in the same spot (not
///     merely touching: centres closer than config.coincident_leg of their summed half
///     sizes) exclude each other: one of them is a phantom pieced together from its
///     neighbours' legs. Of each group of such detections the consistent subset that
///     explains the most legs standing free is kept (ties: fewer legs flush with a wall,
///     then the smaller sum of fit errors, each relative to its range's limit, then the
///     lower ROI indices). Detections of one rack (closer than config.duplicate_radius) are
///     one hypothesis here, represented by the first in ROI order.
///  2. Two racks cannot share a leg (legs closer than their half sizes plus
///     config.leg_clearance): the detections with the fewest such conflicts (counted per
///     rack) go first, then those with fewer legs flush with a wall, more standing free,
///     the higher cascade score, the lower fit error, the lower ROI index.
///  3. In that order a detection within duplicate_radius of a kept one is a duplicate, and
///     one sharing a leg with a kept one that is better explained (fewer conflicts or fewer
///     flush legs) is explained away; two equally good ones stay (two racks standing side
///     by side with touching legs).
/// Reported yaws are CanonicalYaw(yaw, period of the rack type, prior_yaw).
std::vector<Detection> Arbitrate(std::vector<Hypothesis>& hypotheses, const DetectorConfig& config,
                                 const std::vector<double>& yaw_period_by_rack,
                                 const std::optional<double>& prior_yaw = std::nullopt);

namespace internal {
struct ArbitrationBuffers;
}  // namespace internal

/// Arbitrate's reusable working memory: one per thread calling it.
class ArbitrationScratch {
 public:
  ArbitrationScratch();
  ~ArbitrationScratch();
  ArbitrationScratch(ArbitrationScratch&&) noexcept;
  ArbitrationScratch& operator=(ArbitrationScratch&&) noexcept;
  /// Grows the buffers for `hypotheses` at once (Arbitrate grows them as it needs).
  void Reserve(std::size_t hypotheses);
  internal::ArbitrationBuffers& buffers();

 private:
  std::unique_ptr<internal::ArbitrationBuffers> impl_;
};

/// The same on hypotheses[0, count), the detections into *detections (its elements are
/// assigned, so that their strings keep their buffers), in `scratch`: once the buffers have
/// grown, nothing is allocated.
void Arbitrate(Hypothesis* hypotheses, int count, const DetectorConfig& config,
               const std::vector<double>& yaw_period_by_rack,
               const std::optional<double>& prior_yaw, std::vector<Detection>* detections,
               ArbitrationScratch* scratch);

/// Yaw of a rack with n-fold symmetry expressed in (-period/2, period/2], or, given a prior,
/// the equivalent yaw closest to it.
double CanonicalYaw(double yaw, double period, const std::optional<double>& prior = std::nullopt);

}  // namespace rackdet
