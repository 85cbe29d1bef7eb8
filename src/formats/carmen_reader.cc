#include "rackdet/formats/carmen_reader.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <deque>
#include <limits>
#include <map>
#include <stdexcept>
#include <string_view>

#include <zlib.h>

namespace rackdet {
namespace {

constexpr std::size_t kMaxWarnings = 100;
constexpr long kMaxBeams = 100000;
// Half the logs' 1 cm resolution: a reading this close below the maximum is the maximum.
constexpr double kNoEchoTolerance = 0.005;  // [m]

// Lines of a plain or gzip file (zlib reads a plain file as is).
class GzLines {
 public:
  explicit GzLines(const std::string& path) : file_(gzopen(path.c_str(), "rb")) {
    if (file_ != nullptr) gzbuffer(file_, 1 << 17);
  }
  ~GzLines() {
    if (file_ != nullptr) gzclose(file_);
  }
  GzLines(const GzLines&) = delete;
  GzLines& operator=(const GzLines&) = delete;

  bool is_open() const { return file_ != nullptr; }
  /// Set once the stream ended on a gzip error (corrupt or truncated data).
  const std::string& error() const { return error_; }

  bool Next(std::string* line) {
    while (true) {
      const auto nl = buf_.find('\n', pos_);
      if (nl != std::string::npos) {
        line->assign(buf_, pos_, nl - pos_);
        pos_ = nl + 1;
        break;
      }
      if (eof_) {
        if (pos_ >= buf_.size()) return false;
        line->assign(buf_, pos_, std::string::npos);
        pos_ = buf_.size();
        break;
      }
      buf_.erase(0, pos_);
      pos_ = 0;
      char chunk[1 << 16];
      const int n = gzread(file_, chunk, sizeof chunk);
      if (n < 0) {
        int code = 0;
        error_ = gzerror(file_, &code);
        eof_ = true;
      } else if (n == 0) {
        // zlib reports a gzip stream cut short only through gzerror (Z_BUF_ERROR).
        int code = Z_OK;
        const char* what = gzerror(file_, &code);
        if (code != Z_OK) error_ = what;
        eof_ = true;
      } else {
        buf_.append(chunk, static_cast<std::size_t>(n));
      }
    }
    if (!line->empty() && line->back() == '\r') line->pop_back();
    return true;
  }

