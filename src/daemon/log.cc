#include "daemon/log.h"

#include <cerrno>
#include <cstdlib>
#include <cstring>

namespace rackdet::daemon {

namespace {

/// Control characters as "\xNN": a message may quote a sensor's or a client's bytes, and a
/// newline there would start a forged log line (under journald even with its own "<N>"
/// priority).
std::string Printable(const std::string& message) {
  std::string out;
  out.reserve(message.size());
  for (const char c : message) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7F) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", static_cast<unsigned>(u));
      out += buf;
    } else {
      out += c;
    }
  }
  return out;
}

}  // namespace

Logger::Logger(std::FILE* out, LogLevel level, bool journal_prefix)
    : out_(out), level_(level), journal_prefix_(journal_prefix) {}

Logger Logger::ForStderr(LogLevel level) {
  return Logger(stderr, level, std::getenv("JOURNAL_STREAM") != nullptr);
}

void Logger::Log(LogLevel level, const std::string& message) const {
  if (!Enabled(level)) return;
  if (journal_prefix_) {
    // sd-daemon(3) priorities: 3 err, 4 warning, 6 info, 7 debug.
    static constexpr int kPriority[] = {3, 4, 6, 7};
    std::fprintf(out_, "<%d>%s\n", kPriority[static_cast<int>(level)], Printable(message).c_str());
  } else {
    std::fprintf(out_, "rackdetd: %s: %s\n", LogLevelName(level), Printable(message).c_str());
  }
  std::fflush(out_);
}

const char* LogKindName(LogKind kind) {
  switch (kind) {
    case LogKind::kInputError: return "input errors";
    case LogKind::kScanRejected: return "scans not published";
    case LogKind::kTimeBase: return "time base changes";
    case LogKind::kDetectionError: return "detection errors";
    case LogKind::kSensorConnection: return "sensor connection changes";
    case LogKind::kClientRefused: return "refused clients";
    case LogKind::kClientError: return "client errors";
    case LogKind::kClientConnection: return "client connections";
    case LogKind::kSignal: return "signal messages";
    case LogKind::kCount: break;
  }
  return "messages";
}

void Logger::set_rate_limit(int burst, double interval_s) {
  burst_ = burst;
  interval_s_ = interval_s;
}

void Logger::Log(LogKind kind, LogLevel level, const std::string& message, double now) const {
  if (!Enabled(level)) return;
  if (burst_ <= 0) {
    Log(level, message);
    return;
  }
  Window& w = windows_[static_cast<std::size_t>(kind)];
  if (w.active && now - w.start >= interval_s_) CloseWindow(kind, w, now);
  if (!w.active) {
    w = Window{};
    w.active = true;
    w.start = now;
  }
  if (w.written < burst_) {
    ++w.written;
    Log(level, message);
  } else {
    ++w.suppressed;
    w.level = level;
  }
}

void Logger::FlushSuppressed(double now, bool force) const {
  for (std::size_t k = 0; k < windows_.size(); ++k) {
    Window& w = windows_[k];
    if (w.active && (force || now - w.start >= interval_s_)) {
      CloseWindow(static_cast<LogKind>(k), w, now);
    }
  }
}

void Logger::CloseWindow(LogKind kind, Window& w, double now) const {
  if (w.suppressed > 0) {
    Log(w.level, std::string(LogKindName(kind)) + ": suppressed " + std::to_string(w.suppressed) +
                     " similar messages in " + Fixed(now - w.start) + " s (more than [log] burst " +
                     std::to_string(burst_) + " per interval_s " + Fixed(interval_s_) + " s)");
  }
  w = Window{};
}

std::string Errno(const std::string& what) { return what + ": " + std::strerror(errno); }

std::string Fixed(double v, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  return buf;
}

}  // namespace rackdet::daemon
