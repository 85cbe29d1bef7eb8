// systemd service notification (sd_notify(3)): READY=1, STATUS=..., WATCHDOG=1, STOPPING=1.
// Without NOTIFY_SOCKET (not run by systemd) or without libsystemd every call is a no-op.
//
// Contract: loop thread only. The watchdog is pinged from the loop itself, so a stalled
// loop stops the pings and systemd restarts the service.
#pragma once

#include <cstdint>
#include <string>

namespace rackdet::daemon {

class SystemdNotifier {
 public:
  SystemdNotifier();

  bool active() const { return active_; }
  /// [s] WatchdogSec as systemd passed it (WATCHDOG_USEC), 0 when the watchdog is off.
  double watchdog_interval_s() const { return watchdog_s_; }

  void Ready(const std::string& status);
  void Status(const std::string& status);
  void Reloading();
  void Stopping();
  /// Pings if half the watchdog interval has passed since the last ping. `now` monotonic [s].
  void MaybeWatchdog(double now);

 private:
  void Send(const std::string& state);

  bool active_ = false;
  double watchdog_s_ = 0.0;
  double last_ping_ = -1e300;
};

}  // namespace rackdet::daemon
