// The rack's pose from the ranges its beams measured: the detector's last stage, after the
// leg fit (leg_fit.h).
//
// Each beam whose ray meets a leg of the rack model at the pose predicts its range h_i(pose)
// (beam_model.h); it measured r_i = h_i(true pose) + n_i, n_i ~ N(0, sigma(h_i)^2) with the
// sensor's noise model. The fit is the maximum-likelihood pose over those beams: Gauss-Newton
// on (r_i - h_i(pose)) / sigma_i, every beam cast again at each new pose (so which leg and
// face a beam meets follows the pose), with
//   - robust weights: Huber's within `gate` sigmas (a mixed pixel at a leg's silhouette, a
//     stray return near the leg), nothing beyond (a return in front of the leg is occlusion,
//     one behind it a beam that missed the leg at the true pose);
//   - no beams whose range is not a smooth function of the pose at the noise's scale: those
//     near a square leg's corner (`edge_margin`) or at a grazing angle (`max_incidence`);
//   - beams that passed a round leg: a return from beyond a leg that the ray would cross at
//     the pose says the ray missed it. The leg's circle must clear that ray: a penalty on how
//     far it reaches into it, in units of half the beam's footprint (one angle increment at
//     that range), which is how well the return's direction is known. This is what holds a
//     round leg along its tangent, where its own few ranges do not. A beam with no echo says
//     the same (nothing was in its way within range), unless it is a dropout on the leg: one
//     crossing the leg deeper than `gate` of those units costs the gate's edge and holds
//     nothing. (Measured: where nothing stands behind a rack, its legs were held across the
//     rays by nothing but their own ranges; with these beams, on data/scans, 2-3 m x
//     3.38 -> 3.07 mm and under the rack 1.13 / 1.69 -> 1.06 / 1.62 mm);
//   - beams whose footprint straddles a leg's silhouette are kept (their return may be a
//     mixed pixel of the leg and what lies behind it, which the gate and Huber weights
//     handle): measured on data/scans, leaving them out kept 2 of a 5 cm leg's 4 beams at
//     2 m and raised x at 1-3 m from 1.30x to 1.73x the bound.
// Why ranges, not points: a point's distance to a round leg's circle is not its range error.
// Noise along the beam moves a point off the circle across it as well as along the beam, and
// a least-squares fit of points to a 4 cm circle settles the leg a few millimetres towards the
// sensor at 10 mm noise; the ranges themselves are unbiased.
//
// The fit starts from the leg fit's pose (a few millimetres off at most) and covers every
// beam that crosses a leg. Its covariance is the inverse Fisher information
// J = sum_i grad h_i grad h_i^T / sigma_i^2 at the solution (eval's Cramér-Rao bound, on the
// fitted beams), inflated by the residuals' chi^2 per degree of freedom when that exceeds 1
// (a sensor noisier than its model). Pure; allocation-free once the scratch has grown.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/beam_model.h"

