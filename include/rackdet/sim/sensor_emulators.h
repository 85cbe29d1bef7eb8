// Loopback emulators of a Hokuyo (SCIP 2.0) and a SICK (CoLa-A) range finder, written from
// the protocols: a TCP server on 127.0.0.1 in its own thread that answers the handshake
// and streams scans from a feed, and that can be told to misbehave (drop the connection in
// the middle of a frame, corrupt a checksum, send garbage, stall, change geometry).
// For tests, demos (`rackdet emulate`) and trying the daemon without hardware.
//
// Contract: the constructor binds and listens (throws std::runtime_error on failure) and
// starts the thread; the destructor stops and joins it. Public methods are thread-safe.
// The feed is called from the emulator's thread only. One client at a time, as on the
// sensors: a new connection replaces the old one.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <optional>

#include "rackdet/core/types.h"

namespace rackdet {

enum class SensorProtocol { kScip2, kColaA };

/// The scans to serve, in order; std::nullopt when there are no more (the emulator then
/// stops streaming but keeps answering commands).
using ScanFeed = std::function<std::optional<Scan>()>;

/// One-shot misbehaviours, applied by the server thread at the next scan it sends.
enum class EmulatorFault {
  kDropMidFrame,  ///< send the first half of the next scan, then close the connection
  kBadChecksum,   ///< corrupt the next scan (SCIP: a data line's checksum; CoLa-A: a number)
  kGarbage,       ///< send 64 bytes of garbage before the next scan
  kStall,         ///< stop sending scans, keep the connection open, until the next connection
  kDisconnect,    ///< close the connection at once
  kStampBack,     ///< stamp the next scan 1 s before the previous one (a counter glitch)
};

struct EmulatorOptions {
  SensorProtocol protocol = SensorProtocol::kScip2;
  int port = 0;          ///< 0: an ephemeral port (see SensorEmulator::port())
  double rate_hz = 0.0;  ///< [1/s] scans per second; 0: 1 / spec.scan_period (else 40)
  /// Sensor clock at start-up, in the protocol's tick ([ms] SCIP, [us] CoLa-A): set near
  /// the counter's wrap to test it.
  std::uint64_t clock_start = 0;
  std::size_t max_pending_bytes = 1 << 20;  ///< scans are dropped while more is unsent
};

struct EmulatorStats {
  std::uint64_t connections = 0;  ///< accepted so far
  std::uint64_t scans_sent = 0;   ///< complete scans queued to clients
  std::uint64_t commands = 0;     ///< commands received
  bool feed_ended = false;        ///< the feed returned std::nullopt
  bool client_connected = false;
};

class SensorEmulator {
 public:
  /// `spec` is the geometry announced (SCIP PP) and the beam count served; scans from the
  /// feed are cut or padded (with invalid beams) to spec.beam_count.
  SensorEmulator(const EmulatorOptions& options, const SensorSpec& spec, ScanFeed feed);
  ~SensorEmulator();
  SensorEmulator(const SensorEmulator&) = delete;
  SensorEmulator& operator=(const SensorEmulator&) = delete;

  /// The TCP port on 127.0.0.1.
  int port() const;
  void InjectFault(EmulatorFault fault);
  /// From the next connection on, serve this geometry and feed (e.g. another beam count).
  void ReplaceOnReconnect(const SensorSpec& spec, ScanFeed feed);
  EmulatorStats stats() const;
  /// Stops the thread and closes the sockets (idempotent; the destructor calls it).
  void Stop();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// A feed cycling forever over `scans` (which must not be empty).
ScanFeed CyclingFeed(std::vector<Scan> scans);

/// A synthetic scan of `spec`: a room of walls with a few posts, its ranges shifted by
/// `index` millimetres (so consecutive scans differ) and every 97th beam invalid (NaN).
Scan SyntheticScan(const SensorSpec& spec, std::uint64_t index);

}  // namespace rackdet
