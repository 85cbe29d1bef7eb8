// Maps a sensor's free-running, wrapping timestamp counter onto host time.
//
// Why not the sensor's own TM synchronisation: TM needs the laser off, and the answer is
// still only as good as one round trip. Instead every scan gives one observation
// (sensor stamp t_s, host receive time t_h), and t_h - t_s = offset + latency with
// latency >= 0. The least latency seen is the best bound, so the offset is the minimum of
// t_h - t_s; it may creep upwards by `max_drift` per second of host time so that a sensor
// crystal that runs slow (which makes t_h - t_s grow) is followed, while a fast one is
// followed by the minimum itself. A late, congested scan never moves the estimate.
//
// The result is therefore biased late by the smallest transport latency (typically well
// under a millisecond on a direct link) and never later than the receive time. It never
// goes backwards: when a faster delivery lowers the offset, the new result is that
// delivery's receive time, which is no earlier than any result before it. It may repeat a
// value when two messages arrive together and the first one set the minimum.
// Not thread-safe: one instance per connection, reset when the connection is new.
#pragma once

#include <cstdint>

namespace rackdet {

class SensorClock {
 public:
  /// `counter_modulus`: the counter wraps to 0 at this value; `tick_s`: seconds per count
  /// (Hokuyo: 2^24, 1e-3; SICK: 2^32, 1e-6). `max_drift`: [s/s] upward creep of the offset.
  SensorClock(double counter_modulus, double tick_s, double max_drift = 2e-4)
      : modulus_(counter_modulus), tick_s_(tick_s), max_drift_(max_drift) {}

  /// Host time [s] of sensor counter value `counter`, given the host time [s] at which the
  /// message carrying it arrived. Calls must come in arrival order.
  double Map(std::uint64_t counter, double host_receive_s) {
    const double raw = static_cast<double>(counter);
    if (!initialized_) {
      initialized_ = true;
      wraps_ = 0;
    } else if (raw < last_raw_ - modulus_ / 2.0) {
      ++wraps_;  // the counter wrapped since the last message
    }
    last_raw_ = raw;
    const double sensor_s = (raw + static_cast<double>(wraps_) * modulus_) * tick_s_;
    const double candidate = host_receive_s - sensor_s;
    if (!have_offset_) {
      offset_ = candidate;
      have_offset_ = true;
    } else {
      const double dt = host_receive_s - last_host_s_;
      const double crept = offset_ + max_drift_ * (dt > 0.0 ? dt : 0.0);
      offset_ = candidate < crept ? candidate : crept;
    }
    last_host_s_ = host_receive_s;
    return sensor_s + offset_;
  }

  /// Forgets everything (a new connection: the sensor may have restarted its counter).
  void Reset() {
    initialized_ = false;
    have_offset_ = false;
  }

  double offset() const { return offset_; }  ///< [s] host minus sensor time

 private:
  double modulus_;
  double tick_s_;
  double max_drift_;
  bool initialized_ = false;
  bool have_offset_ = false;
  double last_raw_ = 0.0;
  std::int64_t wraps_ = 0;
  double offset_ = 0.0;
  double last_host_s_ = 0.0;
};

}  // namespace rackdet
