// ROI merge (Fig. 1, after the sync point): the 1st classifier's candidates that describe
// the same rack become one region of interest carrying the best candidate's pose, and the
// candidates around it that the 2nd classifier tries when that pose is rejected.
#pragma once

#include <vector>

#include "rackdet/core/types.h"

namespace rackdet {

struct RoiMergeConfig {
  double radius = 0.30;                  ///< [m] origins closer than this are the same rack
  double yaw_tolerance = DegToRad(12.0);  ///< [rad] headings closer than this (mod period)
  int max_rois = 16;                     ///< ROIs returned, best first
};

/// Greedy non-maximum suppression in (x, y, heading): candidates are taken best first
/// (Candidate::operator<, then the lowest rack_index), and one is kept unless a kept ROI
/// of the same rack type lies within `radius` and within `yaw_tolerance` (heading distance
/// modulo `yaw_period`, e.g. pi for a half-turn-symmetric rack). Candidates of different
/// rack types never merge: each stays a hypothesis for the 2nd classifier. Deterministic:
/// the result does not depend on the input order of candidates that differ in any field
/// the order uses.
std::vector<Candidate> MergeCandidates(const std::vector<Candidate>& candidates,
                                       const RoiMergeConfig& config, double yaw_period);

/// The same with a yaw period per rack type, indexed by Candidate::rack_index (racks of
/// different symmetry in one list).
std::vector<Candidate> MergeCandidates(const std::vector<Candidate>& candidates,
                                       const RoiMergeConfig& config,
                                       const std::vector<double>& yaw_period_by_rack);

/// A region of interest: one rack hypothesis of the 1st classifier, as MergeCandidates
/// keeps it, with the candidates around it.
struct Roi {
  Candidate best;  ///< the ROI's pose: MergeCandidates' element
  /// Every candidate of best's rack type whose origin lies within `radius` of best's and
  /// whose heading lies within `yaw_tolerance` of best's (modulo the period), best first;
  /// best is one of them. These are the candidates the ROI stands for when the 2nd
  /// classifier tries it: a candidate near two ROIs is a member of both (so a better
  /// candidate merged into another ROI may come before best), and candidates beyond
  /// max_rois count too. Not the merge's partition: the ROI's neighbourhood.
  std::vector<Candidate> members;
};

/// MergeCandidates (with a yaw period per rack type) returning each ROI with its members.
std::vector<Roi> MergeRois(const std::vector<Candidate>& candidates, const RoiMergeConfig& config,
                           const std::vector<double>& yaw_period_by_rack);

/// Reusable buffers of MergeRois (one per calling thread).
struct RoiMergeScratch {
  std::vector<Candidate> sorted;  ///< the candidates best first
  std::vector<std::size_t> kept;  ///< the ROIs, as indices into sorted
  std::vector<std::size_t> beyond;  ///< the ROIs max_rois left out, likewise
  int left_out = 0;                 ///< their count, after a call
};

/// The same ROIs in (*rois)[0, n), n returned. Elements past n are spare: they keep their
/// buffers for later calls, so once *rois and *scratch have grown nothing is allocated.
int MergeRois(const std::vector<Candidate>& candidates, const RoiMergeConfig& config,
              const std::vector<double>& yaw_period_by_rack, std::vector<Roi>* rois,
              RoiMergeScratch* scratch);

}  // namespace rackdet
