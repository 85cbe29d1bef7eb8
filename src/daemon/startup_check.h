// What start-up checks before it opens the sensor and the socket, in one place, so that
// `rackdetd --check-config` and the daemon's own start (and a SIGHUP reload) refuse the same
// configurations with the same message: the group exists, the input's URI parses fully (a
// replay file opens), the models directory holds the racks and the detector loads. Every
// failure is a configuration error (exit kExitConfig), reported at the offending value's
// file:line:column, or naming the command-line flag that set it.
//
// Contract: free functions of their arguments; nothing is started (the input is made, not
// started; the processor is loaded, not run). They throw StartupError and nothing else.
#pragma once

#include <memory>
#include <stdexcept>
#include <string>

#include "daemon/daemon.h"
#include "daemon/worker.h"
#include "rackdet/config/config.h"
#include "rackdet/sensors/sensor_input.h"

namespace rackdet::daemon {

/// A value a ProcessorFactory cannot use, named by its qualified key ("detector.models_dir",
/// "detector.racks[1]"): the check reports it at that value's place in the file. Anything
/// else a factory throws is reported at detector.models_dir.
class ConfigValueError : public std::runtime_error {
 public:
  ConfigValueError(std::string key, const std::string& reason)
      : std::runtime_error(reason), key_(std::move(key)) {}
  const std::string& key() const { return key_; }

 private:
  std::string key_;
};

/// A configuration start-up refuses. what(): "file:line:column: reason", or "--flag: reason"
/// for a value from the command line, or "key (default): reason" without a file.
class StartupError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// The error for `key` of `config` (its place in the file, or the flag that overrode it).
StartupError ErrorAtKey(const DaemonConfig& config, const CommandLineOverrides& overrides,
                        const std::string& key, const std::string& reason);

/// The checks that need neither factory: output.group names a group.
void CheckConfigFacts(const DaemonConfig& config, const CommandLineOverrides& overrides);
/// The input of `config`, made (its URI parsed, a replay file opened), not started.
std::unique_ptr<SensorInput> MakeCheckedInput(const DaemonConfig& config,
                                              const CommandLineOverrides& overrides,
                                              const InputFactory& make_input, SensorEvents events);
/// The detector of `config`, loaded.
std::unique_ptr<ScanProcessor> MakeCheckedProcessor(const DaemonConfig& config,
                                                    const ProcessorFactory& make_processor);

/// Everything start-up needs from the configuration, checked: what it then starts.
struct StartupParts {
  std::unique_ptr<ScanProcessor> processor;
  std::unique_ptr<SensorInput> input;  ///< not started
};
/// CheckConfigFacts, then the input, then the processor (the slowest).
StartupParts CheckStartup(const DaemonConfig& config, const CommandLineOverrides& overrides,
                          const ProcessorFactory& make_processor, const InputFactory& make_input,
                          SensorEvents events);

/// `rackdetd --check-config FILE` (with any --input/--socket/--log-level given too): loads
/// FILE and runs CheckStartup on it. Prints "FILE: valid (...)" and returns 0, or prints
/// the error to stderr and returns kExitConfig.
int CheckConfigCommand(const std::string& path, const CommandLineOverrides& overrides,
                       const ProcessorFactory& make_processor, const InputFactory& make_input);

}  // namespace rackdet::daemon
