// Scan logs: the native text recording format (plain or gzip), read streaming, and written.
//
//   rackdet-scanlog 1                                  (first non-comment line)
//   sensor <name> <angle_min_rad> <angle_increment_rad> <beam_count> <range_min_m> <range_max_m> <scan_period_s>
//   scan <stamp_s> <r_1> ... <r_beam_count>            (metres; inf = no echo; nan = invalid)
//   intensity <stamp_s> <i_1> ... <i_beam_count>       (optional, after its scan)
//   truth <stamp_s> <rack_type> <x_m> <y_m> <yaw_rad>  (zero or more after a scan, same stamp)
//   mounting <x_m> <y_m> <yaw_rad>                     (optional header line after `sensor`:
//                                                       T_base_sensor; default 0 0 0)
//   odom <stamp_s> <x_m> <y_m> <yaw_rad>               (optional, between scans: T_odom_base,
//                                                       the base in its odometry frame at the
//                                                       stamp; stamps non-decreasing and in
//                                                       order with the scans', e.g. 50 Hz)
//
// Lines starting with '#' and blank lines are ignored. `truth` is the pose of a rack's frame
// in the sensor frame. A scan's intensity and truth lines follow it directly; the odom lines
// after them belong to the next scan (LogRecord::odom), and those after the last scan to no
// record. Odom values, stamps included, may be nan or inf (the tracker judges them).
#pragma once

#include <cstdint>
#include <iosfwd>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "rackdet/core/types.h"

namespace rackdet {

/// A malformed input: names the file, the line (or record) and what was expected.
class FormatError : public std::runtime_error {
 public:
  FormatError(const std::string& file, std::uint64_t line, const std::string& what)
      : std::runtime_error(file + ":" + std::to_string(line) + ": " + what),
        file_(file), line_(line) {}
  const std::string& file() const { return file_; }
  std::uint64_t line() const { return line_; }

 private:
  std::string file_;
  std::uint64_t line_;
};

/// One scan with what the log says about it.
struct LogRecord {
  std::string sensor;               ///< the sensor (or topic) it came from
  Scan scan;
  std::vector<TruthRack> truth;     ///< ground truth, empty if the log has none
  /// The odometry read since the previous scan, before this one, in file order (a log's
  /// `odom` lines, a bag's nav_msgs/Odometry, a CARMEN log's ODOM): stamps up to this scan's.
  std::vector<OdomSample> odom;
  std::uint64_t line = 0;           ///< line (or record) number of the scan in its file
};

/// A stream of scans from any recording: the native log, a ROS bag, a CARMEN log.
/// Next() returns scans in file order and std::nullopt at the end; a malformed record either
/// throws FormatError (strict sources) or is counted in skipped() and passed over.
class ScanSource {
 public:
  virtual ~ScanSource() = default;
  virtual std::optional<LogRecord> Next() = 0;
  /// The same into *record, whose buffers (the ranges, the truth and odometry lists) are
  /// reused: false at the end (*record is then unspecified). A stream read this way
  /// allocates nothing per scan once they have grown (the native log; the other formats
  /// fill it from Next()).
  virtual bool Next(LogRecord* record) {
    std::optional<LogRecord> next = Next();
    if (!next) return false;
    *record = std::move(*next);
    return true;
  }
  /// Sensors seen so far (the native format declares its one sensor up front).
  virtual std::vector<SensorSpec> sensors() const = 0;
  virtual std::uint64_t skipped() const { return 0; }
  virtual const std::string& path() const = 0;
  /// The comment lines before the first scan (the text after '#' and one blank), e.g. the
  /// simulator's settings; complete once Next() has returned the first scan. Empty for
  /// formats without comments.
  virtual std::vector<std::string> header_comments() const { return {}; }
  /// T_base_sensor as the recording states it (a native log's `mounting` line), known
  /// before the first Next(); nullopt when it does not (the caller's default: 0 0 0, or
  /// the configuration's).
  virtual std::optional<Pose2> mounting() const { return std::nullopt; }
};

/// Opens a native scan log, plain or gzip (detected by content, not by name). Strict:
/// any malformed line throws FormatError with file and line. Throws std::runtime_error if
/// the file cannot be opened. Streaming: the header and sensor line are read (and checked)
/// here, and the line after them (the `mounting` line if there is one, else kept as the
/// lookahead), so sensors() and mounting() are known before the first Next(); each Next()
/// reads the odom lines before its scan line, the scan line, its truth and intensity lines,
/// and one line of lookahead, never more. A truth or intensity stamp must equal its scan's
/// to within 1 us. A `mounting` line anywhere but right after the sensor line, a second one,
/// or an odom line without exactly four numbers is a FormatError.
std::unique_ptr<ScanSource> OpenScanLog(const std::string& path);

/// Parses a native scan log from an already open stream (for tests and pipes).
std::unique_ptr<ScanSource> OpenScanLog(std::unique_ptr<std::istream> in, const std::string& name);

/// Writes the native format; gzip-compressed (level 1: fast enough to record live) when the
/// path ends in ".gz". Precision, to which a write-read round trip is exact: the sensor line
/// and intensities in the shortest form that reads back identically, stamps with 6 decimals
/// (1 us), ranges with 4 (0.1 mm), truth, mounting and odom x, y, yaw with 6; inf and nan
/// literally. Write() throws std::invalid_argument for a scan whose beam count differs from
/// the sensor's or a rack type that is not one word; the constructor for a non-finite
/// mounting. Not thread-safe.
class ScanLogWriter {
 public:
  ScanLogWriter(const std::string& path, const SensorSpec& sensor);
  /// With a `mounting` header line (T_base_sensor) after the sensor line.
  ScanLogWriter(const std::string& path, const SensorSpec& sensor, const Pose2& T_base_sensor);
  ~ScanLogWriter();
  ScanLogWriter(const ScanLogWriter&) = delete;
  ScanLogWriter& operator=(const ScanLogWriter&) = delete;

  void WriteComment(const std::string& text);
  void Write(const Scan& scan, const std::vector<TruthRack>& truth = {});
  /// An `odom` line (stamp with 6 decimals, x, y, yaw with 6). Write them in stamp order
  /// with the scans: those up to a scan's stamp before it.
  void WriteOdometry(const OdomSample& odom);
  /// Flushes and closes; throws std::runtime_error on a write error. Called by the
  /// destructor too (which swallows errors).
  void Close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Opens any supported recording by its content: native scan log (plain or gzip), and,
/// where built in, ROS 1 bags and CARMEN logs. `topic` selects a bag's LaserScan topic
/// (empty: all); `odom_topic` a bag's nav_msgs/Odometry topic (empty: none). Throws
/// std::runtime_error naming the file if the format is not recognized.
std::unique_ptr<ScanSource> OpenAnyScanSource(const std::string& path, const std::string& topic = "",
                                              const std::string& odom_topic = "/odom");

}  // namespace rackdet
