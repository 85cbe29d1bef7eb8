// The JSON Lines of `rackdet replay`, written and read back. One object per scan, in input
// order (the contract other tools are written against):
//   {"stamp": s, "source": "LOG", "scan": i,
//    "detections": [{"rack": "rack-a", "x": m, "y": m, "yaw": rad, "score": n, ...}]}
// and with --track, after "detections":
//    "tracks": [{"id", "rack", "x", "y", "yaw", "state", "legs",
//                "cov": [xx, xy, xyaw, yy, yyaw, yawyaw], "age_s"}]
// Poses are T_sensor_rack, in the sensor frame (the frame of the logs' truth lines); a
// track's is the filtered pose at the scan's stamp.
// `rackdet regress` keeps its golden files in this form: a golden file is what `rackdet
// replay` prints for the same logs.
#pragma once

#include <cstddef>
#include <cstdint>
#include <iosfwd>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "cli/detector_options.h"
#include "rackdet/track/tracker.h"

namespace rackdet::cli {

/// Runs the detector `flags` set up over each scan of each log (any recording
/// OpenAnyScanSource reads, `topic` and `odom_topic` as there) and writes one line per scan to
/// `out`. Returns the number of malformed records the readers skipped. Throws as MakeDetectorSetup,
/// LoadDetector and OpenAnyScanSource do.
std::uint64_t WriteReplay(const std::vector<std::string>& logs, const std::string& topic,
                          const std::string& odom_topic, const DetectorFlags& flags,
                          std::ostream& out);

/// Tracking in a replay: the tracker (rackdet/track/tracker.h) fed with each log's odometry,
/// a new tracker for each log.
struct ReplayTracking {
  bool enabled = false;
  TrackingConfig config;
  /// T_base_sensor; nullopt: the log's `mounting` line, else 0 0 0.
  std::optional<Pose2> mounting;
  std::string target;  ///< a rack type to track alone, as set_target does; empty: every rack
  /// with `target`: set_target's prior, T_sensor_rack at each log's first scan, with
  /// set_target's default radius and yaw window (SearchHint's)
  std::optional<Pose2> prior;
};

/// WriteReplay with tracking: with `tracking.enabled` each line has a "tracks" array and
/// "detections" are those of the tracker's searches (the full detector's while nothing is
/// tracked, the windows' around the tracks otherwise).
std::uint64_t WriteReplay(const std::vector<std::string>& logs, const std::string& topic,
                          const std::string& odom_topic, const DetectorFlags& flags,
                          const ReplayTracking& tracking, std::ostream& out);

/// One detection as `rackdet regress` compares it; the other fields are the detector's
/// diagnostics and are not read.
struct ReplayDetection {
  std::string rack;
  double x = 0.0;    ///< [m] T_sensor_rack
  double y = 0.0;    ///< [m]
  double yaw = 0.0;  ///< [rad]
};

struct ReplayScan {
  std::string source;       ///< "source": the log's path as it was given to replay
  std::string log;          ///< the file name of `source` (no directory)
  std::uint64_t index = 0;  ///< "scan": the scan's index in its log, from 0
  double stamp = 0.0;       ///< [s]
  std::vector<ReplayDetection> detections;
  std::size_t line = 0;  ///< the line it was read from, from 1
};

/// A line that is not a replay object. what() is "NAME:LINE: reason".
struct ReplayFormatError : std::runtime_error {
  using std::runtime_error::runtime_error;
};

/// Reads every line of `in` (`name` is the file's name for errors). Blank lines are
/// skipped; any other line must be an object with "stamp" (a number), "source" (a string),
/// "scan" (an integer >= 0) and "detections" (an array of objects with "rack", "x", "y",
/// "yaw"); other members are ignored. Throws ReplayFormatError for the first line that is
/// not.
std::vector<ReplayScan> ReadReplay(std::istream& in, const std::string& name);

}  // namespace rackdet::cli
