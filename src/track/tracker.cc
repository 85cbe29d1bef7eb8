// The tracker (tracker.h): odometry buffer, prediction, the window search and the legs' fit,
// the gate and the EKF update, and the tracks' life cycle.
#include "rackdet/track/tracker.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <limits>
#include <utility>

#include <Eigen/Dense>

#include "rackdet/core/thread_pool.h"
#include "rackdet/detect/leg_checks.h"
#include "rackdet/track/odometry_gate.h"

namespace rackdet {

const char* TrackStateName(TrackState state) {
  switch (state) {
    case TrackState::kTracking: return "tracking";
    case TrackState::kCoasting: return "coasting";
    case TrackState::kLost: return "lost";
  }
  return "lost";
}

namespace {

constexpr std::size_t kOdomBuffer = 512;  // samples kept: 10 s at 50 Hz

// The detector's last stage on the tracker's own measurement (range_fit.h): the pose of
// maximum likelihood of the ranges and its covariance, which then are the measurement's.
// Where the ranges do not measure the rack (too few beams, a singular information, a fit
// that would move far) the leg fit's pose stands with its own covariance.
void RefineByRanges(const RackModel& model, const Scan& scan, const RangeFitConfig& config,
                    RangeFitScratch* scratch, LegPoseFit* z) {
  if (!config.enabled) return;
  const RangeFitResult fit = FitRanges(model, scan, z->T_sensor_rack, config, scratch);
  if (!fit.applied) return;
  z->T_sensor_rack = fit.T_sensor_rack;
  z->covariance = fit.covariance;
}

// Variances of the model error a fit's own covariance does not see (the leg fit's residual
// bias, about 0.5 mm and 0.5 mrad): added to every measurement's.
const Eigen::Vector3d kModelError(5e-4 * 5e-4, 5e-4 * 5e-4, 5e-4 * 5e-4);

Pose2 Interpolate(const OdomSample& a, const OdomSample& b, double t) {
  const double dt = b.stamp - a.stamp;
  const double u = dt > 0.0 ? (t - a.stamp) / dt : 1.0;
  return {a.T_odom_base.x + u * (b.T_odom_base.x - a.T_odom_base.x),
          a.T_odom_base.y + u * (b.T_odom_base.y - a.T_odom_base.y),
          WrapAngle(a.T_odom_base.yaw + u * AngleDiff(b.T_odom_base.yaw, a.T_odom_base.yaw))};
}

// [x, y, yaw] difference a - b with the yaw taken modulo `period`.
Eigen::Vector3d Minus(const Pose2& a, const Pose2& b, double period) {
  return {a.x - b.x, a.y - b.y, AngleDiff(a.yaw, b.yaw, period)};
}

}  // namespace

// One track's filter, beside its public Track.
struct TrackFilter {
  int rack_index = 0;
  std::optional<Pose2> T_odom_base;  ///< odometry at the last step; nullopt: none then
  double last_stamp = 0.0;           ///< [s] of the last step
  double last_measured = 0.0;        ///< [s] stamp of the last measurement
  double travel = 0.0;               ///< [m] robot travel since the last measurement
  double first_gate = 0.0;           ///< [m] absolute gate until the first measurement (0: none)
  double first_yaw_gate = 0.0;
  int measurements = 1;              ///< the detection that started it counts
};

struct Tracker::Impl {
  std::deque<OdomSample> odom;
  OdometryGate gate;
  std::vector<TrackFilter> filters;  // parallel to tracks_
  SearchHint target;
  bool target_set = false;
  std::optional<Pose2> pending_prior;  // set_target's prior, for the next scan
  double last_full = -std::numeric_limits<double>::infinity();
  int next_id = 1;
  DetectionResult window;  // one window search's result (reused)
  ScanPoints beams;        // this scan's points and beams (reused)
  RangeFitScratch range_fit;
  LegPoseFitScratch leg_pose;
  LegCheckScratch leg_check;
  std::size_t reserved_beams = 0;  // the scratch's buffers are grown for scans this long

