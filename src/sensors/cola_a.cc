#include "rackdet/sensors/cola_a.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstring>

namespace rackdet::cola_a {
namespace {

constexpr std::size_t kMaxChannelValues = 20000;  // an LMS5xx at 0.0833 deg has 2281
constexpr std::size_t kMaxChannels = 8;

std::string Hex(std::uint32_t v) {
  char buf[16];
  const auto [end, ec] = std::to_chars(buf, buf + sizeof buf, v, 16);
  std::string s(buf, end);
  for (char& c : s) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return s;
}

// Reads the tokens in order; the first failure is kept and later reads return 0.
class TokenReader {
 public:
  explicit TokenReader(const std::vector<std::string_view>& tokens) : tokens_(tokens) {}

  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }
  std::size_t remaining() const { return tokens_.size() - pos_; }

  std::string_view Word(const char* field) {
    if (!ok()) return {};
    if (pos_ >= tokens_.size()) {
      Fail(field, "missing (telegram ends at token " + std::to_string(pos_) + ")");
      return {};
    }
    return tokens_[pos_++];
  }

  // Hexadecimal, or decimal with an explicit sign; the value as 32 bits (two's complement).
  std::uint32_t Number(const char* field) {
    const std::string_view t = Word(field);
    if (!ok()) return 0;
    if (!t.empty() && (t[0] == '+' || t[0] == '-')) {
      long long v = 0;
      const std::string_view digits = t.substr(t[0] == '+' ? 1 : 0);
      const auto [end, ec] = std::from_chars(digits.data(), digits.data() + digits.size(), v, 10);
      if (ec != std::errc() || end != digits.data() + digits.size() || digits.empty()) {
        Fail(field, "not a decimal number: '" + std::string(t) + "'");
        return 0;
      }
      return static_cast<std::uint32_t>(v);
    }
    std::uint32_t v = 0;
    const auto [end, ec] = std::from_chars(t.data(), t.data() + t.size(), v, 16);
    if (ec != std::errc() || end != t.data() + t.size() || t.empty()) {
      Fail(field, "not a hexadecimal number: '" + std::string(t) + "'");
      return 0;
    }
    return v;
  }

  void Fail(const char* field, const std::string& why) {
    if (ok()) error_ = std::string(field) + " (token " + std::to_string(pos_) + "): " + why;
  }

 private:
  const std::vector<std::string_view>& tokens_;
  std::size_t pos_ = 0;
  std::string error_;
};

// Reads the channels into *out's first ones (their buffers reused): how many were read whole.
std::size_t ReadChannelsInto(TokenReader& in, std::uint32_t count, std::vector<Channel>* out) {
  std::size_t used = 0;
  if (count > kMaxChannels) {
    in.Fail("channel count", std::to_string(count) + " channels");
    return used;
  }
  for (std::uint32_t c = 0; c < count && in.ok(); ++c) {
    if (used == out->size()) out->emplace_back();
    Channel& ch = (*out)[used];
    ch.name.assign(in.Word("channel name"));
    ch.scale = FloatFromBits(in.Number("scale factor"));
    ch.offset = FloatFromBits(in.Number("scale offset"));
    ch.start_angle = static_cast<std::int32_t>(in.Number("start angle"));
    ch.angle_step = in.Number("angular step");
    const std::uint32_t n = in.Number("value count");
    if (!in.ok()) return used;
    if (n > kMaxChannelValues || n > in.remaining()) {
      in.Fail("value count",
              std::to_string(n) + " values, " + std::to_string(in.remaining()) + " tokens left");
      return used;
    }
    ch.values.resize(n);
    for (std::uint32_t i = 0; i < n; ++i) ch.values[i] = in.Number("channel value");
    ++used;
  }
  return used;
}

// *out becomes the channels read.
void ReadChannels(TokenReader& in, std::uint32_t count, std::vector<Channel>* out) {
  out->resize(ReadChannelsInto(in, count, out));
}

void AppendChannel(const Channel& ch, std::string* out) {
  *out += ' ' + ch.name + ' ' + Hex(FloatBits(ch.scale)) + ' ' + Hex(FloatBits(ch.offset)) + ' ' +
          Hex(static_cast<std::uint32_t>(ch.start_angle)) + ' ' + Hex(ch.angle_step) + ' ' +
          Hex(static_cast<std::uint32_t>(ch.values.size()));
  for (const std::uint32_t v : ch.values) *out += ' ' + Hex(v);
}

}  // namespace

std::uint32_t FloatBits(float f) {
  std::uint32_t bits = 0;
  std::memcpy(&bits, &f, sizeof bits);
  return bits;
}

float FloatFromBits(std::uint32_t bits) {
  float f = 0.0f;
  std::memcpy(&f, &bits, sizeof f);
  return f;
}

std::string Frame(std::string_view body) {
  std::string out;
  out.reserve(body.size() + 2);
  out += kStx;
  out += body;
  out += kEtx;
  return out;
}