 private:
  gzFile file_;
  std::string buf_;
  std::size_t pos_ = 0;
  bool eof_ = false;
  std::string error_;
};

std::vector<std::string_view> Tokens(std::string_view line) {
  std::vector<std::string_view> out;
  std::size_t i = 0;
  while (i < line.size()) {
    while (i < line.size() && (line[i] == ' ' || line[i] == '\t')) ++i;
    const std::size_t b = i;
    while (i < line.size() && line[i] != ' ' && line[i] != '\t') ++i;
    if (i > b) out.push_back(line.substr(b, i - b));
  }
  return out;
}

bool ToDouble(std::string_view s, double* v) {
  const char* b = s.data();
  const char* e = s.data() + s.size();
  if (b != e && *b == '+') ++b;
  const auto r = std::from_chars(b, e, *v);
  return r.ec == std::errc() && r.ptr == e;
}

bool ToLong(std::string_view s, long* v) {
  const auto r = std::from_chars(s.data(), s.data() + s.size(), *v);
  return r.ec == std::errc() && r.ptr == s.data() + s.size();
}

enum class Kind { kOld, kRaw, kRobot };

// Which laser record a line's first word names; nullopt for the other records.
std::optional<Kind> LaserKind(std::string_view word) {
  if (word == "FLASER" || word == "RLASER") return Kind::kOld;
  if (word.size() == 9 && word.substr(0, 8) == "RAWLASER" && word[8] >= '1' && word[8] <= '4') {
    return Kind::kRaw;
  }
  if (word == "ROBOTLASER1" || word == "ROBOTLASER2") return Kind::kRobot;
  return std::nullopt;
}

// A laser record as the line gives it, before no-echo readings are mapped.
struct RawLaser {
  std::string sensor;
  Kind kind = Kind::kOld;
  double start_angle = 0.0;  ///< [rad]
  double increment = 0.0;    ///< [rad]
  double max_range = 0.0;    ///< [m] from the record (RAWLASER/ROBOTLASER only)
  std::vector<float> ranges;
  std::vector<float> remissions;
  double stamp = 0.0;  ///< [s]
  std::uint64_t line = 0;
  std::vector<OdomSample> odom;  ///< the ODOM records since the previous laser record
};

// CARMEN's carmen_laser_guess_angle_increment for records without geometry.
double GuessIncrement(std::size_t n) {
  if (n == 180 || n == 181) return kPi / 180.0;
  if (n == 360 || n == 361) return kPi / 360.0;
  if (n == 400 || n == 401) return kPi / 720.0;
  return n > 1 ? kPi / static_cast<double>(n - 1) : 0.0;
}

// Parses a laser line; on failure returns nullopt and says why.
std::optional<RawLaser> ParseLaser(const std::vector<std::string_view>& t, Kind kind,
                                   std::string* why) {
  RawLaser r;
  r.sensor = std::string(t[0]);
  r.kind = kind;
  const auto fields = [&](std::size_t need) {
    if (t.size() >= need) return true;
    *why = r.sensor + " has " + std::to_string(t.size()) + " fields, expected at least " +
           std::to_string(need);
    return false;
  };
  const auto number = [&](std::size_t i, double* v) {
    if (ToDouble(t[i], v)) return true;
    *why = r.sensor + " field " + std::to_string(i + 1) + " '" + std::string(t[i]) +
           "' is not a number";
    return false;
  };
  const auto count = [&](std::size_t i, long* v) {
    if (ToLong(t[i], v) && *v >= 0 && *v <= kMaxBeams) return true;
    *why = r.sensor + " field " + std::to_string(i + 1) + " '" + std::string(t[i]) +
           "' is not a beam count";
    return false;
  };
  const auto values = [&](std::size_t first, long n, std::vector<float>* out) {
    out->resize(static_cast<std::size_t>(n));
    for (long k = 0; k < n; ++k) {
      double v;
      if (!number(first + static_cast<std::size_t>(k), &v)) return false;
      (*out)[static_cast<std::size_t>(k)] = static_cast<float>(v);
    }
    return true;
  };

  if (kind == Kind::kOld) {
    long n = 0;
    if (!fields(2) || !count(1, &n)) return std::nullopt;
    const std::size_t un = static_cast<std::size_t>(n);
    // n ranges, laser pose, odometry pose, then the timestamp.
    if (!fields(2 + un + 6 + 1) || !values(2, n, &r.ranges)) return std::nullopt;
    if (!number(2 + un + 6, &r.stamp)) return std::nullopt;
    r.start_angle = -kPi / 2.0;
    r.increment = GuessIncrement(un);
    return r;
  }
  long n = 0, m = 0;
  double fov = 0.0, accuracy = 0.0, mode = 0.0, laser_type = 0.0;
  if (!fields(9) || !number(1, &laser_type) || !number(2, &r.start_angle) ||
      !number(3, &fov) || !number(4, &r.increment) || !number(5, &r.max_range) ||
      !number(6, &accuracy) || !number(7, &mode) || !count(8, &n)) {
    return std::nullopt;
  }
  const std::size_t un = static_cast<std::size_t>(n);
  if (!fields(9 + un + 1) || !values(9, n, &r.ranges) || !count(9 + un, &m)) {
    return std::nullopt;
  }
  const std::size_t um = static_cast<std::size_t>(m);
  const std::size_t stamp_at = 10 + un + um + (kind == Kind::kRobot ? 11 : 0);
  if (!fields(stamp_at + 1) || !values(10 + un, m, &r.remissions) ||
      !number(stamp_at, &r.stamp)) {
    return std::nullopt;
  }
  return r;
}

// ODOM x y theta tv rv accel timestamp hostname logger_timestamp: the pose and the
// timestamp (the field lasers are stamped with); values are kept as they are, nan included.
std::optional<OdomSample> ParseOdom(const std::vector<std::string_view>& t, std::string* why) {
  constexpr std::size_t kStampAt = 7;
  if (t.size() < kStampAt + 1) {
    *why = "ODOM has " + std::to_string(t.size()) + " fields, expected at least " +
           std::to_string(kStampAt + 1);
    return std::nullopt;
  }
  OdomSample odom;
  double* const targets[] = {&odom.T_odom_base.x, &odom.T_odom_base.y, &odom.T_odom_base.yaw,
                             &odom.stamp};
  const std::size_t fields[] = {1, 2, 3, kStampAt};
  for (std::size_t k = 0; k < 4; ++k) {
    if (!ToDouble(t[fields[k]], targets[k])) {
      *why = "ODOM field " + std::to_string(fields[k] + 1) + " '" + std::string(t[fields[k]]) +
             "' is not a number";
      return std::nullopt;
    }
  }
  return odom;
}

}  // namespace

bool IsCarmenRecordName(const std::string& word) {
  static const char* const kNames[] = {
      "FLASER", "RLASER", "LASER1", "LASER2", "LASER3", "LASER4", "RAWLASER1", "RAWLASER2",
      "RAWLASER3", "RAWLASER4", "ROBOTLASER1", "ROBOTLASER2", "ODOM", "PARAM", "SYNC",
      "TRUEPOS", "NEFF", "POSITIONLASER", "GPSNMEA", "NMEAGGA", "NMEARMC", "SONAR",
      "BUMPER", "SCANMARK", "IMU", "VECTORMOVE", "ROBOTVELOCITY", "BASEVELOCITY"};
  return std::find(std::begin(kNames), std::end(kNames), word) != std::end(kNames);
}

struct CarmenReader::Impl {
  std::string path;
  CarmenReaderConfig config;
  GzLines lines;
  std::uint64_t line_number = 0;
  std::uint64_t skipped = 0;
  std::vector<std::string> warnings;
  std::vector<SensorSpec> sensors;
  std::map<std::string, std::size_t> sensor_index;
  double flaser_max_range = kCarmenDefaultMaxRange;
  std::deque<RawLaser> pending;
  std::vector<OdomSample> odom_since;  // ODOM records read since the last laser record
  bool ended = false;

