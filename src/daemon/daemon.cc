#include "daemon/daemon.h"

#include "daemon/event_loop.h"

namespace rackdet::daemon {

void ApplyOverrides(const CommandLineOverrides& o, DaemonConfig* config) {
  if (o.input) config->input.uri = *o.input;
  if (o.socket) config->output.socket = *o.socket;
  if (o.log_level) config->log.level = *o.log_level;
}

int RunDaemon(DaemonSetup setup, Logger& log) {
  EventLoop loop(std::move(setup), log);
  return loop.Run();
}

}  // namespace rackdet::daemon
