// The loop's side of detection: which scans reach the detection worker, with which search
// hint, and where the results go. A scan is handed over only if it can be trusted (well
// formed, its stamp not going back) and detection is enabled; the newest scan wins (one
// waits at most, see worker.h). Finished scans go to the clients as detection messages, in
// order. With a tracking processor the odometry from the clients goes to the worker with
// the scans (in the order received), and the messages carry the tracks.
//
// Contract: owned by the event loop and used on its thread only; the worker's thread runs
// nothing but the processor. It owns the worker (Start creates it, the destructor joins
// it) and borrows the loop's configuration, counters, client hub and logger, which all
// outlive it.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "daemon/client_hub.h"
#include "daemon/log.h"
#include "rackdet/track/odometry_gate.h"
#include "daemon/stats.h"
#include "daemon/worker.h"
#include "rackdet/config/config.h"
#include "rackdet/core/types.h"
#include "rackdet/protocol/json.h"
#include "rackdet/track/tracker.h"

namespace rackdet::daemon {

class ScanPipeline {
 public:
  ScanPipeline(const DaemonConfig& config, DaemonStats& stats, ClientHub& hub, const Logger& log)
      : config_(config), stats_(stats), hub_(hub), log_(log) {}

  /// Starts the worker on `processor`. Called once, before anything else below.
  void Start(std::shared_ptr<ScanProcessor> processor);
  /// Joins the worker (the scan in hand finishes first; its result is not published).
  void Stop() { worker_.reset(); }
  /// The worker's eventfd: readable when results are ready (then PublishResults).
  int event_fd() const { return worker_->event_fd(); }

  /// A scan from the input, the scans_received-th (its seq).
  void TakeScan(Scan&& scan);
  /// A new input or sensor session: the next stamp starts a new order.
  void RestartStampOrder();
  /// Broadcasts the finished scans.
  void PublishResults();
  /// Drops the waiting scan, if any; true if there was one (the caller counts it).
  bool CancelPending() { return worker_->CancelPending(); }
  /// No scan waiting or in hand, no result untaken.
  bool idle() const { return worker_->idle(); }
  /// TakeScan would not drop one: nothing waits for the worker (or detection is off).
  /// An input that can wait (replay at rate=max) asks before each scan.
  bool ready_for_scan() const { return !detection_enabled_ || !worker_->has_pending(); }

  /// From a client: logged and broadcast when it changes.
  void SetDetection(bool enabled);
  bool detection_enabled() const { return detection_enabled_; }
  /// From client `client`: the hint of the next scans, also of the one waiting (an empty
  /// one searches everywhere). The results already finished with the old hint are
  /// published first, then the new target is broadcast. The target is the client's lease:
  /// it ends when the client goes (ClientGone).
  void SetTarget(const SearchHint& hint, std::uint64_t client);
  /// A client has gone: the target it set, if it is the current one, is cleared and the
  /// others are told why.
  void ClientGone(std::uint64_t client);
  /// The target as the protocol shows it (null when none is set).
  void WriteTarget(JsonWriter& w) const;
  /// [m] range_max of the last well-formed scan: how far a target may be; none before one.
  std::optional<double> sensor_range_max() const { return sensor_range_max_; }

  /// The detector after a reload; a target of a rack type it no longer knows is cleared.
  void SetProcessor(std::shared_ptr<ScanProcessor> processor);
  /// The rack types the processor detects.
  const std::vector<std::string>& racks() const { return racks_; }

  /// The processor runs a tracker ([tracking] enabled).
  bool tracking() const { return tracking_; }
  /// From a client (tracking only): queued for the tracker, which takes it with the next
  /// scan handed to the worker. Empty when the tracker will use it, else why it will ignore
  /// it (OdometryGate; the tracker counts it too).
  std::string AddOdometry(const OdomSample& odom);
  /// The `stats` reply's "tracking" object: the tracker's counters as of the last published
  /// scan, and the odometry requests'.
  void WriteTracking(JsonWriter& w) const;

 private:
  /// SetTarget, the broadcast with `reason` (empty: none) in the target status.
  void ChangeTarget(const SearchHint& hint, std::uint64_t client, const std::string& reason);
  /// Whether a well-formed scan's stamp keeps the order (logs the new time base if not).
  bool InOrder(const Scan& scan, double now);

  const DaemonConfig& config_;
  DaemonStats& stats_;
  ClientHub& hub_;
  const Logger& log_;

  std::unique_ptr<DetectionWorker> worker_;
  std::vector<ScanDone> finished_;  ///< PublishResults' buffer, handed back to the worker
  std::vector<std::string> racks_;
  bool detection_enabled_ = true;
  SearchHint target_;
  bool target_set_ = false;
  std::uint64_t target_client_ = 0;  ///< who set the current target (its lease)
  std::uint64_t target_generation_ = 0;  ///< +1 per change (ScanJob::target_generation)

  bool tracking_ = false;
  std::uint64_t processor_epoch_ = 0;  ///< the worker's, of the current processor
  TrackerStats tracker_stats_;         ///< of the current processor's last published scan
  std::vector<OdomSample> odometry_;   ///< received, not yet handed to the worker
  OdometryGate odometry_gate_;
  std::uint64_t odometry_received_ = 0, odometry_rejected_ = 0, odometry_overflow_ = 0;

  std::optional<double> sensor_range_max_;  ///< [m]
  bool have_last_stamp_ = false;
  double last_stamp_ = 0.0;  ///< [s] of the last scan taken
  int out_of_order_run_ = 0;
};

}  // namespace rackdet::daemon
