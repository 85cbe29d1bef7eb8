// SIGHUP: re-reads the configuration file and applies what changed without a restart. The
// new configuration is taken whole or not at all: it is loaded and checked as start-up
// checks it (startup_check.h: the group, a new input made, a new detector loaded) before
// anything changes, and any failure keeps the running one (the clients get a "reload"
// status either way, its error at file:line:column). The socket's path is kept until a restart.
//
// Contract: owned by the event loop and called on its thread only, from its signal event
// (never inside an input callback: a new input is handed to the loop through
// `replace_input`, and the loop starts it after the event). Borrows all of Parts, which
// outlive it.
#pragma once

#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "daemon/client_hub.h"
#include "daemon/daemon.h"
#include "daemon/log.h"
#include "daemon/notify.h"
#include "daemon/scan_pipeline.h"
#include "daemon/stats.h"
#include "rackdet/config/config.h"
#include "rackdet/sensors/sensor_input.h"

namespace rackdet::daemon {

class Reloader {
 public:
  struct Parts {
    const DaemonSetup& setup;  ///< config_path, overrides, make_processor
    DaemonConfig& config;      ///< the running configuration, replaced on success
    DaemonStats& stats;
    ClientHub& hub;
    ScanPipeline& pipeline;
    SystemdNotifier& notifier;
    Logger& log;
    /// Makes the input of a configuration, not started (MakeCheckedInput with the loop's
    /// callbacks); throws StartupError with the reason.
    std::function<std::unique_ptr<SensorInput>(const DaemonConfig&)> make_input;
    /// Hands a new input to the loop, which replaces the running one after the event.
    std::function<void(std::unique_ptr<SensorInput>)> replace_input;
    std::function<LiveState()> live;
  };

  explicit Reloader(Parts parts) : p_(std::move(parts)) {}

  void Reload();

 private:
  struct Candidate;
  /// Loads the file and makes what changed; false with the reason when it cannot.
  bool Prepare(Candidate* next, std::string* why) const;
  /// Applies an accepted candidate; the changes, as the log line and the status name them.
  std::vector<std::string> Apply(Candidate&& next);
  void Reject(const std::string& why);

  Parts p_;
};

}  // namespace rackdet::daemon