std::vector<std::string_view> Tokenize(std::string_view body) {
  std::vector<std::string_view> tokens;
  Tokenize(body, &tokens);
  return tokens;
}

void Tokenize(std::string_view body, std::vector<std::string_view>* tokens) {
  tokens->clear();
  std::size_t i = 0;
  while (i < body.size()) {
    while (i < body.size() && body[i] == ' ') ++i;
    const std::size_t start = i;
    while (i < body.size() && body[i] != ' ') ++i;
    if (i > start) tokens->push_back(body.substr(start, i - start));
  }
}

// ---- TelegramParser

FrameResult TelegramParser::Feed(std::string_view bytes) {
  FrameResult out;
  Feed(bytes, &out);
  return out;
}

void TelegramParser::Recycle(FrameResult* done) {
  for (std::string& t : done->telegrams) {
    if (spare_.size() < kMaxSpare) spare_.push_back(std::move(t));
  }
  done->telegrams.clear();
  done->errors.clear();
}

void TelegramParser::Feed(std::string_view bytes, FrameResult* result) {
  FrameResult& out = *result;
  auto report_garbage = [&] {
    if (garbage_ > 0) out.errors.push_back(std::to_string(garbage_) + " bytes outside a telegram");
    garbage_ = 0;
  };
  for (const char c : bytes) {
    if (c == kStx) {
      if (in_telegram_) out.errors.push_back("telegram cut off by a new STX");
      report_garbage();
      in_telegram_ = true;
      overlong_ = false;
      body_.clear();
    } else if (!in_telegram_) {
      ++garbage_;
    } else if (c == kEtx) {
      if (overlong_) {
        out.errors.push_back("telegram longer than " + std::to_string(options_.max_telegram_bytes) +
                             " bytes dropped");
      } else {
        out.telegrams.push_back(std::move(body_));
        body_ = std::string();
        if (!spare_.empty()) {  // a recycled body's buffer
          body_.swap(spare_.back());
          spare_.pop_back();
        }
      }
      body_.clear();
      in_telegram_ = false;
      overlong_ = false;
    } else if (!overlong_) {
      if (body_.size() >= options_.max_telegram_bytes) {
        overlong_ = true;
        body_.clear();
        body_.shrink_to_fit();
      } else {
        body_ += c;
      }
    }
  }
  report_garbage();
}

void TelegramParser::Reset() {
  in_telegram_ = false;
  overlong_ = false;
  body_.clear();
  garbage_ = 0;
}

// ---- LMDscandata

const Channel* ScanData::Find(std::string_view name) const {
  for (const auto* list : {&channels16, &channels8}) {
    for (const Channel& ch : *list) {
      if (ch.name == name) return &ch;
    }
  }
  return nullptr;
}

DecodeResult<ScanData> DecodeScanData(std::string_view body) {
  using R = DecodeResult<ScanData>;
  ScanData d;
  std::vector<std::string_view> tokens;
  std::string error = DecodeScanData(body, &d, &tokens);
  if (!error.empty()) return R::Fail(std::move(error));
  return R::Ok(std::move(d));
}

std::string DecodeScanData(std::string_view body, ScanData* out,
                           std::vector<std::string_view>* tokens) {
  Tokenize(body, tokens);
  TokenReader in(*tokens);
  ScanData& d = *out;
  d.type.assign(in.Word("command type"));
  const std::string_view name = in.Word("command name");
  if (!in.ok()) return in.error();
  if ((d.type != "sSN" && d.type != "sRA") || name != "LMDscandata") {
    return "not an LMDscandata scan: '" + d.type + " " + std::string(name) + "'";
  }
  d.version = in.Number("version");
  d.device_number = in.Number("device number");
  d.serial_number = in.Number("serial number");
  const std::uint32_t status_hi = in.Number("device status");
  const std::uint32_t status_lo = in.Number("device status");
  d.device_status = (status_hi << 8) | status_lo;
  d.telegram_counter = in.Number("telegram counter");
  d.scan_counter = in.Number("scan counter");
  d.time_since_startup_us = in.Number("time since start-up");
  d.time_of_transmission_us = in.Number("time of transmission");
  for (int i = 0; i < 4; ++i) in.Number(i < 2 ? "input status" : "output status");
  in.Number("reserved");
  d.scan_frequency = in.Number("scanning frequency");
  d.measurement_frequency = in.Number("measurement frequency");
  const std::uint32_t encoders = in.Number("encoder count");
  if (in.ok() && encoders > 4) in.Fail("encoder count", std::to_string(encoders) + " encoders");
  for (std::uint32_t i = 0; i < encoders && in.ok(); ++i) {
    in.Number("encoder position");
    in.Number("encoder speed");
  }
  ReadChannels(in, in.Number("16-bit channel count"), &d.channels16);
  // Some firmware ends the telegram after the 16-bit channels.
  if (in.ok() && in.remaining() > 0)
    ReadChannels(in, in.Number("8-bit channel count"), &d.channels8);
  else
    d.channels8.clear();
  if (!in.ok()) return in.error();
  return {};
}

