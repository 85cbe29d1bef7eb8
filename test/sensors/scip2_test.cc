// SCIP 2.0 decoder and encoder: the captured and constructed Hokuyo replies as test
// vectors, checksums, resynchronisation after corruption, and encoder round trips.
#include "rackdet/sensors/scip2.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include "rackdet/sensors/sensor_clock.h"

namespace rackdet {
namespace {

const std::string kSamples = std::string(RACKDET_SHARED_DIR) + "/data/real/protocol-samples/";

std::string ReadSample(const std::string& name) {
  std::ifstream in(kSamples + name, std::ios::binary);
  std::ostringstream os;
  os << in.rdbuf();
  return os.str();
}

#define SKIP_WITHOUT_SAMPLES()                                                             \
  if (!std::filesystem::exists(kSamples)) {                                                \
    GTEST_SKIP() << "protocol samples not found at " << kSamples << " (../shared absent)"; \
  }

scip2::Reply ParseOne(const std::string& bytes) {
  scip2::ReplyParser parser;
  scip2::ParseResult r = parser.Feed(bytes);
  EXPECT_TRUE(r.errors.empty()) << r.errors.front();
  EXPECT_EQ(r.replies.size(), 1u);
  return r.replies.empty() ? scip2::Reply{} : r.replies.front();
}

TEST(Scip2Test, ChecksumAndValueCoding) {
  EXPECT_EQ(scip2::Checksum("00"), 'P');
  EXPECT_EQ(scip2::Checksum("99"), 'b');
  EXPECT_EQ(*scip2::DecodeValue("0?X").value, 1000u);
  EXPECT_EQ(*scip2::DecodeValue("4SAF").value, 0x123456u);
  EXPECT_FALSE(scip2::DecodeValue("0~X"));  // '~' is outside the 6-bit code
  for (const std::uint32_t v : {0u, 1u, 1000u, 65533u, 262143u}) {
    EXPECT_EQ(*scip2::DecodeValue(scip2::EncodeValue(v, 3)).value, v);
  }
  EXPECT_EQ(scip2::MdCommand(0, 1080), "MD0000108001000\n");
  EXPECT_EQ(scip2::MdCommand(44, 725, 2, 0, 5), "MD0044072502005\n");
}

TEST(Scip2Test, ConstructedGdSampleDecodesToItsValues) {
  SKIP_WITHOUT_SAMPLES();
  const scip2::Reply reply = ParseOne(ReadSample("scip_GD_reply_constructed_example.txt"));
  EXPECT_EQ(reply.echo, "GD0384038601");
  EXPECT_EQ(reply.status, "00");
  const auto m = scip2::DecodeMeasurement(reply);
  ASSERT_TRUE(m) << m.error;
  EXPECT_EQ(m.value->timestamp, 0x123456u);
  EXPECT_EQ(m.value->start_step, 384);
  EXPECT_EQ(m.value->end_step, 386);
  EXPECT_EQ(m.value->cluster, 1);
  EXPECT_EQ(m.value->ranges, (std::vector<std::uint32_t>{1000, 1234, 5432}));

  const auto pp =
      scip2::ParseParameters(ParseOne(ReadSample("scip_PP_reply_constructed_URG-04LX.txt")));
  ASSERT_TRUE(pp) << pp.error;
  const Scan scan = scip2::ToScan(*m.value, *pp.value);
  EXPECT_NEAR(scan.angle_min, 0.0, 1e-12);  // step 384 is AFRT, straight ahead
  EXPECT_NEAR(scan.angle_increment, 2.0 * kPi / 1024.0, 1e-15);
  ASSERT_EQ(scan.ranges.size(), 3u);
  EXPECT_FLOAT_EQ(scan.ranges[0], 1.0f);
  EXPECT_FLOAT_EQ(scan.ranges[1], 1.234f);
  EXPECT_FLOAT_EQ(scan.ranges[2], 5.432f);
  EXPECT_DOUBLE_EQ(scan.range_min, 0.02);
  EXPECT_DOUBLE_EQ(scan.range_max, 5.6);
}

TEST(Scip2Test, ConstructedPpSampleGivesTheUrg04lxGeometry) {
  SKIP_WITHOUT_SAMPLES();
  const auto pp =
      scip2::ParseParameters(ParseOne(ReadSample("scip_PP_reply_constructed_URG-04LX.txt")));
  ASSERT_TRUE(pp) << pp.error;
  const scip2::SensorParameters& p = *pp.value;
  EXPECT_EQ(p.model, "URG-04LX(Hokuyo Automatic Co.,Ltd.)");
  EXPECT_EQ(p.dmin, 20);
  EXPECT_EQ(p.dmax, 5600);
  EXPECT_EQ(p.ares, 1024);
  EXPECT_EQ(p.amin, 44);
  EXPECT_EQ(p.amax, 725);
  EXPECT_EQ(p.afrt, 384);
  EXPECT_EQ(p.scan_rpm, 600);
  EXPECT_EQ(p.beam_count(), 682);
  EXPECT_NEAR(RadToDeg(p.StepAngle(44)), -340.0 * 360.0 / 1024.0, 1e-12);  // -119.53 deg
  EXPECT_NEAR(RadToDeg(p.StepAngle(725)), 341.0 * 360.0 / 1024.0, 1e-12);
  EXPECT_DOUBLE_EQ(p.scan_period(), 0.1);
}

TEST(Scip2Test, CapturedVvAndBmRepliesParse) {
  SKIP_WITHOUT_SAMPLES();
  const scip2::Reply vv = ParseOne(ReadSample("scip_VV_reply_URG-04LX-UG01_captured.txt"));
  EXPECT_EQ(vv.status, "00");
  const auto fields = scip2::ParseFields(vv);
  const std::vector<std::pair<std::string, std::string>> expected = {
      {"VEND", "Hokuyo Automatic Co.,Ltd."},
      {"PROD", "SOKUIKI Sensor URG-04LX-UG01(Simple-URG)"},
      {"FIRM", "3.4.03(17/Dec./2012)"},
      {"PROT", "SCIP 2.0"},
      {"SERI", "H1510998"}};
  EXPECT_EQ(fields, expected);

  const scip2::Reply bm = ParseOne(ReadSample("scip_BM_reply_already_on_captured.txt"));
  EXPECT_EQ(bm.echo, "BM");
  EXPECT_EQ(bm.status, "02");  // already on
  EXPECT_TRUE(bm.lines.empty());
}

TEST(Scip2Test, BytesInAnyPiecesGiveTheSameReplies) {
  SKIP_WITHOUT_SAMPLES();
  const std::string all = ReadSample("scip_VV_reply_URG-04LX-UG01_captured.txt") +
                          ReadSample("scip_PP_reply_constructed_URG-04LX.txt") +
                          ReadSample("scip_GD_reply_constructed_example.txt");
  scip2::ReplyParser parser;
  std::vector<scip2::Reply> replies;
  for (const char c : all) {
    auto r = parser.Feed(std::string_view(&c, 1));
    EXPECT_TRUE(r.errors.empty());
    for (auto& reply : r.replies) replies.push_back(std::move(reply));
  }
  ASSERT_EQ(replies.size(), 3u);
  EXPECT_EQ(replies[0].echo, "VV");
  EXPECT_EQ(replies[1].echo, "PP");
  EXPECT_EQ(replies[2].echo, "GD0384038601");
  EXPECT_EQ(parser.buffered(), 0u);
}

TEST(Scip2Test, BadChecksumDropsTheReplyAndTheNextOneDecodes) {
  SKIP_WITHOUT_SAMPLES();
  const std::string good = ReadSample("scip_GD_reply_constructed_example.txt");
  std::string bad = good;
  bad[bad.find("0?X") + 1] = '@';  // one range character changed: its line's sum no longer matches
  scip2::ReplyParser parser;
  const auto r = parser.Feed(bad + good);
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_NE(r.errors[0].find("checksum"), std::string::npos) << r.errors[0];
  ASSERT_EQ(r.replies.size(), 1u);
  EXPECT_EQ(scip2::DecodeMeasurement(r.replies[0]).value->ranges[0], 1000u);

  std::string bad_status = good;
  bad_status[bad_status.find("00P") + 2] = 'Q';
  const auto s = scip2::ReplyParser().Feed(bad_status);
  EXPECT_EQ(s.replies.size(), 0u);
  EXPECT_EQ(s.errors.size(), 1u);
}

TEST(Scip2Test, GarbageIsCountedAndBoundedThenParsingResumes) {
  SKIP_WITHOUT_SAMPLES();
  const std::string good = ReadSample("scip_GD_reply_constructed_example.txt");
  scip2::ReplyParser::Options options;
  options.max_line_bytes = 256;
  scip2::ReplyParser parser(options);
  std::mt19937 rng(42);
  std::string garbage(100000, '\0');
  for (char& c : garbage) c = static_cast<char>('A' + rng() % 26);  // no LF: one endless line
  auto r = parser.Feed(garbage);
  EXPECT_TRUE(r.replies.empty());
  EXPECT_LE(parser.buffered(), options.max_line_bytes);
  r = parser.Feed("\n\n" + good);
  ASSERT_EQ(r.errors.size(), 1u);
  EXPECT_NE(r.errors[0].find("longer than"), std::string::npos) << r.errors[0];
  ASSERT_EQ(r.replies.size(), 1u);
  EXPECT_EQ(r.replies[0].echo, "GD0384038601");

  // Binary junk with line ends in it is dropped the same way.
  std::string junk(300, '\0');
  for (char& c : junk) c = static_cast<char>(rng() & 0xFF);
  r = parser.Feed(junk + "\n\n" + good);
  EXPECT_GE(r.errors.size(), 1u);
  ASSERT_GE(r.replies.size(), 1u);
  EXPECT_EQ(r.replies.back().echo, "GD0384038601");
}

TEST(Scip2Test, MeasurementEncoderRoundTripsThroughTheDecoder) {
  std::mt19937 rng(42);
  std::vector<std::uint32_t> ranges(1081);
  for (auto& r : ranges) r = rng() % 262144;  // the whole 18-bit range
  const std::string bytes =
      scip2::EncodeMeasurementReply("MD0000108001000", "99", 0xABCDEF, ranges);
  // Data lines carry 64 characters plus the checksum.
  std::istringstream lines(bytes);
  std::string line;
  int count = 0;
  while (std::getline(lines, line)) {
    EXPECT_LE(line.size(), scip2::kDataLineChars + 1);
    ++count;
  }
  EXPECT_EQ(count, 2 + 1 + (1081 * 3 + 63) / 64 + 1);  // echo, status, stamp, data, blank
  const scip2::Reply reply = ParseOne(bytes);
  const auto m = scip2::DecodeMeasurement(reply);
  ASSERT_TRUE(m) << m.error;
  EXPECT_EQ(m.value->timestamp, 0xABCDEFu);
  EXPECT_EQ(m.value->ranges, ranges);
  EXPECT_EQ(m.value->remaining, 0);
}

TEST(Scip2Test, RecycledRepliesDecodeTheSameIntoTheSameBuffers) {
  // The live input feeds into one ParseResult, decodes into one Measurement and Scan, and
  // recycles: each scan decodes as a fresh parser and decoder see it, and after the first
  // the lines, ranges and scan are the same buffers (nothing allocated per scan). The scans
  // differ in their values and in where a value straddles two lines (1081 and 1080 beams).
  std::mt19937 rng(5);
  scip2::SensorParameters p;
  p.dmin = 20, p.dmax = 30000, p.ares = 1440, p.amin = 0, p.amax = 1080, p.afrt = 540;
  p.scan_rpm = 2400;
  scip2::ReplyParser parser;
  scip2::ParseResult parsed;
  scip2::Measurement m;
  Scan scan;
  // Two replies take turns: one being filled while the other is read.
  const char* lines_of[2] = {nullptr, nullptr};
  const float* first_ranges = nullptr;
  for (int k = 0; k < 6; ++k) {
    const int end = k % 2 ? 1079 : 1080;
    std::vector<std::uint32_t> ranges(static_cast<std::size_t>(end + 1));
    for (auto& r : ranges) r = rng() % 262144;
    const std::string echo = "MD0000" + std::to_string(end) + "01000";
    const std::string bytes =
        scip2::EncodeMeasurementReply(echo, "99", 1000u + static_cast<std::uint32_t>(k), ranges);
    // In two pieces, cut inside a data line.
    parser.Feed(std::string_view(bytes).substr(0, 777), &parsed);
    parser.Feed(std::string_view(bytes).substr(777), &parsed);
    ASSERT_TRUE(parsed.errors.empty()) << parsed.errors.front();
    ASSERT_EQ(parsed.replies.size(), 1u);
    const scip2::Reply& reply = parsed.replies.front();
    const scip2::Reply fresh = ParseOne(bytes);
    EXPECT_EQ(reply.echo, fresh.echo);
    EXPECT_EQ(reply.status, fresh.status);
    EXPECT_EQ(reply.lines, fresh.lines) << "scan " << k;
    ASSERT_EQ(scip2::DecodeMeasurement(reply, &m), "") << "scan " << k;
    EXPECT_EQ(m.ranges, ranges) << "scan " << k;
    EXPECT_EQ(m.timestamp, 1000u + static_cast<std::uint32_t>(k));
    scip2::ToScan(m, p, &scan);
    const Scan expected = scip2::ToScan(*scip2::DecodeMeasurement(fresh).value, p);
    EXPECT_EQ(scan.ranges, expected.ranges);
    EXPECT_EQ(scan.angle_min, expected.angle_min);
    EXPECT_EQ(scan.angle_increment, expected.angle_increment);
    if (k == 1 || k == 2) lines_of[k - 1] = reply.lines[1].data();
    if (k == 2) first_ranges = scan.ranges.data();
    if (k > 2) {
      EXPECT_EQ(reply.lines[1].data(), lines_of[(k - 1) % 2])
          << "scan " << k << ": a line was reallocated";
      EXPECT_EQ(scan.ranges.data(), first_ranges) << "scan " << k << ": the ranges were reallocated";
    }
    parser.Recycle(&parsed);
    EXPECT_TRUE(parsed.replies.empty());
  }
}

TEST(Scip2Test, ParametersRoundTripAndMatchASpec) {
  SensorSpec ust;
  ust.name = "UST-10LX";
  ust.angle_min = DegToRad(-135.0);
  ust.angle_increment = DegToRad(0.25);
  ust.beam_count = 1081;
  ust.range_min = 0.02;
  ust.range_max = 30.0;
  ust.scan_period = 0.025;
  const scip2::SensorParameters p = scip2::ParametersForSpec(ust);
  EXPECT_EQ(p.ares, 1440);
  EXPECT_EQ(p.amin, 0);
  EXPECT_EQ(p.amax, 1080);
  EXPECT_EQ(p.afrt, 540);
  EXPECT_EQ(p.scan_rpm, 2400);
  EXPECT_NEAR(p.StepAngle(0), ust.angle_min, 1e-12);

  const auto back = scip2::ParseParameters(ParseOne(scip2::EncodeParametersReply(p)));
  ASSERT_TRUE(back) << back.error;
  EXPECT_EQ(back.value->model, "UST-10LX");
  EXPECT_EQ(back.value->dmin, 20);
  EXPECT_EQ(back.value->dmax, 30000);
  EXPECT_EQ(back.value->afrt, 540);
}

TEST(Scip2Test, ErrorCodesBelowDminAreInvalidBeams) {
  scip2::SensorParameters p;
  p.dmin = 20;
  p.dmax = 30000;
  p.ares = 1440;
  p.amin = 0;
  p.amax = 1080;
  p.afrt = 540;
  scip2::Measurement m;
  m.start_step = 540;
  m.end_step = 542;
  m.ranges = {1, 1500, 65533};  // error code, a distance, beyond DMAX
  const Scan scan = scip2::ToScan(m, p);
  EXPECT_FALSE(scan.IsValid(0));
  EXPECT_FLOAT_EQ(scan.ranges[0], 0.001f);  // kept raw, below range_min
  EXPECT_TRUE(scan.IsValid(1));
  EXPECT_FALSE(scan.IsValid(2));
}

TEST(Scip2Test, MalformedMeasurementsFailWithAReason) {
  const std::vector<std::uint32_t> two = {1000, 2000};
  // Three steps requested, two values sent.
  auto m = scip2::DecodeMeasurement(
      ParseOne(scip2::EncodeMeasurementReply("GD0000000201", "00", 5, two)));
  ASSERT_FALSE(m);
  EXPECT_NE(m.error.find("expected 3 ranges"), std::string::npos) << m.error;
  m = scip2::DecodeMeasurement(ParseOne(scip2::EncodeReply("MD0000000201000", "0E")));
  EXPECT_FALSE(m);
  const auto pp =
      scip2::ParseParameters(ParseOne(scip2::EncodeFieldsReply("PP", {{"DMIN", "20"}})));
  ASSERT_FALSE(pp);
  EXPECT_NE(pp.error.find("without"), std::string::npos) << pp.error;
}

TEST(SensorClockTest, FollowsTheLeastLatencyAcrossTheCounterWrap) {
  // A 24-bit millisecond counter that starts 2 s before its wrap; host = sensor + 100 s.
  SensorClock clock(scip2::kTimestampModulus, 1e-3);
  const std::uint64_t start = scip2::kTimestampModulus - 2000;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> latency(0.002, 0.030);
  double last = -1e9;
  double fast_host = 0.0;
  for (int k = 0; k < 200; ++k) {
    const std::uint64_t counter =
        (start + 25u * static_cast<std::uint64_t>(k)) % scip2::kTimestampModulus;
    const double true_host =
        100.0 + 1e-3 * static_cast<double>(start + 25u * static_cast<std::uint64_t>(k));
    const double lat = k == 10 ? 0.001 : latency(rng);  // one fast delivery at k = 10
    const double mapped = clock.Map(counter, true_host + lat);
    EXPECT_GT(mapped, last) << "k " << k;  // monotonic through the wrap at k = 80
    last = mapped;
    if (k == 10) fast_host = true_host + lat;
    if (k >= 10 && k < 150) {
      // The fastest delivery's offset, crept up by max_drift (2e-4) per host second since
      // (until k = 150 the creep stays below the 2 ms least latency of the others).
      const double expected = 0.001 + 2e-4 * (true_host + lat - fast_host);
      EXPECT_NEAR(mapped - true_host, expected, 1e-7) << "k " << k;
    }
  }
}

}  // namespace
}  // namespace rackdet
