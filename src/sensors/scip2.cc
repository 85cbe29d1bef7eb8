#include "rackdet/sensors/scip2.h"

#include <charconv>
#include <cmath>

namespace rackdet::scip2 {
namespace {

bool IsPrintable(std::string_view s) {
  for (const char c : s) {
    if (static_cast<unsigned char>(c) < 0x20 || static_cast<unsigned char>(c) > 0x7E) return false;
  }
  return true;
}

// A data line's checksum is its last character. "KEY:value;" lines sum the bytes before
// the ';' by the protocol, some firmware includes it: both are accepted.
bool LineChecksumOk(std::string_view line) {
  if (line.size() < 2) return false;
  const std::string_view payload = line.substr(0, line.size() - 1);
  const char sum = line.back();
  if (Checksum(payload) == sum) return true;
  return payload.back() == ';' && Checksum(payload.substr(0, payload.size() - 1)) == sum;
}

bool ParseInt(std::string_view s, int* out) {
  if (s.empty()) return false;
  const auto [end, ec] = std::from_chars(s.data(), s.data() + s.size(), *out);
  return ec == std::errc() && end == s.data() + s.size();
}

std::string Digits(int value, int width) {
  std::string s = std::to_string(value);
  if (static_cast<int>(s.size()) < width)
    s.insert(0, static_cast<std::size_t>(width) - s.size(), '0');
  return s;
}

}  // namespace

char Checksum(std::string_view payload) {
  unsigned sum = 0;
  for (const char c : payload) sum += static_cast<unsigned char>(c);
  return static_cast<char>((sum & 0x3Fu) + 0x30u);
}

DecodeResult<std::uint32_t> DecodeValue(std::string_view chars) {
  if (chars.empty() || chars.size() > 5) {
    return DecodeResult<std::uint32_t>::Fail("value of " + std::to_string(chars.size()) +
                                             " characters");
  }
  std::uint32_t v = 0;
  for (const char c : chars) {
    const unsigned u = static_cast<unsigned char>(c);
    if (u < 0x30 || u > 0x6F) {
      return DecodeResult<std::uint32_t>::Fail("character 0x" + std::to_string(u) +
                                               " outside the 6-bit code");
    }
    v = (v << 6) | (u - 0x30u);
  }
  return DecodeResult<std::uint32_t>::Ok(v);
}

std::string EncodeValue(std::uint32_t value, int width) {
  std::string s(static_cast<std::size_t>(width), '0');
  for (int i = width - 1; i >= 0; --i) {
    s[static_cast<std::size_t>(i)] = static_cast<char>((value & 0x3Fu) + 0x30u);
    value >>= 6;
  }
  return s;
}

// ---- ReplyParser

ParseResult ReplyParser::Feed(std::string_view bytes) {
  ParseResult out;
  Feed(bytes, &out);
  return out;
}

void ReplyParser::Feed(std::string_view bytes, ParseResult* out) {
  while (!bytes.empty()) {
    const std::size_t lf = bytes.find('\n');
    const std::string_view piece = bytes.substr(0, lf);
    if (skipping_) {
      // The rest of an overlong line is dropped up to its LF.
    } else if (partial_.size() + piece.size() > options_.max_line_bytes) {
      // Reported once, when the reply it sits in ends.
      partial_.clear();
      skipping_ = true;
      if (error_.empty())
        error_ = "line longer than " + std::to_string(options_.max_line_bytes) + " bytes";
    } else {
      partial_.append(piece);
    }
    if (lf == std::string_view::npos) break;
    bytes.remove_prefix(lf + 1);
    if (skipping_) {
      skipping_ = false;
      ++line_count_;  // a (bad) line of the reply it sits in
      continue;
    }
    OnLine(partial_, out);  // copied out of partial_ where kept: its buffer stays
    partial_.clear();
  }
}

void ReplyParser::Recycle(ParseResult* done) {
  for (Reply& r : done->replies) spare_.push_back(std::move(r));
  done->replies.clear();
  done->errors.clear();
}

void ReplyParser::StartReply() {
  if (!spare_.empty()) {
    current_ = std::move(spare_.back());
    spare_.pop_back();
  }
  current_.echo.clear();
  current_.status.clear();
  data_lines_ = 0;
  line_count_ = 0;
  error_.clear();
}

void ReplyParser::OnLine(std::string_view line, ParseResult* out) {
  if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
  if (line.empty()) {
    if (line_count_ > 0) EndReply(out);
    return;  // a stray empty line between replies is harmless
  }
  ++line_count_;
  if (!error_.empty()) return;  // already dropping this reply
  if (!IsPrintable(line)) {
    error_ = "non-ASCII bytes in line " + std::to_string(line_count_);
    return;
  }
  if (line_count_ > options_.max_lines) {
    error_ = "more than " + std::to_string(options_.max_lines) + " lines";
    return;
  }
  if (line_count_ == 1) {
    current_.echo.assign(line);
  } else if (line_count_ == 2) {
    if (line.size() != 3 || Checksum(line.substr(0, 2)) != line[2]) {
      error_ = "bad status line '" + std::string(line) + "'";
      return;
    }
    current_.status.assign(line.substr(0, 2));
  } else {
    if (!LineChecksumOk(line)) {
      error_ = "checksum error in line " + std::to_string(line_count_);
      return;
    }
    // Into a line kept from a recycled reply where there is one.
    const std::string_view data = line.substr(0, line.size() - 1);
    if (data_lines_ < current_.lines.size()) current_.lines[data_lines_].assign(data);
    else current_.lines.emplace_back(data);
    ++data_lines_;
  }
}

void ReplyParser::EndReply(ParseResult* out) {
  if (error_.empty() && line_count_ < 2) error_ = "reply without a status line";
  if (error_.empty()) {
    current_.lines.resize(data_lines_);
    out->replies.push_back(std::move(current_));
    current_ = Reply{};
  } else {
    const std::string echo = current_.echo.substr(0, 24);
    out->errors.push_back("dropped reply '" + echo + "': " + error_);
  }
  StartReply();
}

void ReplyParser::Reset() {
  partial_.clear();
  skipping_ = false;
  StartReply();
}

std::size_t ReplyParser::buffered() const {
  std::size_t n = partial_.size() + current_.echo.size();
  for (std::size_t i = 0; i < data_lines_; ++i) n += current_.lines[i].size();
  return n;
}

// ---- Parameters

double SensorParameters::StepAngle(int step) const {
  return static_cast<double>(step - afrt) * 2.0 * kPi / static_cast<double>(ares);
}

std::vector<std::pair<std::string, std::string>> ParseFields(const Reply& reply) {
  std::vector<std::pair<std::string, std::string>> fields;
  for (const auto& line : reply.lines) {
    const std::size_t colon = line.find(':');
    if (colon == std::string::npos) continue;
    std::string value = line.substr(colon + 1);
    if (!value.empty() && value.back() == ';') value.pop_back();
    fields.emplace_back(line.substr(0, colon), std::move(value));
  }
  return fields;
}

DecodeResult<SensorParameters> ParseParameters(const Reply& reply) {
  using R = DecodeResult<SensorParameters>;
  if (reply.echo.rfind("PP", 0) != 0) return R::Fail("not a PP reply: '" + reply.echo + "'");
  if (reply.status != "00") return R::Fail("PP status " + reply.status);
  SensorParameters p;
  struct Field {
    const char* key;
    int* value;
    bool seen;
  };
  Field numeric[] = {{"DMIN", &p.dmin, false},    {"DMAX", &p.dmax, false},
                     {"ARES", &p.ares, false},    {"AMIN", &p.amin, false},
                     {"AMAX", &p.amax, false},    {"AFRT", &p.afrt, false},
                     {"SCAN", &p.scan_rpm, false}};
  for (const auto& [key, value] : ParseFields(reply)) {
    if (key == "MODL") p.model = value;
    for (Field& f : numeric) {
      if (key != f.key) continue;
      if (!ParseInt(value, f.value))
        return R::Fail("PP " + key + " is not an integer: '" + value + "'");
      f.seen = true;
    }
  }
  for (const Field& f : numeric) {
    if (!f.seen) return R::Fail(std::string("PP reply without ") + f.key);
  }
  if (p.ares <= 0 || p.amin < 0 || p.amax < p.amin || p.dmax <= p.dmin || p.dmin < 0) {
    return R::Fail("PP geometry impossible (ARES " + std::to_string(p.ares) + ", AMIN " +
                   std::to_string(p.amin) + ", AMAX " + std::to_string(p.amax) + ", DMIN " +
                   std::to_string(p.dmin) + ", DMAX " + std::to_string(p.dmax) + ")");
  }
  return R::Ok(std::move(p));
}

// ---- Measurements

DecodeResult<Measurement> DecodeMeasurement(const Reply& reply) {
  using R = DecodeResult<Measurement>;
  Measurement m;
  std::string error = DecodeMeasurement(reply, &m);
  if (!error.empty()) return R::Fail(std::move(error));
  return R::Ok(std::move(m));
}

std::string DecodeMeasurement(const Reply& reply, Measurement* out) {
  const std::string_view echo = reply.echo;
  const bool md = echo.rfind("MD", 0) == 0;
  const bool gd = echo.rfind("GD", 0) == 0;
  if (!md && !gd) return "not an MD/GD reply: '" + reply.echo + "'";
  if (reply.status != (md ? "99" : "00"))
    return std::string(echo.substr(0, 2)) + " status " + reply.status;
  // GD: start(4) end(4) cluster(2); MD adds skip(1) and remaining count(2).
  Measurement& m = *out;
  m.cluster = 1;
  m.remaining = 0;
  const std::size_t need = md ? 15 : 12;
  if (echo.size() < need || !ParseInt(echo.substr(2, 4), &m.start_step) ||
      !ParseInt(echo.substr(6, 4), &m.end_step) || !ParseInt(echo.substr(10, 2), &m.cluster) ||
      (md && !ParseInt(echo.substr(13, 2), &m.remaining))) {
    return "malformed echo '" + reply.echo + "'";
  }
  if (m.cluster == 0) m.cluster = 1;  // SCIP treats cluster 00 as 1
  if (m.end_step < m.start_step) return "end step before start step in '" + reply.echo + "'";
  if (reply.lines.empty() || reply.lines[0].size() != 4) return "missing timestamp line";
  const auto stamp = DecodeValue(reply.lines[0]);
  if (!stamp) return "timestamp: " + stamp.error;
  m.timestamp = *stamp.value;

  // The data lines are one string of 3-character values cut every 64 characters: a value
  // may straddle two lines (read through a 3-character carry, not a joined copy).
  std::size_t chars = 0;
  for (std::size_t i = 1; i < reply.lines.size(); ++i) chars += reply.lines[i].size();
  const std::size_t count = static_cast<std::size_t>((m.end_step - m.start_step) / m.cluster + 1);
  if (chars != 3 * count) {
    return "expected " + std::to_string(count) + " ranges (" + std::to_string(3 * count) +
           " characters), got " + std::to_string(chars) + " characters";
  }
  m.ranges.resize(count);
  char carry[3];
  std::size_t held = 0, value = 0;
  for (std::size_t i = 1; i < reply.lines.size(); ++i) {
    std::string_view line = reply.lines[i];
    while (!line.empty()) {
      std::string_view chunk;
      if (held == 0 && line.size() >= 3) {
        chunk = line.substr(0, 3);
        line.remove_prefix(3);
      } else {
        while (held < 3 && !line.empty()) {
          carry[held++] = line.front();
          line.remove_prefix(1);
        }
        if (held < 3) break;  // the value goes on in the next line
        chunk = std::string_view(carry, 3);
        held = 0;
      }
      const auto v = DecodeValue(chunk);
      if (!v) return "range " + std::to_string(value) + ": " + v.error;
      m.ranges[value++] = *v.value;
    }
  }
  return {};
}

Scan ToScan(const Measurement& m, const SensorParameters& p) {
  Scan scan;
  ToScan(m, p, &scan);
  return scan;
}

void ToScan(const Measurement& m, const SensorParameters& p, Scan* out) {
  Scan& scan = *out;
  scan.stamp = 0.0;
  scan.intensities.clear();
  const double step = 2.0 * kPi / static_cast<double>(p.ares);
  // A cluster's value stands for its steps together: place the beam at their centre.
  scan.angle_min = p.StepAngle(m.start_step) + 0.5 * static_cast<double>(m.cluster - 1) * step;
  scan.angle_increment = static_cast<double>(m.cluster) * step;
  scan.range_min = p.dmin * 1e-3;
  scan.range_max = p.dmax * 1e-3;
  scan.ranges.resize(m.ranges.size());
  for (std::size_t i = 0; i < m.ranges.size(); ++i) {
    scan.ranges[i] = static_cast<float>(static_cast<double>(m.ranges[i]) * 1e-3);
  }
}

// ---- Encoders

std::string MdCommand(int start_step, int end_step, int cluster, int skip, int count) {
  return "MD" + Digits(start_step, 4) + Digits(end_step, 4) + Digits(cluster, 2) + Digits(skip, 1) +
         Digits(count, 2) + "\n";
}

std::string EncodeReply(std::string_view echo, std::string_view status,
                        const std::vector<std::string>& lines) {
  std::string out(echo);
  out += '\n';
  out += status;
  out += Checksum(status);
  out += '\n';
  for (const auto& line : lines) {
    out += line;
    out += Checksum(line);
    out += '\n';
  }
  out += '\n';
  return out;
}

std::string EncodeFieldsReply(std::string_view echo,
                              const std::vector<std::pair<std::string, std::string>>& fields) {
  std::string out(echo);
  out += "\n00P\n";
  for (const auto& [key, value] : fields) {
    const std::string payload = key + ":" + value;
    out += payload + ";" + Checksum(payload) + "\n";
  }
  out += '\n';
  return out;
}

std::string EncodeParametersReply(const SensorParameters& p) {
  return EncodeFieldsReply("PP", {{"MODL", p.model},
                                  {"DMIN", std::to_string(p.dmin)},
                                  {"DMAX", std::to_string(p.dmax)},
                                  {"ARES", std::to_string(p.ares)},
                                  {"AMIN", std::to_string(p.amin)},
                                  {"AMAX", std::to_string(p.amax)},
                                  {"AFRT", std::to_string(p.afrt)},
                                  {"SCAN", std::to_string(p.scan_rpm)}});
}

std::string EncodeMeasurementReply(std::string_view echo, std::string_view status,
                                   std::uint32_t timestamp_ms,
                                   const std::vector<std::uint32_t>& ranges_mm) {
  std::vector<std::string> lines;
  lines.push_back(EncodeValue(timestamp_ms & (kTimestampModulus - 1), 4));
  std::string data;
  data.reserve(3 * ranges_mm.size());
  for (const std::uint32_t r : ranges_mm) data += EncodeValue(r, 3);
  for (std::size_t i = 0; i < data.size(); i += kDataLineChars) {
    lines.push_back(data.substr(i, kDataLineChars));
  }
  return EncodeReply(echo, status, lines);
}

SensorParameters ParametersForSpec(const SensorSpec& spec) {
  SensorParameters p;
  p.model = spec.name.empty() ? "RACKDET-EMULATOR" : spec.name;
  p.dmin = static_cast<int>(std::lround(spec.range_min * 1e3));
  p.dmax = static_cast<int>(std::lround(spec.range_max * 1e3));
  p.ares = static_cast<int>(std::lround(2.0 * kPi / spec.angle_increment));
  p.amin = 0;
  p.amax = spec.beam_count - 1;
  p.afrt = static_cast<int>(std::lround(-spec.angle_min / spec.angle_increment));
  p.scan_rpm =
      spec.scan_period > 0.0 ? static_cast<int>(std::lround(60.0 / spec.scan_period)) : 2400;
  return p;
}

}  // namespace rackdet::scip2
