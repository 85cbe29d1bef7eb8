// The daemon's counters and how they are shown: the `stats` reply and the periodic
// "counters" status (docs/protocol.md), and the one-line summary behind systemd's STATUS=.
//
// Contract: plain values owned by the event loop and changed on its thread only. The units
// that count something (client hub, scan pipeline, request handler, reload) hold a
// reference to the loop's DaemonStats; nothing here reads a clock or a socket.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "rackdet/protocol/json.h"

namespace rackdet::daemon {

/// The loop's state the counters are shown with: gauges, not counters.
struct LiveState {
  double uptime_s = 0.0;  ///< [s]
  bool detection = true;  ///< detection enabled
  bool sensor_connected = false;
  std::string_view input;   ///< the input's description (valid while the call lasts)
  std::size_t clients = 0;  ///< connected now
  std::uint64_t client_messages_dropped = 0;  ///< by the clients connected now and departed
};

/// Latency (scan received -> detection handed to the sockets) and detection time of the
/// published scans: last, mean, max, and p50/p99 over the last kWindow scans.
class LatencyStats {
 public:
  static constexpr std::size_t kWindow = 1024;

  LatencyStats() { window_ms_.reserve(kWindow); }

  void Add(double latency_ms, double processing_ms);
  /// The "latency_ms" and "processing_ms" objects (with their keys); the means are over
  /// `processed` scans.
  void WriteJson(JsonWriter& w, std::uint64_t processed) const;
  bool empty() const { return window_ms_.empty(); }
  /// [ms] the q-quantile (0..1) of the window, 0 when empty.
  double Percentile(double q) const;

 private:
  std::vector<double> window_ms_;  ///< ring of the last kWindow latencies [ms]
  std::size_t next_ = 0;
  double last_ms_ = 0.0, max_ms_ = 0.0, sum_ms_ = 0.0;
  double processing_sum_ms_ = 0.0, processing_max_ms_ = 0.0;
};

/// Every counter of the daemon, each counted where the event happens.
struct DaemonStats {
  // The scans, from the input to the clients.
  std::uint64_t scans_received = 0;
  std::uint64_t scans_processed = 0;
  std::uint64_t scans_dropped = 0;  ///< replaced by a newer one, or cancelled while waiting
  std::uint64_t scans_skipped = 0;  ///< taken while detection was disabled
  std::uint64_t scans_malformed = 0;
  std::uint64_t scans_out_of_order = 0;
  std::uint64_t scans_no_valid_beam = 0;
  std::uint64_t detections_sent = 0;
  std::uint64_t processor_errors = 0;  ///< shown as "detection_errors"
  // The cost caps (DetectionResult::candidate_caps, rois_left_out), where they bit.
  std::uint64_t candidate_cap_scans = 0;
  std::uint64_t roi_cap_scans = 0;
  std::uint64_t rois_left_out = 0;
  // The sensor.
  std::uint64_t input_errors = 0;
  std::uint64_t sensor_connects = 0;
  std::uint64_t sensor_losses = 0;
  std::uint64_t sensor_stale = 0;
  // The clients.
  std::uint64_t connections = 0;
  std::uint64_t clients_refused = 0;
  std::uint64_t departed_client_drops = 0;  ///< messages dropped by clients since gone
  std::uint64_t requests = 0;
  std::uint64_t request_errors = 0;
  // SIGHUP.
  std::uint64_t reloads = 0;
  std::uint64_t reloads_failed = 0;

  LatencyStats latency;

  /// The counters' fields (uptime_s ... processing_ms) into an open object.
  void WriteJson(JsonWriter& w, const LiveState& live) const;
  /// "scans 120, processed 118, dropped 2; 1 clients; sensor connected; detection on; ..."
  std::string StatusLine(const LiveState& live) const;
};

}  // namespace rackdet::daemon
