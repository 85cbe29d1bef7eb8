// A rack hypothesis against the whole scan, from the sensor's physics: the log-likelihood
// ratio of the beams under "this rack stands here" against "no rack here".
//
// Every beam whose ray meets a leg of the rack model at the pose (beam_model.h) predicts a
// return at the leg's range h. What it measured, r, tells the two hypotheses apart:
//   - r well short of h (more than `gate` sigmas): something nearer hides the leg. Under both
//     hypotheses alike: no evidence (an occluder is as likely in front of a rack as of
//     nothing).
//   - r within the gate of h: a hit. Under "rack" its density is the sensor's Gaussian about
//     h; under "no rack" the beam goes on to some background, taken uniform over (h, range
//     max]: log N(r; h, sigma) + log(range_max - h), a few units per beam at 10 mm.
//   - r well beyond h, or no echo, on a beam that crosses the leg's outline by less than half
//     its footprint (plus `edge` for the pose's error): it may have missed the leg. No
//     evidence.
//   - r well beyond h: the beam went through where the leg should stand. Under "rack" only an
//     outlier explains it (probability `outlier`), under "no rack" it is what happens:
//     log(outlier / (1 - no_echo)).
//   - no echo: a dropout under "rack" (`dropout`), an open background under "no rack"
//     (`no_echo`): log(dropout / no_echo).
// And the legs stand free: the rack has nothing within `free_margin` of a leg at scan
// height. A beam passing beside a leg (its line within free_margin of the outline, and clear
// of it by more than half its footprint plus `edge` and `touch_clearance`: nearer, it may
// have grazed the leg, or the pose be off by that much) that
// returns at the leg's depth hit something touching the leg (a wall it is flush with, the
// wider object it is part of): likely without a rack there, unlikely with one:
// log(adjacent) per leg so touched (whether a leg stands free is one fact, however many
// beams show it; per beam, two racks parked 1 cm apart would refute each other). The hits
// on a touched leg count for nothing: the surface they found is there under both
// hypotheses, the touching object's or part of it, so they cannot tell a rack's 4 cm leg
// from a table's 6 cm one or a pallet's block. A rack with legs touching other things (a
// wall, the next rack) is then carried by its free legs.
// The sum is the hypothesis' evidence; a detection needs `min_llr`. The number of beams a
// leg should get at its range, its occlusion and the sensor's noise all come from the model,
// not from fixed counts.
//
// Pure computation; allocation-free once the scratch has grown.
#pragma once

#include <cmath>
#include <limits>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/beam_model.h"

namespace rackdet {

struct BeamVerifierConfig {
  bool enabled = true;  ///< compute the evidence (reported as Detection::beam_llr)
  /// Refute hypotheses with less evidence than min_llr (after the range fit, before the leg
  /// checks of leg_checks.h, which still run). Off: the evidence is only reported. Measured
  /// (README, "No phantom racks"): data/scans 7 -> 6 false detections in 3500 scans, recall
  /// 99.54 % -> 99.53 %; look-alike-tim571 15 -> 12 false in 300 scans; held out and on the
  /// real recordings no change.
  bool reject = true;
  double min_llr = 0.0;  ///< with `reject`: 0, the rack is the likelier (even priors)
  double gate = 4.0;          ///< [sigmas] a hit's window about the predicted range
  double outlier = 0.01;      ///< [-] P(a return beyond a leg that stands there)
  double dropout = 0.01;      ///< [-] P(no echo from a leg that stands there)
  double no_echo = 0.1;       ///< [-] P(no echo past the leg's range with no rack there)
  /// [m] a beam crossing a leg's outline by less than half its footprint plus this (the
  /// pose's error) may have missed the leg: a return beyond it there is no evidence.
  double edge = 0.003;
  double free_margin = 0.04;  ///< [m] around a leg nothing of the rack stands at scan height
  /// [m] a beam touching a leg clears its outline by more than half its footprint, `edge`
  /// and this: a pose off by a centimetre or two (few beams, the ICP's view on the wrong
  /// side) shows the true leg's own beams beside the modelled one. Measured on data/scans:
  /// 0 refuted one such rack-b in aisle-tim571 (18 mm off, its cell 99.12 -> 98.90 %).
  double touch_clearance = 0.005;
  double adjacent = 0.05;     ///< [-] P(something touching a free-standing leg), per leg
};

struct BeamEvidence {
  double llr = 0.0;      ///< the sum (see the file comment)
  int hits = 0;          ///< beams on a leg within the gate
  int occluded = 0;      ///< beams short of a leg
  int through = 0;       ///< beams through a leg (a return beyond it)
  int no_echo = 0;       ///< beams through a leg without an echo
  int edge = 0;          ///< beams at a leg's silhouette returning beyond it (no evidence)
  int adjacent = 0;      ///< beams beside a leg returning at its depth (the llr counts legs)
  int touched = 0;       ///< legs with such a beam (their hits count for nothing)
};

/// The evidence of `rack` at T_sensor_rack in `scan` under the sensor's `noise`. `placed`,
/// `beams` and `dirs` are working memory (their buffers are reused).
BeamEvidence ScoreBeams(const RackModel& rack, const Scan& scan, const Pose2& T_sensor_rack,
                        const RangeNoise& noise, const BeamVerifierConfig& config,
                        PlacedRackModel* placed, std::vector<int>* beams, Points2* dirs);

}  // namespace rackdet
