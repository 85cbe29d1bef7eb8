// SCIP 2.0, the command protocol of Hokuyo URG/UTM/UST range finders: a pure decoder and
// encoder (bytes in, replies and scans out; no sockets, no clocks).
//
// Wire format. A command is one line ending in LF. Its reply echoes the command line, then
// a status line (two characters and a checksum: "00P" is ok, "99b" marks streamed MD data),
// then data lines, each ending with a one-character checksum, and ends with an empty line.
// The checksum of a payload is (sum of its bytes & 0x3F) + 0x30. In "KEY:value;" lines of
// VV/PP the checksum covers the bytes before the ';' (the captured URG-04LX replies do so;
// the decoder also accepts a sum that includes the ';', which some firmware sends).
//
// Values are 6 bits per character, offset 0x30, most significant first: ranges in 3
// characters (MD/GD "3-character encoding"), the timestamp in 4 ([ms], wraps at 2^24).
// MD data is cut into lines of 64 characters; a value may straddle two lines.
//
// Geometry (PP): step s points at (s - AFRT) * 2*pi / ARES, counter-clockwise, AFRT ahead.
// Ranges are millimetres; values below DMIN are error codes, not distances. ToScan keeps
// them as their raw value in metres, below Scan::range_min, so Scan::IsValid rejects them
// and the code stays visible to anyone who looks (as ROS's LaserScan does).
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/sensors/decode_result.h"

namespace rackdet::scip2 {

constexpr int kDefaultPort = 10940;
constexpr std::uint32_t kTimestampModulus = 1u << 24;  ///< [ms] the 4-character stamp wraps here
constexpr std::size_t kDataLineChars = 64;             ///< MD/GD data characters per line

/// (sum of bytes & 0x3F) + 0x30.
char Checksum(std::string_view payload);

/// Decodes a value of 1..5 characters; fails on a character outside 0x30..0x6F.
DecodeResult<std::uint32_t> DecodeValue(std::string_view chars);
/// Encodes `value` in `width` characters (6 bits each; higher bits are dropped).
std::string EncodeValue(std::uint32_t value, int width);

/// One complete reply, checksums verified and stripped.
struct Reply {
  std::string echo;                ///< the command line as echoed, without LF
  std::string status;              ///< two characters: "00" ok, "99" streamed data, else an error
  std::vector<std::string> lines;  ///< data lines without their checksum character
};

/// What a chunk of bytes completed.
struct ParseResult {
  std::vector<Reply> replies;
  std::vector<std::string> errors;  ///< one per dropped reply or skipped garbage
};

/// Splits a byte stream into replies. Incremental: bytes may arrive in any pieces. A reply
/// with a bad line (checksum, overlong, non-ASCII) is dropped whole when its terminating
/// empty line arrives, and parsing resumes with the next reply: the empty line is the
/// resynchronisation point. Memory is bounded by max_line_bytes + one reply.
class ReplyParser {
 public:
  struct Options {
    std::size_t max_line_bytes = 1024;  ///< longer lines are garbage
    std::size_t max_lines = 512;        ///< per reply (a 1081-beam MD scan has 52)
  };

  ReplyParser() = default;
  explicit ReplyParser(const Options& options) : options_(options) {}

  ParseResult Feed(std::string_view bytes);
  /// The same, appended to *out (the caller clears it, or hands it to Recycle). A stream
  /// fed this way, its results recycled, allocates nothing per reply once the buffers have
  /// grown to a reply's size (error messages apart).
  void Feed(std::string_view bytes, ParseResult* out);
  /// Takes back the replies of *done, whose buffers (the echo, the status, the lines) serve
  /// the next ones; *done is left empty, its capacity kept.
  void Recycle(ParseResult* done);
  /// Forgets any partial reply (a new connection).
  void Reset();
  /// Bytes held: the partial line and the reply being assembled.
  std::size_t buffered() const;

 private:
  void OnLine(std::string_view line, ParseResult* out);
  void EndReply(ParseResult* out);
  void StartReply();  // current_ from a recycled reply, if any, emptied

