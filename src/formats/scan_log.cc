// The native scan log: a strict streaming reader with a one-line lookahead, and a writer.
//
// Written precision (the round trip is exact to it):
//   sensor line        shortest text that reads back to the same double (exact)
//   scan stamps        6 decimals (1 us)
//   ranges             4 decimals (0.1 mm; well below any 2-D LiDAR's noise)
//   intensities        shortest text that reads back to the same float (exact)
//   truth x, y, yaw    6 decimals (1 um, 1 urad)
//   mounting           6 decimals
//   odom               stamp with 6 decimals, x, y, yaw with 6
// A truth or intensity stamp matches its scan when they differ by at most 1 us, so that a
// tool writing stamps with more or fewer digits still pairs them.
//
// Odometry: the `odom` lines read before a scan line (since the previous scan's truth and
// intensity lines) go to that scan's LogRecord::odom; those after the last scan reach no
// record. Their values, stamps included, may be nan or inf: the tracker judges them.
#include "rackdet/formats/scan_log.h"

#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <istream>
#include <limits>
#include <ostream>
#include <stdexcept>
#include <string_view>
#include <system_error>

#include "formats/internal/gzip_stream.h"

namespace rackdet {
namespace {

constexpr int kFormatVersion = 1;
constexpr double kStampTolerance = 1e-6;  // [s]
constexpr int kMaxBeams = 1 << 20;        // guards the allocation against a garbage count

bool IsSpace(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\v' || c == '\f'; }

/// A plain decimal, `[-]digits[.digits]`, at the start of [first, last), as the writer prints
/// ranges ("3.9690"): with at most 7 digits and 10 decimals its mantissa and 10^decimals are
/// exact floats, so the one division rounds correctly, to the float from_chars gives
/// (Clinger's fast path). Returns the end of the decimal's text, or nullptr when there is no
/// such decimal there (an exponent or any other character after it is the caller's to judge).
const char* ReadPlainDecimal(const char* first, const char* last, float* value) {
  static constexpr float kPow10[] = {1e0f, 1e1f, 1e2f, 1e3f, 1e4f, 1e5f,
                                     1e6f, 1e7f, 1e8f, 1e9f, 1e10f};
  const char* p = first;
  const bool negative = p < last && *p == '-';
  if (negative) ++p;
  // The digits' value wraps modulo 2^32 past 9 digits; such a token is refused below.
  std::uint32_t mantissa = 0;
  auto digits = [&] {
    const char* begin = p;
    for (std::uint32_t d; p < last && (d = static_cast<std::uint32_t>(*p - '0')) <= 9; ++p) {
      mantissa = 10 * mantissa + d;
    }
    return p - begin;
  };
  const std::ptrdiff_t integer = digits();
  std::ptrdiff_t decimals = 0;
  if (p < last && *p == '.') {
    ++p;
    decimals = digits();
    if (decimals == 0) return nullptr;
  }
  if (integer == 0 || integer + decimals > 7 || decimals > 10) return nullptr;
  const float v = static_cast<float>(mantissa) / kPow10[decimals];  // 9 999 999 < 2^24
  *value = negative ? -v : v;
  return p;
}

/// Splits one line into whitespace-separated tokens without copying.
class Tokens {
 public:
  explicit Tokens(std::string_view line) : p_(line.data()), end_(line.data() + line.size()) {}
  /// The next token when it is a plain decimal (ReadPlainDecimal) or "inf" (a beam without
  /// an echo, as the writer prints it), read in the pass that finds its end; else false, and
  /// the token is left for Next().
  bool NextPlainDecimal(float* value) {
    while (p_ < end_ && IsSpace(*p_)) ++p_;
    const char* end = nullptr;
    if (end_ - p_ >= 3 && p_[0] == 'i' && p_[1] == 'n' && p_[2] == 'f') {
      *value = std::numeric_limits<float>::infinity();
      end = p_ + 3;
    } else {
      end = ReadPlainDecimal(p_, end_, value);
    }
    if (end == nullptr || (end < end_ && !IsSpace(*end))) return false;
    p_ = end;
    return true;
  }
  /// The next token, or an empty view at the end of the line.
  std::string_view Next() {
    while (p_ < end_ && IsSpace(*p_)) ++p_;
    const char* start = p_;
    while (p_ < end_ && !IsSpace(*p_)) ++p_;
    return {start, static_cast<std::size_t>(p_ - start)};
  }
  bool AtEnd() {
    while (p_ < end_ && IsSpace(*p_)) ++p_;
    return p_ == end_;
  }

 private:
  const char* p_;
  const char* end_;
};

/// from_chars accepts decimal, exponent, inf, infinity and nan in any case, but not a
/// leading '+', which the format allows ("+inf").
template <typename T>
bool ParseFloat(std::string_view tok, T* value) {
  const char* first = tok.data();
  const char* last = tok.data() + tok.size();
  if (first < last && *first == '+') {
    ++first;
    if (first < last && *first == '-') return false;
  }
  if (first == last) return false;
  const auto [ptr, ec] = std::from_chars(first, last, *value, std::chars_format::general);
  return ec == std::errc() && ptr == last;
}

bool ParseInt(std::string_view tok, long* value) {
  const char* first = tok.data();
  const char* last = tok.data() + tok.size();
  if (first < last && *first == '+') ++first;
  if (first == last) return false;
  const auto [ptr, ec] = std::from_chars(first, last, *value);
  return ec == std::errc() && ptr == last;
}

/// A token quoted for an error message, cut short if it is long.
std::string Quote(std::string_view tok) {
  constexpr std::size_t kMax = 40;
  if (tok.size() <= kMax) return "'" + std::string(tok) + "'";
  return "'" + std::string(tok.substr(0, kMax)) + "...'";
}

class NativeScanLog : public ScanSource {
 public:
  NativeScanLog(std::unique_ptr<std::istream> in, std::string name,
                const internal::GzipInputStream* gz)
      : in_(std::move(in)), name_(std::move(name)), gz_(gz) {
    ReadHeaderAndSensor();
  }

  std::optional<LogRecord> Next() override;
  bool Next(LogRecord* record) override;
  std::vector<SensorSpec> sensors() const override { return {sensor_}; }
  const std::string& path() const override { return name_; }
  std::vector<std::string> header_comments() const override { return header_comments_; }
  std::optional<Pose2> mounting() const override { return mounting_; }

 private:
  [[noreturn]] void Fail(std::uint64_t line, const std::string& what) const {
    throw FormatError(name_, line, what);
  }
  bool ReadRawLine(std::string* line, std::uint64_t* number);
  bool NextContentLine(std::string* line, std::uint64_t* number);
  void ReadHeaderAndSensor();
  void ReadMounting();
  void FailMisplaced(std::string_view keyword, std::uint64_t number, bool after_odom) const;
  double ParseNumber(Tokens& t, std::uint64_t line, const char* what);
  void ExpectEnd(Tokens& t, std::uint64_t line, const char* record);
  void ParseScan(std::string_view line, std::uint64_t number, LogRecord* rec);
  void ParseTruth(std::string_view line, std::uint64_t number, LogRecord* rec);
  void ParseIntensity(std::string_view line, std::uint64_t number, LogRecord* rec);
  void ParseOdom(std::string_view line, std::uint64_t number, LogRecord* rec);

  std::unique_ptr<std::istream> in_;
  std::string name_;
  const internal::GzipInputStream* gz_;  // the same object as in_ when gzip, else null
  SensorSpec sensor_;
  std::optional<Pose2> mounting_;
  std::uint64_t last_scan_line_ = 0;  // 0 before the first scan
  std::uint64_t line_number_ = 0;  // of the last raw line read from the stream
  // The one-line lookahead: a content line read past the end of the previous record.
  bool has_pending_ = false;
  std::string pending_;
  std::uint64_t pending_number_ = 0;
  std::string line_;  // reused buffer
  std::vector<std::string> header_comments_;  // the comments before the first scan line
  bool in_header_ = true;
};

bool NativeScanLog::ReadRawLine(std::string* line, std::uint64_t* number) {
  if (!std::getline(*in_, *line)) {
    if (in_->bad()) Fail(line_number_ + 1, "read error");
    if (gz_ != nullptr && !gz_->error().empty()) {
      Fail(line_number_ + 1, "corrupt or truncated gzip data (" + gz_->error() + ")");
    }
    return false;
  }
  *number = ++line_number_;
  return true;
}

bool NativeScanLog::NextContentLine(std::string* line, std::uint64_t* number) {
  if (has_pending_) {
    has_pending_ = false;
    line->swap(pending_);
    *number = pending_number_;
    return true;
  }
  while (ReadRawLine(line, number)) {
    std::size_t i = 0;
    while (i < line->size() && IsSpace((*line)[i])) ++i;
    if (i < line->size() && (*line)[i] == '#' && in_header_) {
      const std::size_t text = i + 1 < line->size() && (*line)[i + 1] == ' ' ? i + 2 : i + 1;
      header_comments_.push_back(line->substr(text));
    }
    if (i == line->size() || (*line)[i] == '#') continue;
    return true;
  }
  return false;
}

double NativeScanLog::ParseNumber(Tokens& t, std::uint64_t line, const char* what) {
  const std::string_view tok = t.Next();
  if (tok.empty()) Fail(line, std::string("expected ") + what + ", got the end of the line");
  double v = 0.0;
  if (!ParseFloat(tok, &v)) Fail(line, std::string("expected ") + what + ", got " + Quote(tok));
  return v;
}

void NativeScanLog::ExpectEnd(Tokens& t, std::uint64_t line, const char* record) {
  if (!t.AtEnd()) {
    Fail(line, std::string("unexpected ") + Quote(t.Next()) + " after the last field of the " +
                   record + " line");
  }
}

void NativeScanLog::ReadHeaderAndSensor() {
  std::uint64_t n = 0;
  if (!NextContentLine(&line_, &n)) {
    Fail(line_number_ + 1, "expected the header 'rackdet-scanlog 1', got the end of the file");
  }
  {
    Tokens t(line_);
    const std::string_view magic = t.Next();
    if (magic != "rackdet-scanlog") {
      Fail(n, "expected the header 'rackdet-scanlog 1', got " + Quote(line_));
    }
    const std::string_view version = t.Next();
    long v = 0;
    if (!ParseInt(version, &v)) Fail(n, "expected a version number after 'rackdet-scanlog'");
    if (v != kFormatVersion) {
      Fail(n, "unsupported rackdet-scanlog version " + std::string(version) +
                  " (this reader knows version 1)");
    }
    ExpectEnd(t, n, "header");
  }
  if (!NextContentLine(&line_, &n)) {
    Fail(line_number_ + 1, "expected a sensor line, got the end of the file");
  }
  Tokens t(line_);
  const std::string_view keyword = t.Next();
  if (keyword != "sensor") {
    Fail(n, "expected a sensor line before the first record, got " + Quote(keyword));
  }
  const std::string_view name = t.Next();
  if (name.empty()) Fail(n, "expected the sensor name, got the end of the line");
  sensor_.name = std::string(name);
  sensor_.angle_min = ParseNumber(t, n, "angle_min [rad]");
  sensor_.angle_increment = ParseNumber(t, n, "angle_increment [rad]");
  const std::string_view count = t.Next();
  long beams = 0;
  if (!ParseInt(count, &beams) || beams <= 0 || beams > kMaxBeams) {
    Fail(n, "expected a beam count (a positive integer), got " +
                (count.empty() ? std::string("the end of the line") : Quote(count)));
  }
  sensor_.beam_count = static_cast<int>(beams);
  sensor_.range_min = ParseNumber(t, n, "range_min [m]");
  sensor_.range_max = ParseNumber(t, n, "range_max [m]");
  sensor_.scan_period = ParseNumber(t, n, "scan_period [s]");
  ExpectEnd(t, n, "sensor");
  if (!std::isfinite(sensor_.angle_min)) Fail(n, "angle_min must be finite");
  if (!std::isfinite(sensor_.angle_increment) || sensor_.angle_increment == 0.0) {
    Fail(n, "angle_increment must be finite and non-zero");
  }
  if (!std::isfinite(sensor_.range_min) || sensor_.range_min < 0.0) {
    Fail(n, "range_min must be finite and >= 0");
  }
  if (!std::isfinite(sensor_.range_max) || sensor_.range_max <= sensor_.range_min) {
    Fail(n, "range_max must be finite and greater than range_min");
  }
  if (!std::isfinite(sensor_.scan_period) || sensor_.scan_period < 0.0) {
    Fail(n, "scan_period must be finite and >= 0");
  }
  ReadMounting();
}

// The optional `mounting` line comes right after the sensor line, so that mounting() is
// known before the first Next(); any other line read here is kept as the lookahead.
void NativeScanLog::ReadMounting() {
  std::uint64_t n = 0;
  if (!NextContentLine(&line_, &n)) return;
  Tokens t(line_);
  if (t.Next() != "mounting") {
    pending_.swap(line_);
    pending_number_ = n;
    has_pending_ = true;
    return;
  }
  Pose2 m;
  m.x = ParseNumber(t, n, "the mounting x [m]");
  m.y = ParseNumber(t, n, "the mounting y [m]");
  m.yaw = ParseNumber(t, n, "the mounting yaw [rad]");
  ExpectEnd(t, n, "mounting");
  if (!std::isfinite(m.x) || !std::isfinite(m.y) || !std::isfinite(m.yaw)) {
    Fail(n, "the mounting pose must be finite");
  }
  mounting_ = m;
}

void NativeScanLog::ParseScan(std::string_view line, std::uint64_t number, LogRecord* rec) {
  Tokens t(line);
  t.Next();  // "scan"
  Scan& scan = rec->scan;
  scan.stamp = ParseNumber(t, number, "the scan stamp [s]");
  if (!std::isfinite(scan.stamp)) Fail(number, "the scan stamp must be finite");
  scan.angle_min = sensor_.angle_min;
  scan.angle_increment = sensor_.angle_increment;
  scan.range_min = sensor_.range_min;
  scan.range_max = sensor_.range_max;
  const auto beams = static_cast<std::size_t>(sensor_.beam_count);
  scan.ranges.resize(beams);
  for (std::size_t i = 0; i < beams; ++i) {
    if (t.NextPlainDecimal(&scan.ranges[i])) continue;
    const std::string_view tok = t.Next();
    if (tok.empty()) {
      Fail(number, "expected " + std::to_string(beams) + " ranges after the stamp, got " +
                       std::to_string(i));
    }
    if (!ParseFloat(tok, &scan.ranges[i])) {
      Fail(number, "range " + std::to_string(i + 1) + " is not a number: " + Quote(tok));
    }
  }
  if (!t.AtEnd()) {
    std::size_t extra = 0;
    while (!t.Next().empty()) ++extra;
    Fail(number, "expected " + std::to_string(beams) + " ranges after the stamp, got " +
                     std::to_string(beams + extra));
  }
  rec->sensor = sensor_.name;
  rec->line = number;
}

void NativeScanLog::ParseTruth(std::string_view line, std::uint64_t number, LogRecord* rec) {
  Tokens t(line);
  t.Next();  // "truth"
  const double stamp = ParseNumber(t, number, "the truth stamp [s]");
  if (!(std::fabs(stamp - rec->scan.stamp) <= kStampTolerance)) {
    Fail(number, "truth stamp " + std::to_string(stamp) +
                     " does not match its scan's stamp " + std::to_string(rec->scan.stamp) +
                     " (line " + std::to_string(rec->line) + ")");
  }
  TruthRack truth;
  const std::string_view rack = t.Next();
  if (rack.empty()) Fail(number, "expected the rack type, got the end of the line");
  truth.rack = std::string(rack);
  truth.T_sensor_rack.x = ParseNumber(t, number, "x [m]");
  truth.T_sensor_rack.y = ParseNumber(t, number, "y [m]");
  truth.T_sensor_rack.yaw = ParseNumber(t, number, "yaw [rad]");
  ExpectEnd(t, number, "truth");
  if (!std::isfinite(truth.T_sensor_rack.x) || !std::isfinite(truth.T_sensor_rack.y) ||
      !std::isfinite(truth.T_sensor_rack.yaw)) {
    Fail(number, "the truth pose must be finite");
  }
  rec->truth.push_back(std::move(truth));
}

void NativeScanLog::ParseIntensity(std::string_view line, std::uint64_t number, LogRecord* rec) {
  if (!rec->scan.intensities.empty()) {
    Fail(number, "a second intensity line for the scan of line " + std::to_string(rec->line));
  }
  Tokens t(line);
  t.Next();  // "intensity"
  const double stamp = ParseNumber(t, number, "the intensity stamp [s]");
  if (!(std::fabs(stamp - rec->scan.stamp) <= kStampTolerance)) {
    Fail(number, "intensity stamp " + std::to_string(stamp) + " does not match its scan's stamp " +
                     std::to_string(rec->scan.stamp) + " (line " + std::to_string(rec->line) + ")");
  }
  const auto beams = static_cast<std::size_t>(sensor_.beam_count);
  std::vector<float>& values = rec->scan.intensities;
  values.resize(beams);
  for (std::size_t i = 0; i < beams; ++i) {
    if (t.NextPlainDecimal(&values[i])) continue;
    const std::string_view tok = t.Next();
    if (tok.empty()) {
      Fail(number, "expected " + std::to_string(beams) + " intensities after the stamp, got " +
                       std::to_string(i));
    }
    if (!ParseFloat(tok, &values[i])) {
      Fail(number, "intensity " + std::to_string(i + 1) + " is not a number: " + Quote(tok));
    }
  }
  if (!t.AtEnd()) {
    std::size_t extra = 0;
    while (!t.Next().empty()) ++extra;
    Fail(number, "expected " + std::to_string(beams) + " intensities after the stamp, got " +
                     std::to_string(beams + extra));
  }
}

void NativeScanLog::ParseOdom(std::string_view line, std::uint64_t number, LogRecord* rec) {
  Tokens t(line);
  t.Next();  // "odom"
  OdomSample odom;
  // Any number, nan and inf included: the tracker judges the values, not the reader.
  odom.stamp = ParseNumber(t, number, "the odom stamp [s]");
  odom.T_odom_base.x = ParseNumber(t, number, "the odom x [m]");
  odom.T_odom_base.y = ParseNumber(t, number, "the odom y [m]");
  odom.T_odom_base.yaw = ParseNumber(t, number, "the odom yaw [rad]");
  ExpectEnd(t, number, "odom");
  rec->odom.push_back(odom);
}

// A line that cannot start a record (nor be odometry before one).
void NativeScanLog::FailMisplaced(std::string_view keyword, std::uint64_t number,
                                  bool after_odom) const {
  if (keyword == "truth" || keyword == "intensity") {
    if (last_scan_line_ == 0) {
      Fail(number, "a " + std::string(keyword) + " line before the first scan");
    }
    Fail(number, "a " + std::string(keyword) + " line that does not follow its scan" +
                     (after_odom ? " (a scan's truth and intensity lines come before the odom "
                                   "lines after it)"
                                 : ""));
  }
  if (keyword == "sensor") {
    Fail(number, "a second sensor line (a native log has one sensor, before the first scan)");
  }
  if (keyword == "mounting") {
    if (mounting_ && last_scan_line_ == 0 && !after_odom) {
      Fail(number, "a second mounting line (a native log has one, right after the sensor line)");
    }
    Fail(number,
         "a mounting line that is not right after the sensor line (it must come "
         "before any scan or odom line)");
  }
  Fail(number, "unknown record " + Quote(keyword) + " (expected scan, odom, truth or intensity)");
}

std::optional<LogRecord> NativeScanLog::Next() {
  LogRecord rec;
  if (!Next(&rec)) return std::nullopt;
  return rec;
}

bool NativeScanLog::Next(LogRecord* record) {
  std::uint64_t number = 0;
  LogRecord& rec = *record;
  rec.truth.clear();
  rec.odom.clear();
  rec.scan.intensities.clear();
  // The odom lines before the scan line belong to this record; those after the last scan
  // line of the file reach no record.
  while (true) {
    if (!NextContentLine(&line_, &number)) return false;
    Tokens t(line_);
    const std::string_view keyword = t.Next();
    if (keyword == "scan") break;
    if (keyword == "odom") {
      ParseOdom(line_, number, &rec);
      continue;
    }
    FailMisplaced(keyword, number, !rec.odom.empty());
  }
  in_header_ = false;
  ParseScan(line_, number, &rec);
  last_scan_line_ = number;
  // The scan's trailing truth and intensity lines; the first other line is kept for the
  // next call, so that a call never reads further than one line past its record.
  while (NextContentLine(&line_, &number)) {
    Tokens t(line_);
    const std::string_view keyword = t.Next();
    if (keyword == "truth") {
      ParseTruth(line_, number, &rec);
    } else if (keyword == "intensity") {
      ParseIntensity(line_, number, &rec);
    } else {
      pending_.swap(line_);
      pending_number_ = number;
      has_pending_ = true;
      break;
    }
  }
  return true;
}

// --- Writing -------------------------------------------------------------------------------

void AppendNonFinite(std::string* out, double v) {
  if (std::isnan(v)) {
    out->append("nan");
  } else {
    out->append(v > 0 ? "inf" : "-inf");
  }
}

template <typename T>
void AppendFixed(std::string* out, T v, int decimals) {
  if (!std::isfinite(v)) return AppendNonFinite(out, static_cast<double>(v));
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::fixed, decimals);
  if (r.ec != std::errc()) {  // an absurd magnitude: fall back to the exact shortest form
    r = std::to_chars(buf, buf + sizeof(buf), v);
  }
  out->append(buf, r.ptr);
}

template <typename T>
void AppendShortest(std::string* out, T v) {
  if (!std::isfinite(v)) return AppendNonFinite(out, static_cast<double>(v));
  char buf[64];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v);
  out->append(buf, r.ptr);
}

bool IsToken(const std::string& s) {
  if (s.empty()) return false;
  for (char c : s) {
    if (IsSpace(c) || c == '\n') return false;
  }
  return true;
}

bool EndsWith(const std::string& s, const std::string& suffix) {
  return s.size() >= suffix.size() && s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace

std::unique_ptr<ScanSource> OpenScanLog(std::unique_ptr<std::istream> in, const std::string& name) {
  if (!in) throw std::invalid_argument("OpenScanLog: null stream for " + name);
  return std::make_unique<NativeScanLog>(std::move(in), name, nullptr);
}

std::unique_ptr<ScanSource> OpenScanLog(const std::string& path) {
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) throw std::runtime_error(path + ": is a directory");
  if (internal::IsGzipFile(path)) {
    auto gz = std::make_unique<internal::GzipInputStream>(path);
    const internal::GzipInputStream* raw = gz.get();
    return std::make_unique<NativeScanLog>(std::move(gz), path, raw);
  }
  auto file = std::make_unique<std::ifstream>(path, std::ios::binary);
  if (!*file) throw std::runtime_error(path + ": cannot open");
  return std::make_unique<NativeScanLog>(std::move(file), path, nullptr);
}

struct ScanLogWriter::Impl {
  std::string path;
  SensorSpec sensor;
  std::ofstream plain;
  std::unique_ptr<internal::GzipWriteBuf> gz;
  std::unique_ptr<std::ostream> gz_stream;
  std::ostream* out = nullptr;
  std::string line;  // reused buffer
  bool closed = false;

