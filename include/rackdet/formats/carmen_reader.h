// CARMEN log reader (plain or gzip): laser records become scans, ODOM records odometry,
// everything else (PARAM, NEFF, SYNC, TRUEPOS, comments) is passed over.
//
//   FLASER n r_1..r_n x y theta odom_x odom_y odom_theta timestamp hostname logger_timestamp
//   RLASER   (same fields as FLASER; the rear laser)
//   RAWLASER1..4 laser_type start_angle fov angular_resolution maximum_range accuracy
//                remission_mode n r_1..r_n m rem_1..rem_m timestamp hostname logger_timestamp
//   ROBOTLASER1..2 (RAWLASER's fields up to the remissions, then laser_x laser_y laser_theta
//                robot_x robot_y robot_theta tv rv forward_safety side_safety turn_axis
//                timestamp hostname logger_timestamp)
//
//   ODOM x y theta tv rv accel timestamp hostname logger_timestamp
//
// Each record type is its own sensor (LogRecord::sensor = "FLASER", "RAWLASER1", ...).
//
// Odometry: an ODOM record is an OdomSample (T_odom_base = x, y, theta; stamp = timestamp,
// the field the laser records are stamped with) in the LogRecord::odom of the next laser
// record read (of the selected type, if one is); ODOM records after the last laser record
// reach no record. The odometry pose inside FLASER/RLASER/ROBOTLASER lines is not read.
//
// Geometry of FLASER/RLASER, which carry none, is what CARMEN's own readers guess
// (carmen_laser_guess_angle_increment): the first beam at -pi/2, 1 deg apart for 180 or 181
// beams, 0.5 deg for 360 or 361, 0.25 deg for 400 or 401, otherwise pi / (n - 1).
//
// No echo: a SICK reports "nothing within range" as its maximum reading, which the logs keep
// as a number (81.83 m in cm mode; 50 m in logs that were clipped). Those become +inf. For
// RAWLASER/ROBOTLASER the record carries maximum_range: a reading >= it is no echo. For
// FLASER/RLASER, CarmenReaderConfig::flaser_max_range, or when it is 0 the reader looks at
// the first laser records: a pile-up of readings at one maximum value below 80 m (at least 5
// readings and 0.1 % of the beams within 1 cm of the maximum) is that log's no-echo value,
// otherwise CARMEN's default maximum_range of 80 m is. Readings <= 0 stay as they are and
// are invalid (range_min is 1 cm).
//
// Contract: one reader per thread. A malformed laser line (too few fields, a field that is
// not a number) or ODOM line (fewer than 8 fields, x, y, theta or timestamp not a number)
// is counted in skipped() with its line in warnings(), never thrown.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rackdet/formats/scan_log.h"

namespace rackdet {

struct CarmenReaderConfig {
  /// [m] no-echo value of FLASER/RLASER records (readings at or above it are no echo);
  /// 0: detect it from the first records (see above).
  double flaser_max_range = 0.0;
  /// Laser records looked at to detect the no-echo value.
  int detect_records = 100;
  /// Only records of this type ("FLASER", "RAWLASER1", ...); empty: all laser records.
  std::string sensor;
};

/// CARMEN's default maximum range of FLASER/RLASER records [m].
inline constexpr double kCarmenDefaultMaxRange = 80.0;
/// range_min given to CARMEN scans [m]: the logs' resolution; a 0 reading is no distance.
inline constexpr double kCarmenRangeMin = 0.01;

class CarmenReader : public ScanSource {
 public:
  /// Throws std::runtime_error if the file cannot be opened.
  explicit CarmenReader(const std::string& path, const CarmenReaderConfig& config = {});
  ~CarmenReader() override;
  CarmenReader(const CarmenReader&) = delete;
  CarmenReader& operator=(const CarmenReader&) = delete;

  using ScanSource::Next;
  std::optional<LogRecord> Next() override;
  /// The record types met so far (those in the first detect_records laser records are
  /// known from construction).
  std::vector<SensorSpec> sensors() const override;
  std::uint64_t skipped() const override;
  const std::string& path() const override;

  /// [m] the FLASER/RLASER no-echo value in use.
  double flaser_max_range() const;
  /// One line per skipped record (the first 100): file, line and reason.
  const std::vector<std::string>& warnings() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// True if `word` names a CARMEN log record (laser or not), e.g. FLASER, ODOM, PARAM.
bool IsCarmenRecordName(const std::string& word);

}  // namespace rackdet
