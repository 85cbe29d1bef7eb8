// Scan sources for the daemon's event loop: a recorded log played as if live, a Hokuyo over
// SCIP 2.0, a SICK over CoLa-A. Non-blocking: the loop polls fd() and calls back.
//
// Contract: all methods are called from the loop's thread only. None blocks. After any call
// the loop re-reads fd() and want_write() (a reconnect changes the descriptor). Events are
// delivered through the callbacks given at construction, from within those calls.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "rackdet/core/types.h"

namespace rackdet {

struct SensorEvents {
  /// A complete, decoded scan. `stamp` is host time [s] (CLOCK_REALTIME epoch seconds
  /// for live sensors; the recorded stamp for replay).
  ///
  /// Live stamps: the sensor's own counter (SCIP 2.0: 24-bit ms; CoLa-A: 32-bit us since
  /// start-up) unwrapped and mapped to host time by the least latency seen (SensorClock,
  /// rackdet/sensor_clock.h), minus the sweep time of the reported beams: the host time of
  /// the first beam, late by at most the smallest transport delay. No TM exchange is made.
  /// Beams without a distance keep their raw code (Hokuyo error codes below DMIN, SICK 0)
  /// in metres, below range_min, so Scan::IsValid rejects them.
  /// The consumer may leave other buffers in `scan` (those of a scan it has finished, by
  /// swapping): an input that decodes into the same Scan again (replay does) then reads
  /// without allocating.
  std::function<void(Scan&& scan)> on_scan;
  /// Connected (true) or lost (false), with a human-readable reason. Live inputs report
  /// true once per session, when its first scan is decoded (a sensor that accepts the TCP
  /// connection but sends nothing usable is not "connected"), and false after every failed
  /// attempt or loss, the reason ending in "; retrying in X s": while a sensor stays away
  /// this repeats at the backoff interval, for the daemon to count. Replay reports true
  /// at Start.
  std::function<void(bool connected, const std::string& detail)> on_connection;
  /// A recoverable input error (bad checksum, garbage, malformed record). Counted by the
  /// daemon and logged with a repeat count, never per scan.
  std::function<void(const std::string& error)> on_input_error;
  /// End of a non-looping replay.
  std::function<void()> on_end;
  /// A looping replay starts its next pass: the recorded stamps start over, so they go
  /// back once here (the daemon's stamp-order check restarts).
  std::function<void()> on_restart;
  /// A live connection is dropped as stale: connected, but no complete scan for
  /// `silent_s` [s] (> stale_timeout_s). Called just before the on_connection(false).
  std::function<void(double silent_s)> on_stale;
  /// Optional: whether on_scan may be called now. Only an input that can wait without
  /// losing anything asks (a replay at rate=max): while it answers false the input holds
  /// its next scan and arms no timer; a later OnTick sends it (the consumer calls OnTick
  /// once it is ready again, and the loop's tick does anyway). Live sensors never wait.
  std::function<bool()> ready_for_scan;
};

struct SensorInputOptions {
  double reconnect_min_s = 0.2;   ///< [s] first reconnect delay
  double reconnect_max_s = 5.0;   ///< [s] backoff cap
  double stale_timeout_s = 1.0;   ///< [s] connected but no scan for this long: reconnect
  double connect_timeout_s = 2.0; ///< [s]
};

class SensorInput {
 public:
  virtual ~SensorInput() = default;
  /// Begins connecting / opening. `now` is CLOCK_MONOTONIC seconds.
  virtual void Start(double now) = 0;
  /// Descriptor to poll, or -1 while there is none (e.g. waiting to reconnect).
  virtual int fd() const = 0;
  /// True while the input waits for fd() to become writable (non-blocking connect).
  virtual bool want_write() const { return false; }
  virtual void OnReadable(double now) = 0;
  virtual void OnWritable(double /*now*/) {}
  /// Called by the loop's timer at least every 50 ms: backoff, staleness, pacing.
  virtual void OnTick(double now) = 0;
  /// Stops and closes; no callbacks after this.
  virtual void Stop() = 0;
  /// e.g. "scip2://127.0.0.1:10940 (UST-10LX, 1081 beams)".
  virtual std::string Describe() const = 0;
};

/// Parses the URI (`replay:PATH[?rate=R|max][&loop=1]`, `scip2://HOST:PORT`,
/// `cola-a://HOST:PORT`) and makes the input. Throws std::invalid_argument with the
/// reason for a malformed or unknown URI (or impossible options).
///
/// Live inputs: PORT (1-65535) defaults to 10940 (scip2) and 2112 (cola-a) when `:PORT` is
/// left out (a ':' with no port after it is an error). HOST is a DNS name, an IPv4
/// address or `[IPv6]`, checked, then resolved here, once (a numeric address never blocks).
/// SCIP 2.0 handshake: QT, VV, PP (geometry), BM ("02", already on, is accepted), then MD
/// over AMIN..AMAX, cluster 1.
/// CoLa-A: `sEN LMDscandata 1`, then every `sSN LMDscandata`; an `sFA` reconnects.
/// A connection with no scan for stale_timeout_s (connect_timeout_s + stale_timeout_s
/// before the first) is dropped and retried; the delay doubles from reconnect_min_s to
/// reconnect_max_s and returns to reconnect_min_s once scans flow again.
///
/// Replay: opens the file here (OpenAnyScanSource: throws if it cannot); scans are due at
/// the recorded stamp differences / rate (a recorded gap is capped at 2 s, a loop held up
/// for more than 1 s continues from now instead of bursting), and keep their recorded
/// stamps, also on every pass of a loop. fd() is a timerfd (CLOCK_MONOTONIC, the clock of
/// every `now`); OnTick paces as well. A malformed record ends the pass (on_input_error).
/// `rate=max` ignores the stamps: scans follow each other as fast as the consumer takes
/// them (ready_for_scan; at most 64 per call), so none is lost: for soak tests, benchmarks
/// and processing a recording whole.
std::unique_ptr<SensorInput> MakeSensorInput(const std::string& uri, const SensorInputOptions& options,
                                             SensorEvents events);

}  // namespace rackdet