  void Emit() {
    line.push_back('\n');
    out->write(line.data(), static_cast<std::streamsize>(line.size()));
    line.clear();
  }
  void AppendPose(const Pose2& p) {
    AppendFixed(&line, p.x, 6);
    line.push_back(' ');
    AppendFixed(&line, p.y, 6);
    line.push_back(' ');
    AppendFixed(&line, p.yaw, 6);
  }
  /// Checks the arguments before it creates the file (a refused header leaves no file),
  /// then writes the header, the sensor line and, if given, the mounting line.
  void Open(const std::string& file, const SensorSpec& spec, const Pose2* T_base_sensor);
};

ScanLogWriter::ScanLogWriter(const std::string& path, const SensorSpec& sensor)
    : impl_(std::make_unique<Impl>()) {
  impl_->Open(path, sensor, nullptr);
}

ScanLogWriter::ScanLogWriter(const std::string& path, const SensorSpec& sensor,
                             const Pose2& T_base_sensor)
    : impl_(std::make_unique<Impl>()) {
  impl_->Open(path, sensor, &T_base_sensor);
}

void ScanLogWriter::Impl::Open(const std::string& file, const SensorSpec& spec,
                               const Pose2* T_base_sensor) {
  if (T_base_sensor != nullptr &&
      (!std::isfinite(T_base_sensor->x) || !std::isfinite(T_base_sensor->y) ||
       !std::isfinite(T_base_sensor->yaw))) {
    throw std::invalid_argument("ScanLogWriter: the mounting pose must be finite");
  }
  if (!IsToken(spec.name)) {
    throw std::invalid_argument("ScanLogWriter: the sensor name must be one word, got '" +
                                spec.name + "'");
  }
  if (spec.beam_count <= 0) throw std::invalid_argument("ScanLogWriter: beam_count must be > 0");
  path = file;
  sensor = spec;
  if (EndsWith(path, ".gz")) {
    gz = std::make_unique<internal::GzipWriteBuf>(path);
    gz_stream = std::make_unique<std::ostream>(gz.get());
    out = gz_stream.get();
  } else {
    plain.open(path, std::ios::binary | std::ios::trunc);
    if (!plain) throw std::runtime_error(path + ": cannot create");
    out = &plain;
  }
  line = "rackdet-scanlog 1";
  Emit();
  line = "sensor " + sensor.name + " ";
  AppendShortest(&line, sensor.angle_min);
  line.push_back(' ');
  AppendShortest(&line, sensor.angle_increment);
  line += " " + std::to_string(sensor.beam_count) + " ";
  AppendShortest(&line, sensor.range_min);
  line.push_back(' ');
  AppendShortest(&line, sensor.range_max);
  line.push_back(' ');
  AppendShortest(&line, sensor.scan_period);
  Emit();
  if (T_base_sensor != nullptr) {
    line = "mounting ";
    AppendPose(*T_base_sensor);
    Emit();
  }
}

ScanLogWriter::~ScanLogWriter() {
  try {
    Close();
  } catch (...) {
    // A destructor must not throw; call Close() to see write errors.
  }
}

void ScanLogWriter::WriteComment(const std::string& text) {
  Impl& m = *impl_;
  if (m.closed) throw std::logic_error("ScanLogWriter: write after Close()");
  std::size_t start = 0;
  while (true) {
    const std::size_t end = text.find('\n', start);
    m.line = "# " + text.substr(start, end == std::string::npos ? std::string::npos : end - start);
    m.Emit();
    if (end == std::string::npos) break;
    start = end + 1;
  }
}

void ScanLogWriter::Write(const Scan& scan, const std::vector<TruthRack>& truth) {
  Impl& m = *impl_;
  if (m.closed) throw std::logic_error("ScanLogWriter: write after Close()");
  const auto beams = static_cast<std::size_t>(m.sensor.beam_count);
  if (scan.ranges.size() != beams) {
    throw std::invalid_argument("ScanLogWriter: a scan with " + std::to_string(scan.ranges.size()) +
                                " ranges for a sensor of " + std::to_string(beams) + " beams");
  }
  if (!scan.intensities.empty() && scan.intensities.size() != beams) {
    throw std::invalid_argument("ScanLogWriter: " + std::to_string(scan.intensities.size()) +
                                " intensities for a sensor of " + std::to_string(beams) + " beams");
  }
  if (!std::isfinite(scan.stamp)) throw std::invalid_argument("ScanLogWriter: non-finite stamp");
  for (const TruthRack& t : truth) {
    if (!IsToken(t.rack)) {
      throw std::invalid_argument("ScanLogWriter: a rack type must be one word, got '" + t.rack + "'");
    }
  }
  std::string stamp;
  AppendFixed(&stamp, scan.stamp, 6);

  m.line.reserve(16 + 8 * beams);
  m.line = "scan ";
  m.line += stamp;
  for (const float r : scan.ranges) {
    m.line.push_back(' ');
    AppendFixed(&m.line, r, 4);
  }
  m.Emit();
  if (!scan.intensities.empty()) {
    m.line = "intensity ";
    m.line += stamp;
    for (const float v : scan.intensities) {
      m.line.push_back(' ');
      AppendShortest(&m.line, v);
    }
    m.Emit();
  }
  for (const TruthRack& t : truth) {
    m.line = "truth " + stamp + " " + t.rack + " ";
    m.AppendPose(t.T_sensor_rack);
    m.Emit();
  }
}

void ScanLogWriter::WriteOdometry(const OdomSample& odom) {
  Impl& m = *impl_;
  if (m.closed) throw std::logic_error("ScanLogWriter: write after Close()");
  m.line = "odom ";
  AppendFixed(&m.line, odom.stamp, 6);
  m.line.push_back(' ');
  m.AppendPose(odom.T_odom_base);
  m.Emit();
}

void ScanLogWriter::Close() {
  Impl& m = *impl_;
  if (m.closed) return;
  m.closed = true;
  m.out->flush();
  bool ok = static_cast<bool>(*m.out);
  std::string why;
  if (m.gz) {
    if (!m.gz->Close()) {
      ok = false;
      why = m.gz->error();
    }
  } else {
    m.plain.close();
    ok = ok && !m.plain.fail();
  }
  if (!ok) throw std::runtime_error(m.path + ": write failed" + (why.empty() ? "" : ": " + why));
}

}  // namespace rackdet