namespace rackdet {

struct RangeFitConfig {
  bool enabled = true;
  RangeNoise noise;  ///< the sensor's (the defaults: the simulator's, about a TiM571's)
  /// [rad] beams meeting the surface more obliquely than this are not fitted: at a round
  /// leg's very silhouette the range is not smooth in the pose. Measured on data/scans and
  /// on seed offset 300 (README, "Pose accuracy"): 85 deg rather than 75 lowers the bands'
  /// RMSE by up to 5 % (one component rose, by 0.01 mm) and rack-b's bias along the line of
  /// sight by 0.04-0.05 mm (60 deg: worse in both); the beams between carry information the
  /// fit had left unused.
  double max_incidence = DegToRad(85.0);
  double edge_margin = 0.002;  ///< [m] a hit this close to a square leg's corner: not fitted
  double gate = 4.0;           ///< [sigmas] a range further than this from the prediction: not the leg's
  /// [m] a beam passing a round leg this close (at the current pose) and returning from
  /// beyond it holds the leg clear of its ray.
  double pass_margin = 0.005;
  double huber = 2.0;          ///< [sigmas] Huber threshold within the gate (0: plain least squares)
  int max_rounds = 3;      ///< beams tied to the surfaces they meet at the new pose, at most
  int max_iterations = 30;  ///< Levenberg-Marquardt steps per round
  double step_tolerance = 1e-6;  ///< [m or rad] converged when the step is below
  /// [-] ... or when a step lowers the cost (half the sum of the squared normalized
  /// residuals, a negative log-likelihood) by less than this: a gain of 1e-4 moves the pose
  /// about a hundredth of its standard deviation.
  double cost_tolerance = 1e-4;
  int min_beams = 6;             ///< fewer beams on the legs: the leg fit's pose stands
  int min_legs = 2;              ///< legs with a fitted beam, at least
  /// [m], [rad] a fit moving further than this from its start is not a polish: the start
  /// stands. The leg fit's own limits (leg_fit.h): its pose is within millimetres of the
  /// truth mostly, but on round legs from under the rack up to about 2 cm off, which the
  /// ranges correct (measured on seed offset 300: 2 cm and 0.03 rad refused two such fits
  /// that would have moved 21 mm, and the cell's x stood at 1.66x the bound for them).
  double max_shift = 0.04;
  double max_rotation = 0.05;
  /// Correct the estimate for its second-order bias (range_fit.cc, SecondOrderBias).
  bool bias_correction = true;
};

struct RangeFitResult {
  enum class Status { kApplied, kDisabled, kTooFewBeams, kSingular, kMovedTooFar };
  Status status = Status::kDisabled;
  Pose2 T_sensor_rack;   ///< the fitted pose, or the start when !applied
  bool applied = false;  ///< status kApplied; else the start stands
  int beams = 0;         ///< beams fitted at the solution
  int legs = 0;          ///< legs with at least one of them
  /// [m^2, m rad, rad^2] of (x, y, yaw) when applied, else zero (see the file comment).
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
};

/// FitRanges' working memory, one per thread calling it. Once Reserve'd for the scan's beams
/// and the racks' legs and panels, a fit allocates nothing (unless more ties than beams).
struct RangeFitScratch {
  PlacedRackModel placed;
  std::vector<int> beams;       ///< candidate beams (near a leg at the start)
  Points2 dirs;                 ///< their unit directions, sensor frame
  enum Echo : std::uint8_t { kEcho, kNoEcho, kInvalid };
  std::vector<Echo> echo;       ///< what each returned: a range, no echo, or an invalid one
  struct Tie {
    std::int32_t beam = 0;  ///< index into `beams`
    std::int16_t leg = 0;
    std::int16_t face = -1;  ///< RayOnRack::face; kPassed: the beam passed the leg
    bool passed() const { return face == kPassed || face == kPassedNoEcho; }
  };
  static constexpr std::int16_t kPassed = -2;        ///< ... and returned from beyond it
  static constexpr std::int16_t kPassedNoEcho = -3;  ///< ... and returned no echo
  std::vector<Tie> ties, previous;  ///< this round's beams on legs, and the last round's
  std::vector<double> excess;       ///< per tie, the bias correction's range excess [m]
  std::vector<double> leg_excess;   ///< per leg, their sum [m]
  std::vector<int> leg_beams;       ///< per leg, how many
  void Reserve(std::size_t beams_per_scan, std::size_t legs, std::size_t panels);
};

/// The maximum-likelihood pose of `rack` from `scan`'s ranges, started at T_sensor_rack_start.
RangeFitResult FitRanges(const RackModel& rack, const Scan& scan, const Pose2& T_sensor_rack_start,
                         const RangeFitConfig& config, RangeFitScratch* scratch);
RangeFitResult FitRanges(const RackModel& rack, const Scan& scan, const Pose2& T_sensor_rack_start,
                         const RangeFitConfig& config = {});

}  // namespace rackdet