  Impl(const std::string& p, const CarmenReaderConfig& c) : path(p), config(c), lines(p) {}

  void Skip(std::uint64_t line, const std::string& why) {
    ++skipped;
    if (warnings.size() < kMaxWarnings) {
      warnings.push_back(path + ":" + std::to_string(line) + ": " + why);
    }
  }

  // The next laser record of the file, or nullopt at its end.
  std::optional<RawLaser> ReadLaser() {
    std::string line;
    while (!ended && lines.Next(&line)) {
      ++line_number;
      const auto t = Tokens(line);
      if (t.empty() || t[0][0] == '#') continue;
      std::string why;
      if (t[0] == "ODOM") {
        if (auto odom = ParseOdom(t, &why)) {
          odom_since.push_back(*odom);
        } else {
          Skip(line_number, why);
        }
        continue;
      }
      const auto kind = LaserKind(t[0]);
      if (!kind) continue;  // PARAM, NEFF, ... are not scans
      if (!config.sensor.empty() && t[0] != config.sensor) continue;
      auto r = ParseLaser(t, *kind, &why);
      if (!r) {
        Skip(line_number, why);
        continue;
      }
      r->line = line_number;
      r->odom = std::move(odom_since);
      odom_since.clear();
      return r;
    }
    if (!ended && !lines.error().empty()) {
      Skip(line_number + 1, "gzip data corrupt or truncated (" + lines.error() + ")");
    }
    ended = true;
    return std::nullopt;
  }

