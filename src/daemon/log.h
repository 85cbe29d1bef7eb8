// Levelled logging to stderr for the daemon (journald adds time and unit). Under systemd
// (JOURNAL_STREAM set) each line starts with the sd-daemon priority prefix "<N>" so that
// journald files it at the right level; on a terminal it reads "rackdetd: warning: ...".
//
// Messages that an outside party can make repeat without bound (a sensor sending garbage, a
// client looping connect()) are logged by kind and rate-limited per kind, as journald limits
// a unit: the first `burst` of a kind in an interval are written, the rest only counted, and
// one summary line per interval gives the count ("refused clients: suppressed 4731 similar
// messages in 30.0 s"). Kinds are limited independently; other messages are never limited.
//
// Contract: used from the loop's thread only (the worker reports through the loop). The
// rate-limit state is mutable behind const methods: writing a line changes nothing else.
#pragma once

#include <array>
#include <cstdint>
#include <cstdio>
#include <string>

#include "rackdet/config/config.h"

namespace rackdet::daemon {

/// The kinds of message that are rate-limited, each on its own.
enum class LogKind {
  kInputError,        ///< the input's garbage, bad checksums, malformed records
  kScanRejected,      ///< scans not published: malformed, stamps going back
  kTimeBase,          ///< the input's stamps stepped back: a new time base taken
  kDetectionError,    ///< the detector failed on a scan
  kSensorConnection,  ///< the sensor connected or was lost (a flapping sensor)
  kClientRefused,     ///< connections refused: too many clients, shutting down
  kClientError,       ///< accept() and client set-up failures
  kClientConnection,  ///< clients connecting and leaving (debug)
  kSignal,            ///< SIGUSR1's status line, SIGUSR2 (a signal storm)
  kCount
};
/// Its name in the summary lines, e.g. "refused clients".
const char* LogKindName(LogKind kind);

class Logger {
 public:
  /// `journal_prefix`: write "<N>" priority prefixes (see above).
  Logger(std::FILE* out, LogLevel level, bool journal_prefix);
  /// A logger for the process: stderr, prefixes when JOURNAL_STREAM is set.
  static Logger ForStderr(LogLevel level);

  void set_level(LogLevel level) { level_ = level; }
  LogLevel level() const { return level_; }
  bool Enabled(LogLevel level) const { return level <= level_; }

  void Log(LogLevel level, const std::string& message) const;
  void Error(const std::string& m) const { Log(LogLevel::kError, m); }
  void Warning(const std::string& m) const { Log(LogLevel::kWarning, m); }
  void Info(const std::string& m) const { Log(LogLevel::kInfo, m); }
  void Debug(const std::string& m) const { Log(LogLevel::kDebug, m); }

  /// [log] burst and interval_s (burst 0: no limit). Applies from the next interval.
  void set_rate_limit(int burst, double interval_s);
  /// A message of `kind` at `now` [s] (CLOCK_MONOTONIC): written if fewer than `burst` of
  /// its kind were in the current interval, else counted for the summary. A message below
  /// the level is neither written nor counted.
  void Log(LogKind kind, LogLevel level, const std::string& message, double now) const;
  /// Periodic: the summary of each kind whose interval has ended with messages suppressed.
  /// `force` (at exit): of every kind with messages suppressed, ended or not.
  void FlushSuppressed(double now, bool force = false) const;

 private:
  /// One kind's current interval.
  struct Window {
    bool active = false;
    double start = 0.0;  ///< [s]
    int written = 0;
    std::uint64_t suppressed = 0;
    LogLevel level = LogLevel::kWarning;  ///< of the last message suppressed
  };
  void CloseWindow(LogKind kind, Window& w, double now) const;

  std::FILE* out_;
  LogLevel level_;
  bool journal_prefix_;
  int burst_ = LogConfig{}.burst;
  double interval_s_ = LogConfig{}.interval_s;
  mutable std::array<Window, static_cast<std::size_t>(LogKind::kCount)> windows_{};
};

/// "what: strerror(errno)". Call it right after the failing call, before anything else can
/// change errno.
std::string Errno(const std::string& what);

/// `v` with `digits` decimals ("%.*f"), for numbers in log lines.
std::string Fixed(double v, int digits = 1);

}  // namespace rackdet::daemon