  // Odometry at stamp t: interpolated between the samples around it, held from the newest
  // for up to max_age after it; nullopt when there is none or it is stale.
  std::optional<Pose2> OdomAt(double t, double max_age) const {
    if (odom.empty()) return std::nullopt;
    if (t >= odom.back().stamp) {
      if (t - odom.back().stamp > max_age) return std::nullopt;
      return odom.back().T_odom_base;
    }
    if (t < odom.front().stamp) return std::nullopt;
    const auto after = std::upper_bound(odom.begin(), odom.end(), t,
                                        [](double s, const OdomSample& o) { return s < o.stamp; });
    return Interpolate(*(after - 1), *after, t);
  }
};

Tracker::Tracker(const Detector& detector, const TrackingConfig& config, const Pose2& T_base_sensor)
    : detector_(&detector), config_(config), T_base_sensor_(T_base_sensor),
      impl_(std::make_unique<Impl>()) {}
Tracker::~Tracker() = default;
Tracker::Tracker(Tracker&&) noexcept = default;
Tracker& Tracker::operator=(Tracker&&) noexcept = default;

bool Tracker::AddOdometry(const OdomSample& o) {
  Impl& m = *impl_;
  bool reanchored = false;
  switch (m.gate.Judge(o, config_, &reanchored)) {
    case OdometryGate::Verdict::kAccepted:
      break;
    case OdometryGate::Verdict::kInvalid:
      ++stats_.odom_invalid;
      return false;
    case OdometryGate::Verdict::kBackwards:
      ++stats_.odom_backwards;
      return false;
    case OdometryGate::Verdict::kJump:
      ++stats_.odom_jumps;
      if (reanchored) {
        // A run of jumps is an odometry reset, not noise: the buffer starts again from
        // here, and the tracks lose their odometry anchor and predict without it once.
        m.odom.clear();
        m.odom.push_back(o);
        for (TrackFilter& f : m.filters) f.T_odom_base.reset();
      }
      return false;
  }
  m.odom.push_back(o);
  if (m.odom.size() > kOdomBuffer) m.odom.pop_front();
  ++stats_.odom_used;
  return true;
}

void Tracker::SetTarget(const SearchHint& target) {
  Impl& m = *impl_;
  m.target = target;
  m.target_set = !target.rack.empty() || target.T_sensor_rack.has_value();
  m.pending_prior = target.T_sensor_rack;
  if (m.pending_prior) {
    tracks_.clear();
    m.filters.clear();
  } else if (!target.rack.empty()) {
    // Tracks of other rack types are no longer wanted.
    for (std::size_t i = tracks_.size(); i-- > 0;) {
      if (tracks_[i].rack != target.rack) {
        tracks_.erase(tracks_.begin() + static_cast<std::ptrdiff_t>(i));
        m.filters.erase(m.filters.begin() + static_cast<std::ptrdiff_t>(i));
      }
    }
  }
}

void Tracker::Reset() {
  tracks_.clear();
  impl_->filters.clear();
  impl_->target = {};
  impl_->target_set = false;
  impl_->pending_prior.reset();
  impl_->last_full = -std::numeric_limits<double>::infinity();
}

namespace {

int RackIndexOf(const Detector& detector, const std::string& name) {
  const auto& models = detector.models();
  for (std::size_t i = 0; i < models.size(); ++i) {
    if (models[i].name == name) return static_cast<int>(i);
  }
  return -1;
}

// The detection of rack type `rack` nearest to `T` (nullptr: none).
const Detection* Nearest(const std::vector<Detection>& detections, const std::string& rack,
                         const Pose2& T) {
  const Detection* best = nullptr;
  double best_d = std::numeric_limits<double>::infinity();
  for (const Detection& d : detections) {
    if (d.rack != rack) continue;
    const double dist = std::hypot(d.T_sensor_rack.x - T.x, d.T_sensor_rack.y - T.y);
    if (dist < best_d) best_d = dist, best = &d;
  }
  return best;
}

}  // namespace

void Tracker::Predict(std::size_t i, double stamp, const std::optional<Pose2>& odom_now) {
  Track& track = tracks_[i];
  TrackFilter& f = impl_->filters[i];
  const double dt = std::max(0.0, stamp - f.last_stamp);
  Eigen::Matrix3d& P = track.covariance;
  if (odom_now && f.T_odom_base) {
    // The base moved by delta (in its old frame); the sensor by A = M^-1 delta M; the rack,
    // fixed in the world, is at A^-1 T_sensor_rack in the new sensor frame.
    const Pose2 delta = f.T_odom_base->Inverse() * *odom_now;
    const Pose2 A = T_base_sensor_.Inverse() * delta * T_base_sensor_;
    const Pose2 x = A.Inverse() * track.T_sensor_rack;
    Eigen::Matrix3d F = Eigen::Matrix3d::Identity();
    const double c = std::cos(A.yaw), s = std::sin(A.yaw);
    F(0, 0) = c, F(0, 1) = s, F(1, 0) = -s, F(1, 1) = c;  // R(A)^T on the position
    // The sensor's motion is uncertain by a share of the travel; its error e (a small motion
    // in the new sensor frame) moves the rack by -e about the sensor: J = d(e^-1 x)/de.
    const double travel = std::hypot(delta.x, delta.y);
    const double st = config_.odom_sigma_rel * travel;
    const double sy = config_.odom_sigma_yaw_per_m * travel + config_.odom_sigma_rel * std::abs(delta.yaw);
    Eigen::Matrix3d J;
    J << -1, 0, x.y, 0, -1, -x.x, 0, 0, -1;
    const Eigen::Vector3d q(st * st, st * st, sy * sy);
    P = F * P * F.transpose() + J * q.asDiagonal() * J.transpose();
    track.T_sensor_rack = x;
    f.travel += travel;
  } else {
    // No odometry (or none at the last step): the rack stays where it was, less certainly.
    if (!odom_now) ++stats_.odom_stale;
    const double a = config_.process_sigma_xy * config_.process_sigma_xy * dt;
    const double b = config_.process_sigma_yaw * config_.process_sigma_yaw * dt;
    P += Eigen::Vector3d(a, a, b).asDiagonal();
  }
  f.T_odom_base = odom_now;
  f.last_stamp = stamp;
}

bool Tracker::Measure(std::size_t i, const Scan& scan, ThreadPool& pool,
                      std::vector<Detection>* window_detections) {
  Impl& m = *impl_;
  Track& track = tracks_[i];
  TrackFilter& f = m.filters[i];
  const RackModel& model = detector_->models()[static_cast<std::size_t>(f.rack_index)];
  const double period = model.YawPeriod();
  Eigen::Matrix3d& P = track.covariance;
  const Pose2 predicted = track.T_sensor_rack;

  const double gate_xy = std::max(config_.gate_xy, f.first_gate);
  const double gate_yaw = std::max(config_.gate_yaw, f.first_yaw_gate);
  // The fast paths, each checked against the beams: no beam may pass through a leg the pose
  // claims, and two legs must stand free (two legs are enough for a known rack).
  const DetectorConfig& dc = detector_->config();
  auto legs_agree = [&](const Pose2& pose) {
    const LegEvidence e = CheckLegs(scan, m.beams, model, pose, dc.legs, &m.leg_check);
    return e.present >= 2 && e.absent == 0;
  };
  std::optional<LegPoseFit> z;
  bool at_prediction = false;
  // First, for a track measured in the last scan, the range fit (the measurement either way)
  // started at the prediction itself, as an iterated EKF linearizes at it: one scan's
  // odometry from a measurement, the prediction is within millimetres of the rack. One
  // further off than the fit may move (max_shift) is refused, and the legs' fit below takes
  // over; so it does after coasting, and for a set_target prior's first measurement (that
  // prior is known only to within the target's radius).
  // The tracker's measurements leave out the range fit's second-order bias correction: what
  // it adds varies slowly with where the beams fall on the legs as the robot moves, so the
  // filter cannot average it, while the bias it removes (about 0.5 mm) is the smaller error.
  // Measured (`rackdet eval --track`): docking runs approach x / y 2.03 / 1.71 -> 2.01 / 1.70
  // mm and final 1.08 / 0.82 -> 1.06 / 0.81 without it, seed offset 100 approach x 2.00 ->
  // 1.82 mm (yaw 0.111 -> 0.117 deg); under the rack and standing still the same.
  RangeFitConfig rf = dc.range_fit;
  rf.bias_correction = false;
  if (dc.range_fit.enabled && track.state == TrackState::kTracking && f.first_gate == 0.0) {
    const RangeFitResult fit = FitRanges(model, scan, predicted, rf, &m.range_fit);
    if (fit.applied && fit.legs >= 2 && legs_agree(fit.T_sensor_rack)) {
      LegPoseFit direct;
      direct.T_sensor_rack = fit.T_sensor_rack;
      direct.covariance = fit.covariance;
      direct.legs = fit.legs;
      direct.points = fit.beams;
      z = direct;
      at_prediction = true;
    }
  }
  // Else the rack model fitted to its legs near where the prediction puts them (as far as
  // the gate), then refined by the range fit from there.
  if (!z) {
    z = FitRackToLegs(model, m.beams.points, predicted, 2, gate_xy, gate_yaw,
                      config_.measurement_sigma, &m.leg_pose);
    if (z && !legs_agree(z->T_sensor_rack)) z.reset();
    if (z) RefineByRanges(model, scan, rf, &m.range_fit, &*z);
  }
  bool from_detection = false;
  if (!z) {
    // Else the detector, in a window that grows with the prediction's uncertainty.
    SearchHint hint;
    hint.rack = model.name;
    hint.T_sensor_rack = predicted;
    hint.radius = std::clamp(3.0 * std::sqrt(std::max(P(0, 0), P(1, 1))), config_.search_radius, 1.0);
    hint.yaw_window = std::clamp(3.0 * std::sqrt(P(2, 2)), config_.search_yaw, 0.6);
    detector_->Detect(scan, pool, hint, &m.window);
    ++stats_.window_searches;
    window_detections->insert(window_detections->end(), m.window.detections.begin(),
                              m.window.detections.end());
    if (const Detection* d = Nearest(m.window.detections, model.name, predicted)) {
      z = LegPoseCovariance(model, m.beams.points, d->T_sensor_rack, 2, config_.measurement_sigma);
      if (z) z->T_sensor_rack = d->T_sensor_rack, from_detection = true;
      // The detector's own per-scan covariance (its range fit's), where it has one.
      if (z && d->range_fit) z->covariance = d->covariance;
    }
  }
  if (!z) return false;

  // The gate: a measurement the prediction cannot explain is a jump (another rack, a
  // look-alike), whatever the fit says of itself.
  const Eigen::Vector3d nu = Minus(z->T_sensor_rack, predicted, period);
  Eigen::Matrix3d R = z->covariance;
  // Model error the fit's own covariance does not see (the leg fit's residual bias).
  R += kModelError.asDiagonal();
  const Eigen::Matrix3d S = P + R;
  const double d2 = nu.dot(S.ldlt().solve(nu));
  if (!(d2 <= config_.gate_chi2 || f.first_gate > 0.0) || std::hypot(nu(0), nu(1)) > gate_xy ||
      std::abs(nu(2)) > gate_yaw) {
    ++stats_.gated;
    return false;
  }
  const Eigen::Matrix3d K = P * S.inverse();
  const Eigen::Vector3d dx = K * nu;
  track.T_sensor_rack = Pose2(predicted.x + dx(0), predicted.y + dx(1), WrapAngle(predicted.yaw + dx(2)));
  const Eigen::Matrix3d IK = Eigen::Matrix3d::Identity() - K;
  P = IK * P * IK.transpose() + K * R * K.transpose();  // Joseph form: stays symmetric
  P = 0.5 * (P + P.transpose());
  track.legs = z->legs;
  ++(from_detection ? stats_.detections_used : stats_.leg_fits_used);
  if (at_prediction) ++stats_.range_fits_at_prediction;
  f.first_gate = f.first_yaw_gate = 0.0;
  return true;
}

void Tracker::Process(const Scan& scan, ThreadPool& pool, DetectionResult* out) {
  Impl& m = *impl_;
  ++stats_.scans;
  const double t = scan.stamp;
  const std::optional<Pose2> odom_now = m.OdomAt(t, config_.odom_max_age);
  ScanToBeamPoints(scan, &m.beams);
  if (scan.ranges.size() > m.reserved_beams) {  // once per sensor: no growth scan after scan
    std::size_t legs = 0, panels = 0;
    for (const RackModel& r : detector_->models()) {
      legs = std::max(legs, r.legs.size());
      panels = std::max(panels, r.panels.size());
    }
    m.range_fit.Reserve(scan.ranges.size(), legs, panels);
    m.leg_check.Reserve(legs);
    m.reserved_beams = scan.ranges.size();
  }

  // Lost tracks were reported once, at the last scan.
  for (std::size_t i = tracks_.size(); i-- > 0;) {
    if (tracks_[i].state != TrackState::kLost) continue;
    tracks_.erase(tracks_.begin() + static_cast<std::ptrdiff_t>(i));
    m.filters.erase(m.filters.begin() + static_cast<std::ptrdiff_t>(i));
  }
  // set_target's prior starts a track of its rack type at once.
  std::optional<Pose2> prior = std::exchange(m.pending_prior, std::nullopt);
  if (prior && !m.target.rack.empty()) {
    const int rack_index = RackIndexOf(*detector_, m.target.rack);
    if (rack_index >= 0) {
      const double r = 0.5 * m.target.radius, y = 0.5 * m.target.yaw_window;
      StartTrack(rack_index, *prior, Eigen::Vector3d(r * r, r * r, y * y).asDiagonal(), 0, t,
                 odom_now);
      m.filters.back().first_gate = m.target.radius;
      m.filters.back().measurements = config_.confirm;  // the caller knows the rack
      m.filters.back().first_yaw_gate = m.target.yaw_window;
      prior.reset();
    }
  }

  std::vector<Detection> window_detections;
  for (std::size_t i = 0; i < tracks_.size(); ++i) {
    Predict(i, t, odom_now);
    Track& track = tracks_[i];
    TrackFilter& f = m.filters[i];
    if (Measure(i, scan, pool, &window_detections)) {
      track.state = TrackState::kTracking;
      f.last_measured = t;
      f.travel = 0.0;
      ++f.measurements;
    } else {
      ++stats_.coasted;
      track.state = TrackState::kCoasting;
      track.legs = 0;
      // A track not yet confirmed by `confirm` measurements does not coast: a phantom of
      // one scan stays a phantom of one scan.
      if (f.measurements < config_.confirm || t - f.last_measured > config_.coast_time ||
          f.travel > config_.coast_distance) {
        track.state = TrackState::kLost;
        ++stats_.lost;
      }
    }
    track.age_s = t - f.last_measured;
  }

  // The full detector: while nothing is tracked, and now and then to find new racks.
  bool held = false;
  for (const Track& tr : tracks_) held = held || tr.state != TrackState::kLost;
  const bool may_start = config_.auto_start || m.target_set;
  // A set_target with a prior names one rack: once it is held there is nothing new to look
  // for, the windows follow it. (A rack type alone may stand many times in view.)
  const bool target_held = held && m.target.T_sensor_rack.has_value();
  const bool full = !held || prior.has_value() ||
                    (may_start && !target_held && config_.reacquire_interval > 0.0 &&
                     t - m.last_full >= config_.reacquire_interval);
  out->detections.clear();
  out->rois.clear();
  out->candidates = out->accepted = 0;
  out->candidate_caps = out->rois_left_out = 0;
  if (full) {
    SearchHint hint;
    hint.rack = m.target.rack;
    if (prior) hint.T_sensor_rack = prior, hint.radius = m.target.radius, hint.yaw_window = m.target.yaw_window;
    detector_->Detect(scan, pool, hint, out);
    ++stats_.full_searches;
    m.last_full = t;
    if (may_start) StartFrom(out->detections, t, odom_now);
  }
  // The windows' detections beside the full search's, each rack once.
  const double radius = detector_->config().duplicate_radius;
  for (const Detection& d : window_detections) {
    const Detection* twin = Nearest(out->detections, d.rack, d.T_sensor_rack);
    if (twin && std::hypot(twin->T_sensor_rack.x - d.T_sensor_rack.x,
                           twin->T_sensor_rack.y - d.T_sensor_rack.y) < radius) {
      continue;
    }
    out->detections.push_back(d);
  }
}

void Tracker::StartTrack(int rack_index, const Pose2& T_sensor_rack,
                         const Eigen::Matrix3d& covariance, int legs, double stamp,
                         const std::optional<Pose2>& odom_now) {
  Track track;
  track.id = impl_->next_id++;
  track.rack = detector_->models()[static_cast<std::size_t>(rack_index)].name;
  track.T_sensor_rack = T_sensor_rack;
  track.covariance = covariance;
  track.state = TrackState::kTracking;
  track.legs = legs;
  TrackFilter f;
  f.rack_index = rack_index;
  f.T_odom_base = odom_now;
  f.last_stamp = f.last_measured = stamp;
  tracks_.push_back(track);
  impl_->filters.push_back(f);
  ++stats_.started;
}

void Tracker::StartFrom(const std::vector<Detection>& detections, double stamp,
                        const std::optional<Pose2>& odom_now) {
  Impl& m = *impl_;
  for (const Detection& d : detections) {
    if (!m.target.rack.empty() && d.rack != m.target.rack) continue;
    const int rack_index = RackIndexOf(*detector_, d.rack);
    if (rack_index < 0) continue;
    const RackModel& model = detector_->models()[static_cast<std::size_t>(rack_index)];
    bool tracked = false;
    for (const Track& tr : tracks_) {
      tracked = tracked || (tr.rack == d.rack && tr.state != TrackState::kLost &&
                            std::hypot(tr.T_sensor_rack.x - d.T_sensor_rack.x,
                                       tr.T_sensor_rack.y - d.T_sensor_rack.y) <
                                detector_->config().duplicate_radius);
    }
    if (tracked || static_cast<int>(tracks_.size()) >= config_.max_tracks) continue;
    const auto fit = LegPoseCovariance(model, m.beams.points, d.T_sensor_rack, 2,
                                       config_.measurement_sigma);
    Eigen::Matrix3d covariance =
        d.range_fit ? d.covariance
        : fit                     ? fit->covariance
                                  : Eigen::Matrix3d(Eigen::Vector3d(1e-4, 1e-4, 1e-4).asDiagonal());
    covariance += kModelError.asDiagonal();
    StartTrack(rack_index, d.T_sensor_rack, covariance, fit ? fit->legs : 0, stamp, odom_now);
  }
}

}  // namespace rackdet