  // A pile-up of readings at one value below CARMEN's 80 m default is the log's clip value.
  void DetectNoEcho() {
    if (config.flaser_max_range > 0.0) {
      flaser_max_range = config.flaser_max_range;
      return;
    }
    double top = 0.0;
    std::size_t total = 0;
    for (const RawLaser& r : pending) {
      if (r.kind != Kind::kOld) continue;
      for (float v : r.ranges) {
        if (std::isfinite(v)) top = std::max(top, static_cast<double>(v));
      }
      total += r.ranges.size();
    }
    if (top <= 0.0 || top >= kCarmenDefaultMaxRange) return;
    std::size_t at_top = 0;
    for (const RawLaser& r : pending) {
      if (r.kind != Kind::kOld) continue;
      for (float v : r.ranges) at_top += v >= top - 2.0 * kNoEchoTolerance;
    }
    if (at_top >= 5 && static_cast<double>(at_top) >= 1e-3 * static_cast<double>(total)) {
      flaser_max_range = top;
    }
  }

  LogRecord Convert(RawLaser&& r) {
    const double max_range = r.kind == Kind::kOld ? flaser_max_range
                             : r.max_range > 0.0  ? r.max_range
                                                  : kCarmenDefaultMaxRange;
    LogRecord rec;
    rec.sensor = r.sensor;
    rec.line = r.line;
    rec.odom = std::move(r.odom);
    Scan& s = rec.scan;
    s.stamp = r.stamp;
    s.angle_min = r.start_angle;
    s.angle_increment = r.increment;
    s.range_min = kCarmenRangeMin;
    s.range_max = max_range;
    s.ranges = std::move(r.ranges);
    const float no_echo = static_cast<float>(max_range - kNoEchoTolerance);
    for (float& v : s.ranges) {
      if (v >= no_echo) v = std::numeric_limits<float>::infinity();
    }
    if (r.remissions.size() == s.ranges.size()) s.intensities = std::move(r.remissions);
    if (!sensor_index.count(rec.sensor)) {
      SensorSpec spec;
      spec.name = rec.sensor;
      spec.angle_min = s.angle_min;
      spec.angle_increment = s.angle_increment;
      spec.beam_count = static_cast<int>(s.ranges.size());
      spec.range_min = s.range_min;
      spec.range_max = s.range_max;
      sensor_index[rec.sensor] = sensors.size();
      sensors.push_back(spec);
    }
    return rec;
  }
};

CarmenReader::CarmenReader(const std::string& path, const CarmenReaderConfig& config)
    : impl_(std::make_unique<Impl>(path, config)) {
  if (!impl_->lines.is_open()) throw std::runtime_error(path + ": cannot open");
  Impl& m = *impl_;
  while (static_cast<int>(m.pending.size()) < std::max(1, config.detect_records)) {
    auto r = m.ReadLaser();
    if (!r) break;
    m.pending.push_back(std::move(*r));
  }
  m.DetectNoEcho();
  // Register the sensors of the looked-at records now (in file order), so that sensors()
  // knows them before the first Next().
  for (const RawLaser& r : m.pending) {
    if (m.sensor_index.count(r.sensor)) continue;
    RawLaser copy = r;
    m.Convert(std::move(copy));
  }
}

CarmenReader::~CarmenReader() = default;

std::optional<LogRecord> CarmenReader::Next() {
  Impl& m = *impl_;
  if (!m.pending.empty()) {
    RawLaser r = std::move(m.pending.front());
    m.pending.pop_front();
    return m.Convert(std::move(r));
  }
  auto r = m.ReadLaser();
  if (!r) return std::nullopt;
  return m.Convert(std::move(*r));
}

std::vector<SensorSpec> CarmenReader::sensors() const { return impl_->sensors; }
std::uint64_t CarmenReader::skipped() const { return impl_->skipped; }
const std::string& CarmenReader::path() const { return impl_->path; }
double CarmenReader::flaser_max_range() const { return impl_->flaser_max_range; }
const std::vector<std::string>& CarmenReader::warnings() const { return impl_->warnings; }

}  // namespace rackdet
