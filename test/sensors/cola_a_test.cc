// CoLa-A decoder and encoder: the TiM5xx LMDscandata reply as a test vector, framing,
// garbage, malformed telegrams, and the encoder round trip.
#include "rackdet/sensors/cola_a.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

namespace rackdet {
namespace {

const std::string kSample =
    std::string(RACKDET_SHARED_DIR) + "/data/real/protocol-samples/tim5xx_sRA_LMDscandata.txt";

// The sample holds the telegram's body (the text between STX and ETX).
std::string ReadSampleBody() {
  std::ifstream in(kSample, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  std::string s = os.str();
  while (!s.empty() && (s.back() == '\n' || s.back() == '\r')) s.pop_back();
  return s;
}

#define SKIP_WITHOUT_SAMPLE()                                                            \
  if (!std::filesystem::exists(kSample)) {                                               \
    GTEST_SKIP() << "protocol sample not found at " << kSample << " (../shared absent)"; \
  }

TEST(ColaATest, Tim5xxSampleDecodesToItsFields) {
  SKIP_WITHOUT_SAMPLE();
  const std::string body = ReadSampleBody();
  EXPECT_EQ(cola_a::Tokenize(body).size(), 583u);
  const auto d = cola_a::DecodeScanData(body);
  ASSERT_TRUE(d) << d.error;
  EXPECT_EQ(d.value->type, "sRA");
  EXPECT_EQ(d.value->version, 1u);
  EXPECT_EQ(d.value->device_number, 1u);
  EXPECT_EQ(d.value->serial_number, 0x107375Cu);
  EXPECT_EQ(d.value->device_status, 0u);
  EXPECT_EQ(d.value->telegram_counter, 0x2AD8u);
  EXPECT_EQ(d.value->scan_counter, 0x2ADDu);
  EXPECT_EQ(d.value->time_since_startup_us, 0x7907F6FDu);
  EXPECT_EQ(d.value->time_of_transmission_us, 0x79080660u);
  EXPECT_EQ(d.value->scan_frequency, 1500u);  // 15 Hz
  EXPECT_EQ(d.value->measurement_frequency, 0x36u);
  ASSERT_EQ(d.value->channels16.size(), 1u);
  ASSERT_EQ(d.value->channels8.size(), 1u);
  const cola_a::Channel& dist = d.value->channels16[0];
  EXPECT_EQ(dist.name, "DIST1");
  EXPECT_FLOAT_EQ(dist.scale, 1.0f);
  EXPECT_FLOAT_EQ(dist.offset, 0.0f);
  EXPECT_EQ(dist.start_angle, -450000);  // -45 deg in SICK's frame
  EXPECT_EQ(dist.angle_step, 10000u);    // 1 deg
  ASSERT_EQ(dist.values.size(), 271u);
  EXPECT_EQ(dist.values.front(), 0x116u);
  EXPECT_EQ(dist.values[135], 0x30Fu);
  EXPECT_EQ(dist.values.back(), 0x458u);
  const cola_a::Channel& rssi = d.value->channels8[0];
  EXPECT_EQ(rssi.name, "RSSI1");
  ASSERT_EQ(rssi.values.size(), 271u);
  EXPECT_EQ(rssi.values.front(), 0x9Au);
  EXPECT_EQ(rssi.values.back(), 0xB3u);
}

TEST(ColaATest, Tim5xxSampleIsA271BeamScanFromMinus135To135Degrees) {
  SKIP_WITHOUT_SAMPLE();
  const auto d = cola_a::DecodeScanData(ReadSampleBody());
  ASSERT_TRUE(d) << d.error;
  const auto scan = cola_a::ToScan(*d.value);
  ASSERT_TRUE(scan) << scan.error;
  const Scan& s = *scan.value;
  ASSERT_EQ(s.ranges.size(), 271u);
  EXPECT_NEAR(RadToDeg(s.angle_min), -135.0, 1e-12);
  EXPECT_NEAR(RadToDeg(s.angle_increment), 1.0, 1e-12);
  EXPECT_NEAR(RadToDeg(s.Angle(270)), 135.0, 1e-9);
  EXPECT_FLOAT_EQ(s.ranges.front(), 0.278f);
  EXPECT_FLOAT_EQ(s.ranges[135], 0.783f);  // straight ahead
  EXPECT_FLOAT_EQ(s.ranges.back(), 1.112f);
  ASSERT_EQ(s.intensities.size(), 271u);
  EXPECT_FLOAT_EQ(s.intensities.front(), 154.0f);
  EXPECT_FLOAT_EQ(s.intensities.back(), 179.0f);
  // Seven beams report 0 (no echo) and two 34 mm and 2 mm, below the 0.05 m range_min:
  // those nine are invalid, everything else valid.
  int invalid = 0;
  for (std::size_t i = 0; i < s.ranges.size(); ++i) invalid += s.IsValid(i) ? 0 : 1;
  EXPECT_EQ(invalid, 9);
}

TEST(ColaATest, FramingSurvivesAnyPiecesAndSkipsGarbage) {
  SKIP_WITHOUT_SAMPLE();
  const std::string body = ReadSampleBody();
  const std::string framed =
      "noise" + cola_a::Frame(body) + cola_a::Frame("sEA LMDscandata 1") + "\r\n";
  std::mt19937 rng(42);
  cola_a::TelegramParser parser;
  std::vector<std::string> telegrams;
  std::size_t errors = 0;
  for (std::size_t i = 0; i < framed.size();) {
    const std::size_t n = std::min<std::size_t>(1 + rng() % 97, framed.size() - i);
    auto r = parser.Feed(std::string_view(framed).substr(i, n));
    errors += r.errors.size();
    for (auto& t : r.telegrams) telegrams.push_back(std::move(t));
    i += n;
  }
  ASSERT_EQ(telegrams.size(), 2u);
  EXPECT_EQ(telegrams[0], body);
  EXPECT_EQ(telegrams[1], "sEA LMDscandata 1");
  EXPECT_GE(errors, 2u);  // "noise" and the trailing CR LF, outside telegrams
}

TEST(ColaATest, OverlongAndCutOffTelegramsAreDroppedWithBoundedMemory) {
  cola_a::TelegramParser::Options options;
  options.max_telegram_bytes = 1000;
  cola_a::TelegramParser parser(options);
  auto r = parser.Feed(std::string(1, cola_a::kStx) + std::string(50000, 'A'));
  EXPECT_LE(parser.buffered(), options.max_telegram_bytes);
  r = parser.Feed(std::string(1, cola_a::kEtx) + cola_a::Frame("sEA LMDscandata 1"));
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_NE(r.errors[0].find("longer than"), std::string::npos) << r.errors[0];
  ASSERT_EQ(r.telegrams.size(), 1u);
  // A telegram cut off by the next STX (a reconnecting or confused sender).
  r = parser.Feed("\x02sSN LMDscan" + cola_a::Frame("sEA LMDscandata 1"));
  EXPECT_EQ(r.errors.size(), 1u);
  EXPECT_EQ(r.telegrams.size(), 1u);
}

TEST(ColaATest, MalformedTelegramsFailNamingTheField) {
  SKIP_WITHOUT_SAMPLE();
  const std::string body = ReadSampleBody();
  // Truncated: the DIST1 count promises more values than there are tokens.
  auto d = cola_a::DecodeScanData(body.substr(0, body.find(" 120 122")));
  ASSERT_FALSE(d);
  EXPECT_NE(d.error.find("value count"), std::string::npos) << d.error;
  // A non-hex number in the header.
  std::string bad = body;
  bad.replace(bad.find("2AD8"), 4, "2AX8");
  d = cola_a::DecodeScanData(bad);
  ASSERT_FALSE(d);
  EXPECT_NE(d.error.find("telegram counter"), std::string::npos) << d.error;
  EXPECT_FALSE(cola_a::DecodeScanData("sEA LMDscandata 1"));
  EXPECT_FALSE(cola_a::DecodeScanData(""));
}

TEST(ColaATest, SignedDecimalNumbersAreAccepted) {
  SKIP_WITHOUT_SAMPLE();
  std::string body = ReadSampleBody();
  // The start angle as decimal, as some firmware writes signed fields.
  for (std::size_t pos; (pos = body.find("FFF92230")) != std::string::npos;)
    body.replace(pos, 8, "-450000");
  const auto d = cola_a::DecodeScanData(body);
  ASSERT_TRUE(d) << d.error;
  EXPECT_EQ(d.value->channels16[0].start_angle, -450000);
}

TEST(ColaATest, EncoderRoundTripsThroughTheDecoder) {
  Scan scan;
  scan.angle_min = DegToRad(-135.0);
  scan.angle_increment = DegToRad(0.3333);
  scan.range_min = 0.05;
  scan.range_max = 25.0;
  std::mt19937 rng(42);
  std::uniform_real_distribution<float> range(0.05f, 25.0f);
  scan.ranges.resize(811);
  scan.intensities.resize(811);
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    scan.ranges[i] = i % 50 == 7 ? std::nanf("") : range(rng);
    scan.intensities[i] = static_cast<float>(rng() % 256);
  }
  cola_a::ScanData data = cola_a::ScanDataFromScan(scan);
  data.time_since_startup_us = 0xFFFFFFF0u;
  const std::string body = cola_a::EncodeScanData(data);
  const auto d = cola_a::DecodeScanData(body);
  ASSERT_TRUE(d) << d.error;
  EXPECT_EQ(d.value->time_since_startup_us, 0xFFFFFFF0u);
  const auto back = cola_a::ToScan(*d.value);
  ASSERT_TRUE(back) << back.error;
  ASSERT_EQ(back.value->ranges.size(), scan.ranges.size());
  EXPECT_NEAR(back.value->angle_min, scan.angle_min, DegToRad(0.5e-4));
  EXPECT_NEAR(back.value->angle_increment, scan.angle_increment, DegToRad(0.5e-4));
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    if (std::isnan(scan.ranges[i])) {
      EXPECT_FALSE(back.value->IsValid(i)) << "beam " << i;
    } else {
      EXPECT_NEAR(back.value->ranges[i], scan.ranges[i], 0.0005) << "beam " << i;
      EXPECT_TRUE(back.value->IsValid(i)) << "beam " << i;
    }
    EXPECT_FLOAT_EQ(back.value->intensities[i], scan.intensities[i]) << "beam " << i;
  }
}

TEST(ColaATest, RecycledTelegramsDecodeTheSameIntoTheSameBuffers) {
  // The live input frames into one FrameResult, decodes into one ScanData and Scan, and
  // recycles: each scan decodes as a fresh parser and decoder see it (with and without an
  // RSSI channel, so that the 8-bit channels come and go), and after the first the ranges
  // are the same buffer (nothing allocated per scan).
  std::mt19937 rng(9);
  std::uniform_real_distribution<float> range(0.05f, 25.0f);
  cola_a::TelegramParser parser;
  cola_a::FrameResult framed;
  std::vector<std::string_view> tokens;
  cola_a::ScanData data;
  Scan scan;
  const float* first_ranges = nullptr;
  for (int k = 0; k < 6; ++k) {
    Scan in;
    in.angle_min = DegToRad(-135.0);
    in.angle_increment = DegToRad(0.3333);
    in.range_min = 0.05;
    in.range_max = 25.0;
    in.ranges.resize(811);
    for (float& r : in.ranges) r = range(rng);
    if (k % 2 == 0) {
      in.intensities.resize(811);
      for (float& v : in.intensities) v = static_cast<float>(rng() % 256);
    }
    cola_a::ScanData d = cola_a::ScanDataFromScan(in);
    d.scan_counter = static_cast<std::uint32_t>(k);
    const std::string bytes = "x" + cola_a::Frame(cola_a::EncodeScanData(d));
    parser.Feed(std::string_view(bytes).substr(0, 1234), &framed);
    parser.Feed(std::string_view(bytes).substr(1234), &framed);
    ASSERT_EQ(framed.telegrams.size(), 1u) << "scan " << k;
    ASSERT_EQ(framed.errors.size(), 1u) << "the byte before the telegram";
    const std::string& body = framed.telegrams.front();
    EXPECT_EQ(body, cola_a::EncodeScanData(d));
    ASSERT_EQ(cola_a::DecodeScanData(body, &data, &tokens), "") << "scan " << k;
    const auto fresh = cola_a::DecodeScanData(body);
    ASSERT_TRUE(fresh);
    EXPECT_EQ(data.scan_counter, static_cast<std::uint32_t>(k));
    EXPECT_EQ(data.channels16.size(), fresh.value->channels16.size());
    EXPECT_EQ(data.channels8.size(), fresh.value->channels8.size()) << "scan " << k;
    ASSERT_EQ(cola_a::ToScan(data, {}, &scan), "");
    const auto expected = cola_a::ToScan(*fresh.value);
    ASSERT_TRUE(expected);
    EXPECT_EQ(scan.ranges, expected.value->ranges) << "scan " << k;
    EXPECT_EQ(scan.intensities, expected.value->intensities) << "scan " << k;
    EXPECT_EQ(scan.angle_min, expected.value->angle_min);
    if (k == 1) first_ranges = scan.ranges.data();
    if (k > 1) {
      EXPECT_EQ(scan.ranges.data(), first_ranges) << "scan " << k << ": the ranges were reallocated";
    }
    parser.Recycle(&framed);
    EXPECT_TRUE(framed.telegrams.empty());
  }
}

TEST(ColaATest, ScaledDistancesUseScaleAndOffset) {
  cola_a::ScanData d;
  cola_a::Channel dist;
  dist.name = "DIST1";
  dist.scale = 2.0f;  // LMS5xx long range
  dist.offset = 10.0f;
  dist.start_angle = 900000;
  dist.angle_step = 5000;
  dist.values = {0, 100, 30000};
  d.channels16.push_back(dist);
  const auto scan = cola_a::ToScan(*cola_a::DecodeScanData(cola_a::EncodeScanData(d)).value);
  ASSERT_TRUE(scan) << scan.error;
  EXPECT_NEAR(scan.value->angle_min, 0.0, 1e-12);  // 90 deg SICK is straight ahead
  EXPECT_FLOAT_EQ(scan.value->ranges[1], 0.21f);
  EXPECT_FLOAT_EQ(scan.value->ranges[2], 60.01f);
  EXPECT_NEAR(scan.value->range_max, (65535.0 * 2.0 + 10.0) * 1e-3, 1e-9);
  EXPECT_TRUE(scan.value->intensities.empty());
}

}  // namespace
}  // namespace rackdet
