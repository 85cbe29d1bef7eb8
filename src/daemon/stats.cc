#include "daemon/stats.h"

#include <algorithm>

#include "daemon/log.h"

namespace rackdet::daemon {

void LatencyStats::Add(double latency_ms, double processing_ms) {
  last_ms_ = latency_ms;
  max_ms_ = std::max(max_ms_, latency_ms);
  sum_ms_ += latency_ms;
  processing_sum_ms_ += processing_ms;
  processing_max_ms_ = std::max(processing_max_ms_, processing_ms);
  if (window_ms_.size() < kWindow) window_ms_.push_back(latency_ms);
  else window_ms_[next_] = latency_ms;
  next_ = (next_ + 1) % kWindow;
}

double LatencyStats::Percentile(double q) const {
  if (window_ms_.empty()) return 0.0;
  std::vector<double> v = window_ms_;  // nth_element reorders; the ring keeps its order
  const std::size_t k = static_cast<std::size_t>(q * static_cast<double>(v.size() - 1) + 0.5);
  std::nth_element(v.begin(), v.begin() + static_cast<std::ptrdiff_t>(k), v.end());
  return v[k];
}

void LatencyStats::WriteJson(JsonWriter& w, std::uint64_t processed) const {
  const double n = static_cast<double>(std::max<std::uint64_t>(processed, 1));
  w.Key("latency_ms").BeginObject();
  w.Key("last").Number(last_ms_);
  w.Key("mean").Number(sum_ms_ / n);
  w.Key("p50").Number(Percentile(0.50));
  w.Key("p99").Number(Percentile(0.99));
  w.Key("max").Number(max_ms_);
  w.EndObject();
  w.Key("processing_ms").BeginObject();
  w.Key("mean").Number(processing_sum_ms_ / n);
  w.Key("max").Number(processing_max_ms_);
  w.EndObject();
}

void DaemonStats::WriteJson(JsonWriter& w, const LiveState& live) const {
  w.Key("uptime_s").Number(live.uptime_s);
  w.Key("detection").Bool(live.detection);
  w.Key("sensor_connected").Bool(live.sensor_connected);
  w.Key("input").String(live.input);
  w.Key("scans_received").Uint(scans_received);
  w.Key("scans_processed").Uint(scans_processed);
  w.Key("scans_dropped").Uint(scans_dropped);
  w.Key("scans_skipped").Uint(scans_skipped);
  w.Key("scans_malformed").Uint(scans_malformed);
  w.Key("scans_out_of_order").Uint(scans_out_of_order);
  w.Key("scans_no_valid_beam").Uint(scans_no_valid_beam);
  w.Key("input_errors").Uint(input_errors);
  w.Key("sensor_connects").Uint(sensor_connects);
  w.Key("sensor_losses").Uint(sensor_losses);
  w.Key("sensor_stale").Uint(sensor_stale);
  w.Key("detection_errors").Uint(processor_errors);
  w.Key("caps").BeginObject();
  w.Key("candidate_scans").Uint(candidate_cap_scans);
  w.Key("roi_scans").Uint(roi_cap_scans);
  w.Key("rois_left_out").Uint(rois_left_out);
  w.EndObject();
  w.Key("clients").Uint(live.clients);
  w.Key("connections").Uint(connections);
  w.Key("clients_refused").Uint(clients_refused);
  w.Key("client_messages_dropped").Uint(live.client_messages_dropped);
  w.Key("requests").Uint(requests);
  w.Key("request_errors").Uint(request_errors);
  w.Key("reloads").Uint(reloads);
  w.Key("reloads_failed").Uint(reloads_failed);
  latency.WriteJson(w, scans_processed);
}

std::string DaemonStats::StatusLine(const LiveState& live) const {
  std::string s = "scans " + std::to_string(scans_received) + ", processed " +
                  std::to_string(scans_processed) + ", dropped " + std::to_string(scans_dropped) +
                  "; " + std::to_string(live.clients) + " clients; sensor " +
                  (live.sensor_connected ? "connected" : "not connected") + "; detection " +
                  (live.detection ? "on" : "off");
  if (!latency.empty()) {
    s += "; latency p50 " + Fixed(latency.Percentile(0.5)) + " ms, p99 " +
         Fixed(latency.Percentile(0.99)) + " ms";
  }
  return s;
}

}  // namespace rackdet::daemon
