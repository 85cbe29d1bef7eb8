// Docking-grade tracking: a rack's pose held scan after scan, from the staging pose to the
// lift pose, under the rack too, where a 270-degree sensor at the base's front sees only the
// two front legs.
//
// Per scan, for each track:
//   1. predict T_sensor_rack from wheel odometry (interpolated to the scan's stamp), or with a
//      constant-position model when odometry is missing or stale;
//   2. measure around the prediction: the range fit (range_fit.h) started at the prediction;
//      else the rack model fitted to the legs near their predicted places (two legs fix the
//      pose of a known rack; the prediction says which legs they are), refined by the range
//      fit; else the detector in a window around the prediction (a SearchHint);
//   3. gate: a measurement further from the prediction than its uncertainty allows is a jump
//      and is not used;
//   4. update an extended Kalman filter on SE(2) with the fit's covariance.
// Without a measurement a track coasts on odometry for a configurable time and distance,
// then is lost, and the full detector searches the whole scan again.
//
// Pure computation: no I/O, no clocks (time is the scans' and the odometry's stamps). Not
// thread-safe: one Tracker per scan stream; it calls the Detector (which is) with the pool
// it is given. Deterministic: the same scans and odometry give the same tracks.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "rackdet/core/types.h"
#include "rackdet/detect/detector.h"
#include "rackdet/detect/leg_fit.h"

namespace rackdet {

class ThreadPool;

/// The `[tracking]` table of the configuration; defaults in the struct.
struct TrackingConfig {
  /// Start tracks for the racks the full detector finds; false: only from set_target.
  bool auto_start = true;
  /// A detection starts a track at once; until it has been measured this many times (the
  /// detection included) it does not coast: one scan without a measurement and it is lost.
  /// A phantom of one scan so stays a phantom of one scan.
  int confirm = 2;
  /// [s] while tracks exist, the full detector still runs this often to find new racks
  /// (not while the rack of a set_target with a prior is tracked); <= 0: never while a
  /// track is held.
  double reacquire_interval = 1.0;
  int max_tracks = 8;

  /// [m], [rad] the fast path's search window around the prediction (SearchHint).
  double search_radius = 0.20;
  double search_yaw = 0.15;
  /// Mahalanobis gate of a measurement against the prediction (3 degrees of freedom;
  /// 16.27: p = 0.999), and absolute bounds beyond which a measurement is a jump whatever
  /// the covariance says.
  double gate_chi2 = 16.27;
  double gate_xy = 0.15;   ///< [m]
  double gate_yaw = 0.15;  ///< [rad]

  /// Coasting (no measurement) ends in `lost` after this long or this much robot travel.
  double coast_time = 2.0;      ///< [s]
  double coast_distance = 1.0;  ///< [m]

  /// [s] odometry whose newest sample is older than this at a scan's stamp is stale: the
  /// constant-position model predicts instead.
  double odom_max_age = 0.25;
  /// Odometry implying a faster motion between two samples is a jump: counted, ignored.
  double odom_max_speed = 3.0;     ///< [m/s]
  double odom_max_yaw_rate = 6.0;  ///< [rad/s]
  /// Odometry's noise, per metre travelled: translation (fraction) and heading [rad/m]. The
  /// filter takes it as white; a wheel base's errors are biases (a wrong wheel radius, a yaw
  /// drift), so these are wider than the biases themselves (a few percent, a few tenths of a
  /// degree per second): measured on data/scans/docking, 0.03 / 0.02 left the filter lagging
  /// behind its measurements while driving (x at 1.31x the oracle floor on one run), 0.15 /
  /// 0.08 follows them (0.94x), held out alike (seed offset 100: 0.84x).
  double odom_sigma_rel = 0.15;
  double odom_sigma_yaw_per_m = 0.08;
  /// Random walk of the constant-position model (no odometry): [m/sqrt(s)], [rad/sqrt(s)].
  double process_sigma_xy = 0.10;
  double process_sigma_yaw = 0.10;
  /// [m] the measurement's range noise floor for its covariance (the fit's RMS when larger).
  double measurement_sigma = 0.01;
};

enum class TrackState {
  kTracking,  ///< measured in this scan
  kCoasting,  ///< not measured: predicted from odometry
  kLost,      ///< coasted too long: reported once, then dropped
};
/// "tracking", "coasting", "lost".
const char* TrackStateName(TrackState state);

/// One tracked rack at the current scan.
struct Track {
  int id = 0;                ///< 1, 2, ... in order of creation
  std::string rack;          ///< rack type name
  Pose2 T_sensor_rack;       ///< filtered, at the scan's stamp
  /// Covariance of (x, y, yaw) of T_sensor_rack [m^2, m rad, rad^2].
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  TrackState state = TrackState::kTracking;
  int legs = 0;              ///< legs the last measurement used (0: coasting)
  double age_s = 0.0;        ///< [s] since the last measurement
};

/// What the tracker counted (monotonic).
struct TrackerStats {
  std::uint64_t scans = 0;
  std::uint64_t full_searches = 0;    ///< scans the full detector searched
  std::uint64_t window_searches = 0;  ///< fast-path searches around a prediction
  std::uint64_t detections_used = 0;  ///< measurements from the detector (3+ legs)
  std::uint64_t leg_fits_used = 0;    ///< measurements from the legs' fit (2+ legs)
  /// of leg_fits_used, the range fit started at the prediction (no leg fit needed)
  std::uint64_t range_fits_at_prediction = 0;
  std::uint64_t gated = 0;            ///< measurements rejected by the gate (jumps)
  std::uint64_t coasted = 0;          ///< track-scans without a measurement
  std::uint64_t started = 0, lost = 0;
  std::uint64_t odom_used = 0;
  std::uint64_t odom_invalid = 0;    ///< NaN or inf
  std::uint64_t odom_backwards = 0;  ///< a stamp before the previous sample's
  std::uint64_t odom_jumps = 0;      ///< faster than odom_max_speed / odom_max_yaw_rate
  std::uint64_t odom_stale = 0;      ///< track-scans predicted without odometry
};

class Tracker {
 public:
  /// `detector` must outlive the tracker. T_base_sensor: the sensor's mounting, which turns
  /// the base's odometry into the sensor's motion.
  Tracker(const Detector& detector, const TrackingConfig& config,
          const Pose2& T_base_sensor = Pose2());
  ~Tracker();
  Tracker(Tracker&&) noexcept;
  Tracker& operator=(Tracker&&) noexcept;

