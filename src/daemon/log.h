// Levelled logging to stderr for the daemon (journald adds time and unit). Under systemd
// (JOURNAL_STREAM set) each line starts with the sd-daemon priority prefix "<N>" so that
// journald files it at the right level; on a terminal it reads "rackdetd: warning: ...".
//
// Contract: used from the loop's thread only (the worker reports through the loop).
#pragma once

#include <cstdint>
#include <cstdio>
#include <string>

#include "rackdet/config/config.h"

namespace rackdet::daemon {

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

 private:
  std::FILE* out_;
  LogLevel level_;
  bool journal_prefix_;
};

/// Folds a message that repeats (a sensor sending garbage at 40 Hz) into one line now and
/// one summary line per `interval_s` with the count: "... (repeated 312 times in 10.0 s)".
class RepeatedLog {
 public:
  explicit RepeatedLog(double interval_s = 10.0) : interval_s_(interval_s) {}

  /// Logs the first occurrence at once; later ones are counted until Flush() is due.
  void Report(const Logger& log, LogLevel level, const std::string& message, double now);
  /// Called periodically: writes the pending count once the interval has passed.
  void Flush(const Logger& log, double now, bool force = false);
  std::uint64_t total() const { return total_; }

 private:
  double interval_s_;
  std::string last_;
  LogLevel level_ = LogLevel::kWarning;
  std::uint64_t pending_ = 0;  ///< occurrences not logged yet
  double window_start_ = 0.0;
  bool active_ = false;
  std::uint64_t total_ = 0;
};

/// "what: strerror(errno)". Call it right after the failing call, before anything else can
/// change errno.
std::string Errno(const std::string& what);

/// `v` with `digits` decimals ("%.*f"), for numbers in log lines.
std::string Fixed(double v, int digits = 1);

}  // namespace rackdet::daemon