  Options options_;
  std::string partial_;    // bytes after the last LF
  bool skipping_ = false;  // inside an overlong line: drop bytes until LF
  Reply current_;          // its first data_lines_ lines are this reply's (the rest: spare)
  std::size_t data_lines_ = 0;
  std::size_t line_count_ = 0;  // lines of the current reply so far
  std::string error_;           // the current reply is corrupt: why
  std::vector<Reply> spare_;    // recycled replies
};

/// The PP reply: beam geometry and ranges.
struct SensorParameters {
  std::string model;  ///< MODL
  int dmin = 0;       ///< [mm] DMIN, smaller values are error codes
  int dmax = 0;       ///< [mm] DMAX
  int ares = 0;       ///< ARES, steps per revolution
  int amin = 0;       ///< AMIN, first measurable step
  int amax = 0;       ///< AMAX, last measurable step
  int afrt = 0;       ///< AFRT, the step straight ahead
  int scan_rpm = 0;   ///< SCAN [1/min]

  /// Angle of step s: (s - AFRT) * 2*pi / ARES [rad].
  double StepAngle(int step) const;
  int beam_count() const { return amax - amin + 1; }
  double scan_period() const { return scan_rpm > 0 ? 60.0 / scan_rpm : 0.0; }  ///< [s]
};

/// "KEY:value" fields of a VV/PP/II reply, in order.
std::vector<std::pair<std::string, std::string>> ParseFields(const Reply& reply);
/// A PP reply's fields; fails naming a missing or non-numeric field or an impossible geometry.
DecodeResult<SensorParameters> ParseParameters(const Reply& reply);

/// One MD or GD measurement (3-character encoding).
struct Measurement {
  int start_step = 0;
  int end_step = 0;
  int cluster = 1;                    ///< steps merged into one value
  int remaining = 0;                  ///< MD scans still to come, 0 = unlimited
  std::uint32_t timestamp = 0;        ///< [ms] sensor clock, 24 bits
  std::vector<std::uint32_t> ranges;  ///< [mm] raw, error codes included
};

/// Decodes an MD/GD reply carrying data (status "99" for MD, "00" for GD). Fails on another
/// command, an error status, or a value count that does not match the requested steps.
DecodeResult<Measurement> DecodeMeasurement(const Reply& reply);
/// The same into *out (its ranges' buffer reused): the empty string, or why it failed.
std::string DecodeMeasurement(const Reply& reply, Measurement* out);

/// The measurement as a scan in the sensor frame; stamp is left 0 (the caller maps the
/// sensor clock). angle_min is the first requested step's angle (the centre of the first
/// cluster), angle_increment = cluster * 2*pi / ARES, ranges in metres, raw.
Scan ToScan(const Measurement& m, const SensorParameters& p);
/// The same into *out (its ranges' buffer reused; stamp 0, no intensities).
void ToScan(const Measurement& m, const SensorParameters& p, Scan* out);

// ---- Commands (host side).

/// "MD" + start(4) + end(4) + cluster(2) + skip(1) + count(2) + LF; count 0 = unlimited.
std::string MdCommand(int start_step, int end_step, int cluster = 1, int skip = 0, int count = 0);

// ---- Replies (sensor side, for emulators and tests).

/// echo LF, status + checksum LF, each line + checksum LF, LF.
std::string EncodeReply(std::string_view echo, std::string_view status,
                        const std::vector<std::string>& lines = {});
/// A VV/PP style reply of "KEY:value;" lines (checksum before the ';').
std::string EncodeFieldsReply(std::string_view echo,
                              const std::vector<std::pair<std::string, std::string>>& fields);
/// The PP reply for `p`.
std::string EncodeParametersReply(const SensorParameters& p);
/// An MD/GD data reply: timestamp line, then the ranges in 3 characters cut into 64-character
/// lines. `status` is "99" for MD scans, "00" for GD.
std::string EncodeMeasurementReply(std::string_view echo, std::string_view status,
                                   std::uint32_t timestamp_ms,
                                   const std::vector<std::uint32_t>& ranges_mm);
/// The PP geometry matching a scan layout: ARES from the increment, AFRT so that step AMIN
/// points at angle_min. Exact when 2*pi / angle_increment is (close to) an integer.
SensorParameters ParametersForSpec(const SensorSpec& spec);

}  // namespace rackdet::scip2