  /// One odometry sample, at any rate, in stamp order. Returns false (and counts it) for a
  /// sample with NaN or inf, a stamp before the previous one, or a motion beyond physical
  /// speed: it is ignored and never reaches a track.
  bool AddOdometry(const OdomSample& odom);

  /// The rack to dock to (the daemon's set_target): from now only `target.rack` (empty:
  /// any) is searched; with a prior pose (sensor frame, at the next scan) a track of it
  /// starts at once and the other tracks are dropped.
  void SetTarget(const SearchHint& target);
  /// Drops every track and the target; the counters stay.
  void Reset();

  /// One scan: predict, search, gate, update; starts, coasts and loses tracks. The
  /// detections of this scan's searches (the full detector's, or the windows') go to
  /// *detections, which is overwritten.
  void Process(const Scan& scan, ThreadPool& pool, DetectionResult* detections);

  /// The tracks after the last Process, `lost` ones included for that one scan.
  const std::vector<Track>& tracks() const { return tracks_; }
  const TrackerStats& stats() const { return stats_; }
  const TrackingConfig& config() const { return config_; }
  const Pose2& T_base_sensor() const { return T_base_sensor_; }

 private:
  struct Impl;  // filters, odometry buffer, tentative tracks, scratch (tracker.cc)
  void Predict(std::size_t i, double stamp, const std::optional<Pose2>& odom_now);
  bool Measure(std::size_t i, const Scan& scan, ThreadPool& pool,
               std::vector<Detection>* window_detections);
  void StartTrack(int rack_index, const Pose2& T_sensor_rack, const Eigen::Matrix3d& covariance,
                  int legs, double stamp, const std::optional<Pose2>& odom_now);
  void StartFrom(const std::vector<Detection>& detections, double stamp,
                 const std::optional<Pose2>& odom_now);
  const Detector* detector_;
  TrackingConfig config_;
  Pose2 T_base_sensor_;
  std::vector<Track> tracks_;
  TrackerStats stats_;
  std::unique_ptr<Impl> impl_;
};

/// Fits the rack model to the legs near their places at `T_sensor_rack_prior` and returns
/// the pose with its covariance (sigma^2 (J^T J)^-1, sigma the fit's RMS floored at
/// `sigma_floor`) when at least `min_legs` legs have points and the fit moved less than
/// `max_shift` / `max_rotation` from the prior. Two legs suffice: the prior says which legs
/// they are. `points` must be ScanToBeamPoints(scan).
struct LegPoseFit {
  Pose2 T_sensor_rack;
  Eigen::Matrix3d covariance = Eigen::Matrix3d::Zero();
  int legs = 0;     ///< legs with points
  int points = 0;
  double rms = 0.0;  ///< [m]
};
/// FitRackToLegs' working memory, reused from scan to scan (no allocation once grown).
struct LegPoseFitScratch {
  Points2 near;  ///< the scan points within reach of the prior's rack
  LegFitScratch leg_fit;
};
std::optional<LegPoseFit> FitRackToLegs(const RackModel& rack, const Points2& points_sensor,
                                        const Pose2& T_sensor_rack_prior, int min_legs,
                                        double max_shift, double max_rotation,
                                        double sigma_floor, LegPoseFitScratch* scratch = nullptr);

/// The covariance part of FitRackToLegs alone, at a pose found otherwise (a detection's): the
/// points within the leg fit's 3 cm of a leg surface, at least `min_legs` legs with points.
std::optional<LegPoseFit> LegPoseCovariance(const RackModel& rack, const Points2& points_sensor,
                                            const Pose2& T_sensor_rack, int min_legs,
                                            double sigma_floor);

}  // namespace rackdet
