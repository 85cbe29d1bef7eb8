#include "daemon/scan_pipeline.h"

#include <algorithm>
#include <cmath>

#include "rackdet/protocol/protocol.h"

namespace rackdet::daemon {

namespace {

// Scans whose stamp goes back are not published, but a run this long is a new time base
// (the sensor's or the host's clock stepped back): then it is taken.
constexpr int kOutOfOrderRebase = 10;
// Odometry waits for the next scan handed to the worker; without scans (detection disabled,
// the sensor lost) only the newest are kept: 10 s at 100 Hz, more than any prediction uses.
constexpr std::size_t kMaxQueuedOdometry = 1024;

/// Why a scan cannot be published at all (nothing in it can be trusted), or empty.
std::string MalformedScan(const Scan& s) {
  if (s.ranges.empty()) return "no beams";
  if (!std::isfinite(s.stamp)) return "a non-finite stamp";
  if (!std::isfinite(s.angle_min) || !std::isfinite(s.angle_increment) ||
      s.angle_increment == 0.0) {
    return "a non-finite or zero angle";
  }
  if (!std::isfinite(s.range_min) || !std::isfinite(s.range_max) ||
      !(s.range_max > s.range_min)) {
    return "impossible range limits";
  }
  if (!s.intensities.empty() && s.intensities.size() != s.ranges.size()) {
    return "intensities not matching the beams";
  }
  return "";
}

bool AnyValidBeam(const Scan& s) {
  for (std::size_t i = 0; i < s.ranges.size(); ++i) {
    if (s.IsValid(i)) return true;
  }
  return false;
}

}  // namespace

void ScanPipeline::Start(std::shared_ptr<ScanProcessor> processor) {
  racks_ = processor->rack_names();
  tracking_ = processor->tracking();
  worker_ = std::make_unique<DetectionWorker>(std::move(processor));
  processor_epoch_ = worker_->processor_epoch();
}

void ScanPipeline::TakeScan(Scan&& scan) {
  const double now = MonotonicNow();
  if (const std::string why = MalformedScan(scan); !why.empty()) {
    ++stats_.scans_malformed;
    log_.Log(LogKind::kScanRejected, LogLevel::kWarning, "scan not published: " + why, now);
    return;
  }
  sensor_range_max_ = scan.range_max;
  if (!InOrder(scan, now)) return;
  if (!detection_enabled_) {
    ++stats_.scans_skipped;  // disabled: no detection work at all
    return;
  }
  ScanJob job;
  worker_->TakeSpareJob(&job);  // a finished scan's buffers, if any
  job.seq = stats_.scans_received;
  std::swap(job.scan, scan);  // the input gets those buffers back (SensorEvents::on_scan)
  job.hint = target_;
  job.target_generation = target_generation_;
  job.odometry.swap(odometry_);  // odometry_ is left empty: the job's was
  job.received = now;
  job.no_valid_beam = !AnyValidBeam(job.scan);
  if (job.no_valid_beam) ++stats_.scans_no_valid_beam;
  if (worker_->Submit(std::move(job))) ++stats_.scans_dropped;  // the newest scan wins
}

bool ScanPipeline::InOrder(const Scan& scan, double now) {
  if (have_last_stamp_ && scan.stamp < last_stamp_) {
    if (++out_of_order_run_ < kOutOfOrderRebase) {
      ++stats_.scans_out_of_order;
      log_.Log(LogKind::kScanRejected, LogLevel::kWarning,
               "scan not published: its stamp is before the previous scan's", now);
      return false;
    }
    log_.Log(LogKind::kTimeBase, LogLevel::kWarning,
             "the input's stamps went back by " + Fixed(last_stamp_ - scan.stamp, 3) + " s for " +
                 std::to_string(kOutOfOrderRebase) +
                 " scans in a row: taking them as the new time base",
             now);
  }
  out_of_order_run_ = 0;
  have_last_stamp_ = true;
  last_stamp_ = scan.stamp;
  return true;
}

void ScanPipeline::RestartStampOrder() {
  have_last_stamp_ = false;
  out_of_order_run_ = 0;
}

void ScanPipeline::PublishResults() {
  worker_->TakeResults(&finished_);
  for (ScanDone& done : finished_) {
    ++stats_.scans_processed;
    if (done.result.candidate_caps > 0) ++stats_.candidate_cap_scans;
    if (done.result.rois_left_out > 0) {
      ++stats_.roi_cap_scans;
      stats_.rois_left_out += static_cast<std::uint64_t>(done.result.rois_left_out);
    }
    if (!done.error.empty()) {
      ++stats_.processor_errors;
      log_.Log(LogKind::kDetectionError, LogLevel::kError,
               "detection failed on scan " + std::to_string(done.seq) + ": " + done.error,
               MonotonicNow());
    }
    DetectionMessage m;
    m.seq = done.seq;
    m.stamp = done.stamp;
    m.processing_ms = done.processing_ms;
    m.T_base_sensor = config_.mounting.T_base_sensor;
    m.result = &done.result;
    if (done.tracking) {
      m.tracks = &done.tracks;
      // The counters of a tracker replaced by a reload are not this one's.
      if (done.processor_epoch == processor_epoch_) tracker_stats_ = done.tracker_stats;
    }
    // Latency: scan received -> message handed to the sockets (sent right below).
    m.latency_ms = (MonotonicNow() - done.received) * 1e3;
    stats_.latency.Add(m.latency_ms, m.processing_ms);
    ++stats_.detections_sent;
    hub_.Broadcast(EncodeDetection(m), kMessageDetection);
  }
  worker_->Recycle(&finished_);  // their buffers serve the next scans
}

void ScanPipeline::SetDetection(bool enabled) {
  if (enabled == detection_enabled_) return;
  detection_enabled_ = enabled;
  if (!enabled && worker_->CancelPending()) ++stats_.scans_skipped;
  log_.Info(std::string("detection ") + (enabled ? "enabled" : "disabled") + " by a client");
  hub_.Broadcast(
      EncodeStatus("detection", [&](JsonWriter& w) { w.Key("enabled").Bool(enabled); }),
      kMessageStatus);
}

void ScanPipeline::SetTarget(const SearchHint& hint, std::uint64_t client) {
  ChangeTarget(hint, client, "");
}

void ScanPipeline::ClientGone(std::uint64_t client) {
  if (!target_set_ || target_client_ != client) return;
  const std::string reason =
      "the lease of client " + std::to_string(client) + ", which set it, ended: it disconnected";
  log_.Info("target cleared: " + reason);
  ChangeTarget(SearchHint{}, 0, reason);
}

void ScanPipeline::ChangeTarget(const SearchHint& hint, std::uint64_t client,
                                const std::string& reason) {
  target_ = hint;
  target_set_ = !hint.rack.empty() || hint.T_sensor_rack.has_value();
  if (!target_set_) target_ = SearchHint{};
  target_client_ = target_set_ ? client : 0;
  ++target_generation_;
  // The waiting scan too is searched with the new target.
  worker_->SetPendingHint(target_, target_generation_);
  // Results already finished with the old hint go out before the reply, so that after it
  // at most one detection (the scan in hand) still has the old hint.
  PublishResults();
  hub_.Broadcast(EncodeStatus("target",
                              [&](JsonWriter& w) {
                                w.Key("target");
                                WriteTarget(w);
                                if (!reason.empty()) w.Key("reason").String(reason);
                              }),
                 kMessageStatus);
}

void ScanPipeline::WriteTarget(JsonWriter& w) const {
  if (!target_set_) {
    w.Null();
    return;
  }
  w.BeginObject();
  w.Key("rack");
  if (target_.rack.empty()) w.Null();
  else w.String(target_.rack);
  w.Key("prior");
  if (target_.T_sensor_rack) {
    w.BeginObject()
        .Key("x").Number(target_.T_sensor_rack->x)
        .Key("y").Number(target_.T_sensor_rack->y)
        .Key("yaw").Number(target_.T_sensor_rack->yaw)
        .EndObject();
  } else {
    w.Null();
  }
  w.Key("radius").Number(target_.radius);
  w.Key("yaw_window").Number(target_.yaw_window);
  w.Key("client").Uint(target_client_);
  w.EndObject();
}

void ScanPipeline::SetProcessor(std::shared_ptr<ScanProcessor> processor) {
  racks_ = processor->rack_names();
  tracking_ = processor->tracking();
  worker_->SetProcessor(std::move(processor));
  processor_epoch_ = worker_->processor_epoch();
  // A new tracker starts afresh: the odometry not handed over is dropped by the worker and
  // here, and the gate forgets the last sample, so that it judges as the new tracker does.
  tracker_stats_ = TrackerStats{};
  odometry_.clear();
  odometry_gate_.Reset();
  if (!target_.rack.empty() &&
      std::find(racks_.begin(), racks_.end(), target_.rack) == racks_.end()) {
    target_ = SearchHint{};
    target_set_ = false;
    target_client_ = 0;
    ++target_generation_;
  }
}

std::string ScanPipeline::AddOdometry(const OdomSample& odom) {
  ++odometry_received_;
  std::string why = odometry_gate_.Check(odom, config_.tracking.config);
  if (!why.empty()) ++odometry_rejected_;
  // Every sample goes to the tracker, which counts what it ignores (stats "tracking").
  if (odometry_.size() >= kMaxQueuedOdometry) {
    odometry_.erase(odometry_.begin());
    ++odometry_overflow_;
  }
  odometry_.push_back(odom);
  return why;
}

void ScanPipeline::WriteTracking(JsonWriter& w) const {
  const TrackerStats& t = tracker_stats_;
  w.BeginObject();
  w.Key("scans").Uint(t.scans);
  w.Key("full_searches").Uint(t.full_searches);
  w.Key("window_searches").Uint(t.window_searches);
  w.Key("detections_used").Uint(t.detections_used);
  w.Key("leg_fits_used").Uint(t.leg_fits_used);
  w.Key("range_fits_at_prediction").Uint(t.range_fits_at_prediction);
  w.Key("gated").Uint(t.gated);
  w.Key("coasted").Uint(t.coasted);
  w.Key("started").Uint(t.started);
  w.Key("lost").Uint(t.lost);
  w.Key("odom_used").Uint(t.odom_used);
  w.Key("odom_invalid").Uint(t.odom_invalid);
  w.Key("odom_backwards").Uint(t.odom_backwards);
  w.Key("odom_jumps").Uint(t.odom_jumps);
  w.Key("odom_stale").Uint(t.odom_stale);
  w.Key("odometry_requests").Uint(odometry_received_);
  w.Key("odometry_not_accepted").Uint(odometry_rejected_);
  w.Key("odometry_overflow").Uint(odometry_overflow_);
  w.EndObject();
}

}  // namespace rackdet::daemon
