// The daemon's configuration: one TOML file (config/rackdetd.toml documents every key),
// parsed and validated in one place at start-up and on SIGHUP. Defaults live in the structs.
//
// Contract: ParseDaemonConfig / LoadDaemonConfig are pure functions of their input; any
// unknown key, wrong type or impossible value throws ConfigError naming file:line:column.
#pragma once

#include <cstdint>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/detector.h"
#include "rackdet/sensors/sensor_input.h"

namespace rackdet {

/// [input]
struct InputConfig {
  /// replay:PATH[?rate=R][&loop=1], scip2://HOST:PORT or cola-a://HOST:PORT. A relative
  /// replay PATH in a file is resolved against the file's directory.
  std::string uri;
  SensorInputOptions options;  ///< reconnect_min_s, reconnect_max_s, stale_timeout_s, connect_timeout_s
  bool exit_on_end = false;    ///< a non-looping replay that ends stops the daemon (exit 0)
};

/// [output]
struct OutputConfig {
  std::string socket = "/run/rackdet/rackdetd.sock";  ///< UNIX stream socket path
  std::uint32_t mode = 0660;     ///< permission bits of the socket file
  std::string group;             ///< group owning the socket; empty: the daemon's own
  int client_queue = 256;        ///< [messages] per-client queue; oldest dropped beyond
  int max_clients = 64;          ///< further connections are refused (closed at once)
  int max_request_bytes = 65536; ///< [bytes] longest request line; longer: error, discarded
  double status_interval_s = 5.0;  ///< [s] period of the "counters" status message; 0: never
};

/// [detector.raster], [detector.matcher], ...: stage parameters. Unset values keep the
/// detector's own defaults (DetectorConfig); the daemon maps set ones onto it.
struct DetectorStageParams {
  std::optional<double> raster_resolution;  ///< [m] raster cell size (eq. 4)
  std::optional<double> heading_step_deg;   ///< [deg] template rotation step (eq. 5)
};

/// [detector]
struct DetectorSection {
  std::string models_dir = "models";  ///< relative in a file: against the file's directory
  std::vector<std::string> racks;     ///< rack types to detect; empty: every model found
  int threads = 1;                    ///< detection worker threads (the ThreadPool size)
  DetectorStageParams stages;
};

/// [mounting]: where the sensor sits on the robot.
struct MountingConfig {
  Pose2 T_base_sensor;  ///< x, y [m], yaw [rad]
};

enum class LogLevel { kError = 0, kWarning = 1, kInfo = 2, kDebug = 3 };

/// [log]
struct LogConfig {
  LogLevel level = LogLevel::kInfo;
};

struct DaemonConfig {
  InputConfig input;
  OutputConfig output;
  DetectorSection detector;
  MountingConfig mounting;
  LogConfig log;
};

/// A configuration error at a place in a file. what() is "file:line:column: reason" (line
/// and column are 1-based; 0 when the error is not at one place, e.g. a missing file).
class ConfigError : public std::runtime_error {
 public:
  ConfigError(const std::string& file, int line, int column, const std::string& reason);
  const std::string& file() const { return file_; }
  int line() const { return line_; }
  int column() const { return column_; }
  const std::string& reason() const { return reason_; }

 private:
  std::string file_;
  int line_, column_;
  std::string reason_;
};

/// Parses TOML text. `source` names it in errors; relative paths (models_dir, a replay
/// URI's path) are resolved against `base_dir` (empty: left as they are).
DaemonConfig ParseDaemonConfig(std::string_view toml_text, const std::string& source,
                               const std::string& base_dir = "");

/// Reads and parses a file; relative paths resolve against the file's directory.
DaemonConfig LoadDaemonConfig(const std::string& path);

/// The detector's configuration from a config file's [detector] stage parameters: the
/// defaults of DetectorConfig with the values the file sets.
DetectorConfig MakeDetectorConfig(const DetectorStageParams& params);

std::optional<LogLevel> ParseLogLevel(std::string_view name);  ///< "error" ... "debug"
const char* LogLevelName(LogLevel level);

}  // namespace rackdet
