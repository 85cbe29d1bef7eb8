#include "daemon/notify.h"

#include <cstdlib>

#ifdef RACKDET_HAVE_SYSTEMD
#include <systemd/sd-daemon.h>
#endif

namespace rackdet::daemon {

SystemdNotifier::SystemdNotifier() {
#ifdef RACKDET_HAVE_SYSTEMD
  active_ = std::getenv("NOTIFY_SOCKET") != nullptr;
  std::uint64_t usec = 0;
  // unset_environment = 0: the variables stay for a re-exec; they are not passed to children.
  if (sd_watchdog_enabled(0, &usec) > 0) watchdog_s_ = static_cast<double>(usec) * 1e-6;
#endif
}

void SystemdNotifier::Send(const std::string& state) {
#ifdef RACKDET_HAVE_SYSTEMD
  if (active_) sd_notify(0, state.c_str());
#else
  (void)state;
#endif
}

void SystemdNotifier::Ready(const std::string& status) { Send("READY=1\nSTATUS=" + status); }
void SystemdNotifier::Status(const std::string& status) { Send("STATUS=" + status); }
void SystemdNotifier::Reloading() { Send("RELOADING=1"); }
void SystemdNotifier::Stopping() { Send("STOPPING=1"); }

void SystemdNotifier::MaybeWatchdog(double now) {
  if (watchdog_s_ <= 0.0 || now - last_ping_ < watchdog_s_ / 2.0) return;
  last_ping_ = now;
  Send("WATCHDOG=1");
}

}  // namespace rackdet::daemon
