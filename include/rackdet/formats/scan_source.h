// Which recording a file holds, told by its content (never by its name). OpenAnyScanSource
// (declared in scan_log.h) opens the reader this names.
#pragma once

#include <string>

namespace rackdet {

enum class ScanFormat {
  kUnknown,
  kNative,  ///< rackdet-scanlog, plain or gzip
  kRosbag,  ///< ROS 1 bag v2.0
  kCarmen,  ///< CARMEN log, plain or gzip
};

/// "rackdet-scanlog", "ROS bag", "CARMEN log" or "unknown".
const char* ScanFormatName(ScanFormat format);

/// Reads the start of the file (decompressed if it is gzip) and tells its format:
///   "#ROSBAG V2.0\n"                                -> kRosbag
///   first line that is neither blank nor a '#' comment:
///     "rackdet-scanlog ..."                         -> kNative
///     a CARMEN record name (FLASER, ODOM, PARAM...) -> kCarmen
///   only comments, one of them CARMEN's "message formats defined" -> kCarmen
/// `detail`, if given, says why a file is kUnknown (empty, binary, an unsupported bag
/// version, a gzip-compressed bag...). Throws std::runtime_error if the file cannot be read.
ScanFormat DetectScanFormat(const std::string& path, std::string* detail = nullptr);

}  // namespace rackdet
