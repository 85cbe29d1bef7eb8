// The daemon's configuration: one TOML file (config/rackdetd.toml documents every key),
// parsed and validated in one place at start-up and on SIGHUP. Defaults live in the structs.
// The [detector] tables set DetectorConfig through detector_params.h, as the CLI's flags do.
//
// Contract: ParseDaemonConfig / LoadDaemonConfig are pure functions of their input; any
// unknown key, wrong type or impossible value throws ConfigError naming file:line:column.
#pragma once

#include <cstddef>
#include <cstdint>
#include <map>
#include <optional>
#include <set>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/detector.h"
#include "rackdet/sensors/sensor_input.h"
#include "rackdet/track/tracker.h"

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

/// [detector] and its stage tables [detector.raster], [detector.matcher], ...
struct DetectorSection {
  std::string models_dir = "models";  ///< relative in a file: against the file's directory
  std::vector<std::string> racks;     ///< rack types to detect; empty: every model found
  /// Detection worker threads (the ThreadPool size). The i.MX6Q has four cores; results do
  /// not depend on the number.
  int threads = 4;
  /// `method` and every stage parameter (detector_params.h lists them with their keys,
  /// units and limits); what a file leaves out keeps the structs' defaults.
  DetectorConfig config;
};

/// Same models, racks, threads and parameters: a
/// reload with an equal section needs no new detector.
bool operator==(const DetectorSection& a, const DetectorSection& b);
inline bool operator!=(const DetectorSection& a, const DetectorSection& b) { return !(a == b); }

constexpr int kMaxDetectorThreads = 64;
/// detector.threads (and `rackdet --threads`): an empty string or the reason.
std::string CheckDetectorThreads(std::int64_t threads);
/// detector.racks (and `rackdet --racks`): an empty string, or the reason for the first
/// bad name (empty, listed twice), whose index goes to *bad.
std::string CheckRackNames(const std::vector<std::string>& racks, std::size_t* bad = nullptr);

/// [mounting]: where the sensor sits on the robot.
struct MountingConfig {
  Pose2 T_base_sensor;  ///< x, y [m], yaw [rad]
};

/// [tracking]: the tracker (rackdet/track/tracker.h) between the detector and the clients.
/// Off by default: the detection messages are then the detector's alone, as before.
struct TrackingSection {
  bool enabled = false;
  /// Every other key of the table, under the field's own name; odom_max_age is the age
  /// after which odometry is stale.
  TrackingConfig config;
};
/// Same switch and parameters: a reload with an equal section keeps the tracker.
bool operator==(const TrackingSection& a, const TrackingSection& b);
inline bool operator!=(const TrackingSection& a, const TrackingSection& b) { return !(a == b); }

/// [sensor]: the sensor's range noise, sigma(r) = sqrt(sigma^2 + (sigma_rel * r)^2), as the
/// simulator draws it (two independent Gaussians). The detector's range fit weighs the beams
/// with it and reports its covariance under it (DetectorConfig::range_fit.noise is set from
/// here); `rackdet eval --config FILE` takes it for the Cramér-Rao bound of recordings that do
/// not carry the simulator's noise line (real sensors). README ("Accuracy and speed") says
/// how to measure it.
struct SensorNoiseConfig {
  double sigma = 0.010;      ///< [m] constant part, >= 0
  double sigma_rel = 0.002;  ///< [-] per metre of range, >= 0; not both 0
};

enum class LogLevel { kError = 0, kWarning = 1, kInfo = 2, kDebug = 3 };

/// [log]
struct LogConfig {
  LogLevel level = LogLevel::kInfo;
  /// Rate limit of each kind of message (as journald's RateLimitBurst=): the first `burst`
  /// of a kind per `interval_s` are written, then one summary with the count suppressed.
  /// 0: no limit.
  int burst = 10;
  double interval_s = 30.0;  ///< [s]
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

/// A position in a configuration file: 1-based line and column (0: not at one place).
struct SourcePlace {
  int line = 0;
  int column = 0;
};

/// Where a configuration came from, for the checks made after parsing (start-up's: the
/// models directory, the group, the input) to report the value's file:line:column.
struct ConfigOrigin {
  std::string file;  ///< the file read; empty: none (the defaults)
  /// Where each key the file sets has its value ("input.uri"; an array's elements as
  /// "detector.racks[1]"), and each table its header ("detector").
  std::map<std::string, SourcePlace> places;

  /// A ConfigError at `key`'s value. A key the file does not set is reported at the
  /// nearest enclosing table the file has, else at 0:0.
  ConfigError ErrorAt(const std::string& key, const std::string& reason) const;
};

struct DaemonConfig {
  InputConfig input;
  OutputConfig output;
  DetectorSection detector;
  MountingConfig mounting;
  TrackingSection tracking;
  SensorNoiseConfig sensor;
  LogConfig log;
  ConfigOrigin origin;  ///< set by ParseDaemonConfig; not a setting
};

/// Parses TOML text. `source` names it in errors; relative paths (models_dir, a replay
/// URI's path) are resolved against `base_dir` (empty: left as they are). The qualified
/// keys the text sets ("detector.threads", "detector.raster.resolution") go to *keys_set.
DaemonConfig ParseDaemonConfig(std::string_view toml_text, const std::string& source,
                               const std::string& base_dir = "",
                               std::set<std::string>* keys_set = nullptr);

/// Reads and parses a file; relative paths resolve against the file's directory.
DaemonConfig LoadDaemonConfig(const std::string& path, std::set<std::string>* keys_set = nullptr);


std::optional<LogLevel> ParseLogLevel(std::string_view name);  ///< "error" ... "debug"
const char* LogLevelName(LogLevel level);

}  // namespace rackdet
