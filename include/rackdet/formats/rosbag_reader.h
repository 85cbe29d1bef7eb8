// ROS 1 bag (format 2.0) reader for sensor_msgs/LaserScan messages, with the odometry of
// one nav_msgs/Odometry topic.
//
// A bag is a sequence of records, each a length-prefixed header of `name=value` fields
// (op: 0x03 bag header, 0x05 chunk, 0x07 connection, 0x02 message data, 0x04 index data,
// 0x06 chunk info) followed by length-prefixed data. Messages live inside chunks, which are
// stored uncompressed, bz2 or lz4 (LZ4 frame format). The reader goes through the bag's
// index (bag header -> index_pos -> connection and chunk info records -> the index data
// records after each chunk), which gives messages in time order; when the index is missing
// (a bag that was never closed) or inconsistent, it reads the records sequentially, in
// file order, and says why in note().
//
// Every LaserScan topic is its own sensor (LogRecord::sensor = topic). A connection is
// decoded only if its definition is the LaserScan we know: type sensor_msgs/LaserScan with
// md5sum kLaserScanMd5 (or, for a wildcard md5sum, the same field list in its
// message_definition). Ranges are kept as recorded: a Hokuyo error code (a range below
// range_min) stays an invalid beam, Scan::IsValid() excludes it.
//
// LogRecord::line is the scan's 1-based message number in reading order.
//
// Odometry: the nav_msgs/Odometry messages of RosbagReaderConfig::odom_topic (md5sum
// kOdometryMd5, or a wildcard with the same definition, checked as for LaserScan) become
// OdomSample (header.stamp, or the record's time if that is 0 as for scans;
// pose.pose.position x, y; the yaw of pose.pose.orientation; covariances and twist are not
// read), in the LogRecord::odom of the next scan in reading order (time order through the
// index); those after the last scan reach no record. A bag without that topic gives no
// odometry and no error; an odom topic of another type or definition is said once in
// warnings() (its messages are skipped and counted, a malformed one too).
//
// Contract: one reader per thread; Next() is not thread-safe. Malformed records (a message
// that does not decode, a chunk that does not decompress, a record cut off by a truncated
// file) are passed over and counted in skipped(), with a reason in warnings(); messages of a
// LaserScan connection whose definition differs count as skipped too. A file that is not a
// bag or whose bag header is unreadable throws at construction, and so does, when the
// index is read, a requested topic that is absent, not a LaserScan or of another
// definition. Read sequentially, the topics are only known as they come: a requested topic
// that never came throws from the Next() that ends the file.
#pragma once

#include <cstddef>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rackdet/formats/scan_log.h"

namespace rackdet {

/// md5sum of sensor_msgs/LaserScan as ROS computes it from the message definition.
inline constexpr const char* kLaserScanMd5 = "90c7ef2dc6895d81024acba2ac42f369";
inline constexpr const char* kLaserScanType = "sensor_msgs/LaserScan";
/// md5sum of nav_msgs/Odometry (from its definition, as ROS computes it).
inline constexpr const char* kOdometryMd5 = "cd5e73d190d741a2f92e81eda573aca7";
inline constexpr const char* kOdometryType = "nav_msgs/Odometry";

struct RosbagReaderConfig {
  std::string topic;      ///< the LaserScan topic to read; empty: every LaserScan topic
  std::string odom_topic = "/odom";  ///< the nav_msgs/Odometry topic to read; empty: none
  bool use_index = true;  ///< false: always read sequentially (file order)
};

/// One connection (topic, type) the bag declares.
struct BagConnection {
  std::uint32_t id = 0;
  std::string topic;
  std::string type;
  std::string md5sum;
  bool laser_scan = false;  ///< a LaserScan whose definition matches ours
  bool odometry = false;    ///< a nav_msgs/Odometry whose definition matches ours
  std::string rejected;     ///< why a LaserScan or Odometry connection is not decoded
};

class RosbagReader : public ScanSource {
 public:
  /// Throws FormatError (file, byte offset, reason) for an unreadable bag header, and
  /// std::runtime_error for a missing file or a requested topic that is not a readable
  /// LaserScan topic of the bag (the message lists the bag's LaserScan topics).
  explicit RosbagReader(const std::string& path, const RosbagReaderConfig& config = {});
  ~RosbagReader() override;
  RosbagReader(const RosbagReader&) = delete;
  RosbagReader& operator=(const RosbagReader&) = delete;

  using ScanSource::Next;
  std::optional<LogRecord> Next() override;
  /// Through the index: every selected topic, known from construction (geometry from each
  /// topic's first message). Sequential: the topics met so far.
  std::vector<SensorSpec> sensors() const override;
  std::uint64_t skipped() const override;
  const std::string& path() const override;

  /// True if messages come through the bag's index (time order).
  bool indexed() const;
  /// Why the index was not used (empty when it was).
  const std::string& note() const;
  /// Connections known so far (all of them when indexed).
  std::vector<BagConnection> connections() const;
  /// One line per skipped record (the first 100), with its byte offset and the reason.
  const std::vector<std::string>& warnings() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

/// Decodes a serialized sensor_msgs/LaserScan (ROS 1 serialization, little-endian).
/// Returns std::nullopt if the bytes do not hold exactly one LaserScan. `frame_id`, if
/// given, receives the header's frame. The stamp is header.stamp.
std::optional<Scan> DecodeLaserScan(const std::uint8_t* data, std::size_t size,
                                    std::string* frame_id = nullptr);

/// True if `definition` (a connection's message_definition text) declares the
/// sensor_msgs/LaserScan fields in order: comments, blank lines, constants and the
/// embedded dependency definitions after "===" are ignored.
bool IsLaserScanDefinition(const std::string& definition);

/// Decodes a serialized nav_msgs/Odometry (ROS 1 serialization, little-endian): header
/// stamp, pose.pose.position x, y and the yaw of pose.pose.orientation (any quaternion, not
/// necessarily normalized; values as they are, nan included). Returns std::nullopt if the
/// bytes do not hold exactly one Odometry. `frame_id`, if given, receives the header's frame.
std::optional<OdomSample> DecodeOdometry(const std::uint8_t* data, std::size_t size,
                                         std::string* frame_id = nullptr);

/// True if `definition` declares nav_msgs/Odometry's fields in order (header,
/// child_frame_id, pose, twist), and the embedded definitions it carries of Header,
/// PoseWithCovariance, Pose, Point, Quaternion, TwistWithCovariance, Twist and Vector3 are
/// the ones decoded; as for LaserScan, comments and constants are ignored.
bool IsOdometryDefinition(const std::string& definition);

}  // namespace rackdet
