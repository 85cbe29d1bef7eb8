// CoLa-A, the ASCII command language of SICK TiM/LMS range finders: a pure decoder and
// encoder for the LMDscandata telegram (bytes in, telegrams and scans out; no sockets).
//
// Wire format. A telegram is STX (0x02), space-separated ASCII tokens, ETX (0x03): a
// command type ("sEN", "sEA", "sSN", "sRN", "sRA", "sFA" ...), a name, then parameters.
// Numbers are hexadecimal, or decimal when written with a sign (+12, -3). Streaming is
// started with `sEN LMDscandata 1` (answered `sEA LMDscandata 1`; no login is needed) and
// the sensor then sends one `sSN LMDscandata ...` per scan; `sRN LMDscandata` polls one
// scan as `sRA LMDscandata ...` with the same payload.
//
// LMDscandata payload, in order: version, device number, serial number, device status (2),
// telegram counter, scan counter, time since start-up [us], time of transmission [us],
// input status (2), output status (2), reserved, scanning frequency [1/100 Hz],
// measurement frequency [100 Hz], encoder count (+ 2 tokens each), then the 16-bit channel
// count and channels, then the 8-bit channel count and channels. A channel is: name
// ("DIST1", "RSSI1", ...), scale factor and offset (IEEE-754 float bits in hex), start
// angle [1/10000 deg] (signed 32-bit), angular step [1/10000 deg], value count, values.
// What follows the channels (position, name, comment, time, events) is ignored.
//
// Angles: SICK measures 0 deg along the sensor's right side, 90 deg straight ahead, so the
// REP-103 angle is the SICK angle - 90 deg (the TiM5xx sample: -45 deg SICK = -135 deg).
// A distance of 0 means no valid echo; it stays 0 m, below range_min, so Scan::IsValid
// rejects it.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/sensors/decode_result.h"

namespace rackdet::cola_a {

constexpr int kDefaultPort = 2112;  ///< TiM5xx/LMS1xx; LMS5xx also answers CoLa-A on 2111
constexpr char kStx = '\x02';
constexpr char kEtx = '\x03';

/// STX body ETX.
std::string Frame(std::string_view body);
/// The body's tokens (runs of non-space characters).
std::vector<std::string_view> Tokenize(std::string_view body);
/// The same into *tokens (cleared first, its capacity kept).
void Tokenize(std::string_view body, std::vector<std::string_view>* tokens);

/// What a chunk of bytes completed.
struct FrameResult {
  std::vector<std::string> telegrams;  ///< bodies, without STX/ETX
  std::vector<std::string> errors;     ///< garbage skipped, overlong telegrams dropped
};

/// Splits a byte stream into telegram bodies. Bytes outside STX...ETX are garbage (counted,
/// skipped); an STX inside a telegram restarts it (the earlier part was cut off); a telegram
/// longer than max_telegram_bytes is dropped. Memory is bounded by max_telegram_bytes.
class TelegramParser {
 public:
  struct Options {
    std::size_t max_telegram_bytes = 64 * 1024;  ///< an LMS5xx scan with RSSI is ~10 kB
  };

  TelegramParser() = default;
  explicit TelegramParser(const Options& options) : options_(options) {}

  FrameResult Feed(std::string_view bytes);
  /// The same, appended to *out (the caller clears it, or hands it to Recycle). Fed this
  /// way, its results recycled, a stream allocates nothing per telegram once the buffers
  /// have grown (error messages apart).
  void Feed(std::string_view bytes, FrameResult* out);
  /// Takes back the telegrams of *done, whose buffers hold the next ones; *done is left
  /// empty, its capacity kept.
  void Recycle(FrameResult* done);
  void Reset();
  std::size_t buffered() const { return body_.size(); }

 private:
  Options options_;
  bool in_telegram_ = false;
  bool overlong_ = false;
  std::string body_;
  std::size_t garbage_ = 0;  // bytes outside telegrams not yet reported
  static constexpr std::size_t kMaxSpare = 4;
  std::vector<std::string> spare_;  // recycled telegram buffers
};

/// One channel of an LMDscandata telegram.
struct Channel {
  std::string name;    ///< "DIST1", "RSSI1", ...
  float scale = 1.0f;  ///< value = raw * scale + offset
  float offset = 0.0f;
  std::int32_t start_angle = 0;       ///< [1/10000 deg] SICK convention (90 deg ahead)
  std::uint32_t angle_step = 0;       ///< [1/10000 deg]
  std::vector<std::uint32_t> values;  ///< raw
};

/// The LMDscandata payload up to the channels.
struct ScanData {
  std::string type = "sSN";  ///< "sSN" streamed, "sRA" polled
  std::uint32_t version = 1;
  std::uint32_t device_number = 1;
  std::uint32_t serial_number = 0;
  std::uint32_t device_status = 0;  ///< 0 ok (the two status tokens as high/low byte)
  std::uint32_t telegram_counter = 0;
  std::uint32_t scan_counter = 0;
  std::uint32_t time_since_startup_us = 0;    ///< [us] sensor clock at the scan, wraps at 2^32
  std::uint32_t time_of_transmission_us = 0;  ///< [us]
  std::uint32_t scan_frequency = 0;           ///< [1/100 Hz]
  std::uint32_t measurement_frequency = 0;    ///< [100 Hz]
  std::vector<Channel> channels16;
  std::vector<Channel> channels8;

  /// The channel named `name` (16-bit first), or nullptr.
  const Channel* Find(std::string_view name) const;
};

/// Decodes an `sSN`/`sRA LMDscandata` body; fails naming the field that is missing or bad.
DecodeResult<ScanData> DecodeScanData(std::string_view body);
/// The same into *out, its channels' buffers reused (`tokens`: working memory): the empty
/// string, or why it failed (*out is then unspecified).
std::string DecodeScanData(std::string_view body, ScanData* out,
                           std::vector<std::string_view>* tokens);

struct ScanOptions {
  double range_min = 0.05;  ///< [m] the telegram does not say; TiM5xx/LMS1xx 0.05 m
  /// [m] 0: the largest value the DIST channel can encode (the telegram does not say).
  double range_max = 0.0;
};

/// DIST1 as a scan (metres), RSSI1 as intensities when it has as many values; stamp 0.
/// Fails without a DIST1 channel.
DecodeResult<Scan> ToScan(const ScanData& data, const ScanOptions& options = {});
/// The same into *out (its buffers reused): the empty string, or why it failed.
std::string ToScan(const ScanData& data, const ScanOptions& options, Scan* out);

/// An LMDscandata body (no STX/ETX) in the layout DecodeScanData reads.
std::string EncodeScanData(const ScanData& data);

/// The scan as LMDscandata fields: DIST1 in mm (scale 1; NaN, inf and values below
/// range_min as 0, SICK's "no valid echo"; values above 65.535 m clamped), RSSI1 (8 bits,
/// scaled to fit) from the intensities when present.
/// Angles are rounded to 1/10000 deg.
ScanData ScanDataFromScan(const Scan& scan);

/// Bits of an IEEE-754 float and back (the scale and offset fields).
std::uint32_t FloatBits(float f);
float FloatFromBits(std::uint32_t bits);

}  // namespace rackdet::cola_a