DecodeResult<Scan> ToScan(const ScanData& data, const ScanOptions& options) {
  Scan scan;
  std::string error = ToScan(data, options, &scan);
  if (!error.empty()) return DecodeResult<Scan>::Fail(std::move(error));
  return DecodeResult<Scan>::Ok(std::move(scan));
}

std::string ToScan(const ScanData& data, const ScanOptions& options, Scan* out) {
  const Channel* dist = data.Find("DIST1");
  if (dist == nullptr) return "no DIST1 channel";
  if (dist->values.empty()) return "DIST1 has no values";
  Scan& scan = *out;
  scan.stamp = 0.0;
  // SICK's 0 deg is the sensor's right side, REP-103's is ahead: subtract 90 deg.
  scan.angle_min = DegToRad(dist->start_angle * 1e-4) - kPi / 2.0;
  scan.angle_increment = DegToRad(dist->angle_step * 1e-4);
  scan.range_min = options.range_min;
  const double scale = dist->scale, offset = dist->offset;  // [mm]
  scan.range_max = options.range_max > 0.0 ? options.range_max : (65535.0 * scale + offset) * 1e-3;
  scan.ranges.resize(dist->values.size());
  for (std::size_t i = 0; i < dist->values.size(); ++i) {
    scan.ranges[i] = static_cast<float>((dist->values[i] * scale + offset) * 1e-3);
  }
  if (const Channel* rssi = data.Find("RSSI1");
      rssi && rssi->values.size() == dist->values.size()) {
    scan.intensities.resize(rssi->values.size());
    for (std::size_t i = 0; i < rssi->values.size(); ++i) {
      scan.intensities[i] =
          static_cast<float>(rssi->values[i] * static_cast<double>(rssi->scale) + rssi->offset);
    }
  } else {
    scan.intensities.clear();
  }
  return {};
}

std::string EncodeScanData(const ScanData& d) {
  std::string out = d.type + " LMDscandata";
  for (const std::uint32_t v :
       {d.version, d.device_number, d.serial_number, d.device_status >> 8, d.device_status & 0xFFu,
        d.telegram_counter, d.scan_counter, d.time_since_startup_us, d.time_of_transmission_us, 0u,
        0u, 0u, 0u, 0u, d.scan_frequency, d.measurement_frequency, 0u}) {
    out += ' ' + Hex(v);
  }
  out += ' ' + Hex(static_cast<std::uint32_t>(d.channels16.size()));
  for (const Channel& ch : d.channels16) AppendChannel(ch, &out);
  out += ' ' + Hex(static_cast<std::uint32_t>(d.channels8.size()));
  for (const Channel& ch : d.channels8) AppendChannel(ch, &out);
  out += " 0 0 0 0 0";  // no position, name, comment, time, events
  return out;
}

ScanData ScanDataFromScan(const Scan& scan) {
  ScanData d;
  Channel dist;
  dist.name = "DIST1";
  dist.start_angle =
      static_cast<std::int32_t>(std::lround(RadToDeg(scan.angle_min + kPi / 2.0) * 1e4));
  dist.angle_step = static_cast<std::uint32_t>(std::lround(RadToDeg(scan.angle_increment) * 1e4));
  dist.values.resize(scan.ranges.size());
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    const double r = scan.ranges[i];
    std::uint32_t mm = 0;
    if (!std::isfinite(r) || r < scan.range_min) {
      mm = 0;  // SICK sends 0 for "no valid echo", whatever the reason
    } else if (r >= 65.535) {
      mm = 65535;
    } else {
      mm = static_cast<std::uint32_t>(std::lround(r * 1e3));
    }
    dist.values[i] = mm;
  }
  const std::size_t n = dist.values.size();
  const std::int32_t start = dist.start_angle;
  const std::uint32_t step = dist.angle_step;
  d.channels16.push_back(std::move(dist));
  if (!scan.intensities.empty() && scan.intensities.size() == n) {
    Channel rssi;
    rssi.name = "RSSI1";
    rssi.start_angle = start;
    rssi.angle_step = step;
    float peak = 0.0f;
    for (const float v : scan.intensities) {
      if (std::isfinite(v)) peak = std::max(peak, v);
    }
    rssi.scale = peak > 255.0f ? peak / 255.0f : 1.0f;  // 8 bits
    rssi.values.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const float v = scan.intensities[i];
      rssi.values[i] = std::isfinite(v) && v > 0.0f
                           ? static_cast<std::uint32_t>(std::min(255L, std::lround(v / rssi.scale)))
                           : 0u;
    }
    d.channels8.push_back(std::move(rssi));
  }
  return d;
}

}  // namespace rackdet::cola_a
