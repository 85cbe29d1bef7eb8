// rackdetd's event loop: one epoll loop over a timerfd, a signalfd, the sensor connection,
// the listening UNIX socket, the clients and the detection worker's eventfd. Nothing on the
// loop blocks; detection runs on the worker and the newest scan wins. The loop and its parts
// (client hub, scan pipeline, request handler, reload, counters) are in event_loop.h.
//
// Contract: RunDaemon() owns the calling thread until shutdown. It must be called before any
// other thread exists that could take SIGTERM/SIGHUP (it blocks them for signalfd; threads it
// starts inherit the mask).
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "daemon/log.h"
#include "daemon/worker.h"
#include "rackdet/config/config.h"
#include "rackdet/sensors/sensor_input.h"

namespace rackdet::daemon {

/// Builds the processor for a configuration (models, racks, stage parameters, threads);
/// throws std::exception with the reason when it cannot.
using ProcessorFactory = std::function<std::unique_ptr<ScanProcessor>(const DaemonConfig&)>;
/// Makes the sensor input for a URI (MakeSensorInput, or a fake in tests); throws
/// std::invalid_argument for a bad URI.
using InputFactory =
    std::function<std::unique_ptr<SensorInput>(const std::string& uri, const SensorInputOptions&, SensorEvents)>;

/// Command-line flags that win over the file, also after a SIGHUP reload.
struct CommandLineOverrides {
  std::optional<std::string> input;
  std::optional<std::string> socket;
  std::optional<LogLevel> log_level;
};
void ApplyOverrides(const CommandLineOverrides& overrides, DaemonConfig* config);

struct DaemonSetup {
  DaemonConfig config;          ///< overrides already applied
  std::string config_path;      ///< reloaded on SIGHUP; empty: SIGHUP only logs
  CommandLineOverrides overrides;
  ProcessorFactory make_processor;
  InputFactory make_input;
  std::string version = "unknown";
};

/// Exit codes: 0 clean stop, 1 runtime failure (socket busy, models missing), 78
/// (EX_CONFIG) bad configuration; the unit file does not restart on 78.
inline constexpr int kExitConfig = 78;

/// Runs until SIGTERM/SIGINT (or the end of a replay with input.exit_on_end).
int RunDaemon(DaemonSetup setup, Logger& log);

/// The rackdetd command line: --config, --input, --socket, --log-level, --check-config,
/// --version, --help. Returns the exit code (2 for a usage error). `version` is the one the
/// hello message carries; --version adds `revision` (the git commit) when it is not empty.
int DaemonMain(int argc, char** argv, const ProcessorFactory& make_processor,
               const InputFactory& make_input, const std::string& version,
               const std::string& revision = "");

}  // namespace rackdet::daemon
