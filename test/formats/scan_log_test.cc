#include "rackdet/formats/scan_log.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <limits>
#include <random>
#include <sstream>
#include <streambuf>
#include <string>
#include <system_error>
#include <vector>

#include <gtest/gtest.h>

namespace rackdet {
namespace {

namespace fs = std::filesystem;

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kNan = std::numeric_limits<float>::quiet_NaN();

std::string TempPath(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / "rackdet_scan_log_test";
  fs::create_directories(dir);
  return (dir / name).string();
}

SensorSpec TestSensor(int beams = 8) {
  SensorSpec s;
  s.name = "test-lidar";
  s.angle_min = -2.35619449;
  s.angle_increment = 4.71238898 / (beams - 1);
  s.beam_count = beams;
  s.range_min = 0.05;
  s.range_max = 30.0;
  s.scan_period = 0.025;
  return s;
}

/// Scans with random ranges, some inf and nan, intensities on every other scan and 0..2
/// truth racks each, from a fixed seed.
struct Recording {
  std::vector<Scan> scans;
  std::vector<std::vector<TruthRack>> truth;
};

Recording MakeRecording(const SensorSpec& s, int count, std::uint32_t seed = 42) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<float> range(0.02f, 35.0f);
  std::uniform_real_distribution<double> pos(-5.0, 5.0), yaw(-kPi, kPi);
  std::uniform_int_distribution<int> kind(0, 9), racks(0, 2);
  Recording rec;
  for (int k = 0; k < count; ++k) {
    Scan scan;
    scan.stamp = 1700000000.0 + 0.025 * k + 0.000001 * (k % 7);
    scan.angle_min = s.angle_min;
    scan.angle_increment = s.angle_increment;
    scan.range_min = s.range_min;
    scan.range_max = s.range_max;
    for (int i = 0; i < s.beam_count; ++i) {
      const int c = kind(rng);
      scan.ranges.push_back(c == 0 ? kInf : c == 1 ? kNan : range(rng));
      if (k % 2 == 0) scan.intensities.push_back(range(rng) * 100.0f);
    }
    std::vector<TruthRack> truth;
    const int n = racks(rng);
    for (int j = 0; j < n; ++j) {
      truth.push_back({j == 0 ? "rack-a" : "rack-b", Pose2(pos(rng), pos(rng), yaw(rng))});
    }
    rec.scans.push_back(std::move(scan));
    rec.truth.push_back(std::move(truth));
  }
  return rec;
}

void WriteRecording(const std::string& path, const SensorSpec& s, const Recording& rec) {
  ScanLogWriter w(path, s);
  w.WriteComment("written by scan_log_test\nsecond comment line");
  for (std::size_t k = 0; k < rec.scans.size(); ++k) w.Write(rec.scans[k], rec.truth[k]);
  w.Close();
}

/// The range as the writer keeps it: 4 decimals.
void ExpectRangeNear(float expected, float actual, std::size_t scan, std::size_t beam) {
  if (std::isnan(expected)) {
    EXPECT_TRUE(std::isnan(actual)) << "scan " << scan << " beam " << beam << ": " << actual;
  } else if (std::isinf(expected)) {
    EXPECT_EQ(expected, actual) << "scan " << scan << " beam " << beam;
  } else {
    EXPECT_NEAR(expected, actual, 0.5e-4 + 4e-6) << "scan " << scan << " beam " << beam;
  }
}

void ExpectSameRecording(const SensorSpec& s, const Recording& rec, ScanSource& src) {
  ASSERT_EQ(src.sensors().size(), 1u);
  const SensorSpec got = src.sensors()[0];
  EXPECT_EQ(got.name, s.name);
  // The sensor line is written exactly (shortest round-trip form).
  EXPECT_EQ(got.angle_min, s.angle_min);
  EXPECT_EQ(got.angle_increment, s.angle_increment);
  EXPECT_EQ(got.beam_count, s.beam_count);
  EXPECT_EQ(got.range_min, s.range_min);
  EXPECT_EQ(got.range_max, s.range_max);
  EXPECT_EQ(got.scan_period, s.scan_period);
  for (std::size_t k = 0; k < rec.scans.size(); ++k) {
    const auto r = src.Next();
    ASSERT_TRUE(r.has_value()) << "log ended after " << k << " scans";
    EXPECT_EQ(r->sensor, s.name);
    EXPECT_NEAR(r->scan.stamp, rec.scans[k].stamp, 0.5e-6);
    EXPECT_EQ(r->scan.angle_min, s.angle_min);
    EXPECT_EQ(r->scan.angle_increment, s.angle_increment);
    EXPECT_EQ(r->scan.range_min, s.range_min);
    EXPECT_EQ(r->scan.range_max, s.range_max);
    ASSERT_EQ(r->scan.ranges.size(), rec.scans[k].ranges.size());
    for (std::size_t i = 0; i < r->scan.ranges.size(); ++i) {
      ExpectRangeNear(rec.scans[k].ranges[i], r->scan.ranges[i], k, i);
    }
    // Intensities are written exactly.
    ASSERT_EQ(r->scan.intensities.size(), rec.scans[k].intensities.size()) << "scan " << k;
    for (std::size_t i = 0; i < r->scan.intensities.size(); ++i) {
      EXPECT_EQ(r->scan.intensities[i], rec.scans[k].intensities[i]) << "scan " << k << " beam " << i;
    }
    ASSERT_EQ(r->truth.size(), rec.truth[k].size()) << "scan " << k;
    for (std::size_t j = 0; j < r->truth.size(); ++j) {
      EXPECT_EQ(r->truth[j].rack, rec.truth[k][j].rack);
      EXPECT_NEAR(r->truth[j].T_sensor_rack.x, rec.truth[k][j].T_sensor_rack.x, 0.5e-6);
      EXPECT_NEAR(r->truth[j].T_sensor_rack.y, rec.truth[k][j].T_sensor_rack.y, 0.5e-6);
      EXPECT_NEAR(r->truth[j].T_sensor_rack.yaw, rec.truth[k][j].T_sensor_rack.yaw, 0.5e-6);
    }
  }
  EXPECT_FALSE(src.Next().has_value()) << "more scans than written";
  EXPECT_FALSE(src.Next().has_value()) << "Next() after the end must stay at the end";
}

std::string ReadFile(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

TEST(ScanLogTest, RoundTripPlain) {
  const SensorSpec s = TestSensor(37);
  const Recording rec = MakeRecording(s, 25);
  const std::string path = TempPath("round_trip.log");
  WriteRecording(path, s, rec);
  auto src = OpenScanLog(path);
  EXPECT_EQ(src->path(), path);
  ExpectSameRecording(s, rec, *src);
}

TEST(ScanLogTest, ReadingIntoOneRecordGivesWhatNextGivesAndKeepsItsBuffers) {
  // Next(LogRecord*) fills the same record again (the daemon's replay reads this way, so
  // that a scan allocates nothing): the same records as Next(), nothing left over from the
  // record before (intensities and truth come and go), the ranges in the same buffer.
  const SensorSpec s = TestSensor(29);
  const Recording rec = MakeRecording(s, 20, 11);
  const std::string path = TempPath("into_one_record.log");
  WriteRecording(path, s, rec);
  auto fresh = OpenScanLog(path);
  auto reused = OpenScanLog(path);
  LogRecord r;
  const float* buffer = nullptr;
  int with_intensities = 0, without = 0;
  for (std::size_t k = 0; k < rec.scans.size(); ++k) {
    const auto expected = fresh->Next();
    ASSERT_TRUE(expected.has_value());
    ASSERT_TRUE(reused->Next(&r)) << "scan " << k;
    EXPECT_EQ(r.sensor, expected->sensor);
    EXPECT_EQ(r.line, expected->line);
    EXPECT_EQ(r.scan.stamp, expected->scan.stamp);
    ASSERT_EQ(r.scan.ranges.size(), expected->scan.ranges.size());
    EXPECT_EQ(0, std::memcmp(r.scan.ranges.data(), expected->scan.ranges.data(),
                             r.scan.ranges.size() * sizeof(float)))
        << "scan " << k;
    EXPECT_EQ(r.scan.intensities, expected->scan.intensities) << "scan " << k;
    (r.scan.intensities.empty() ? without : with_intensities) += 1;
    ASSERT_EQ(r.truth.size(), expected->truth.size()) << "scan " << k;
    for (std::size_t j = 0; j < r.truth.size(); ++j) {
      EXPECT_EQ(r.truth[j].rack, expected->truth[j].rack);
      EXPECT_EQ(r.truth[j].T_sensor_rack.x, expected->truth[j].T_sensor_rack.x);
    }
    if (k == 0) buffer = r.scan.ranges.data();
    EXPECT_EQ(r.scan.ranges.data(), buffer) << "scan " << k << ": the ranges were reallocated";
  }
  EXPECT_GT(with_intensities, 0);
  EXPECT_GT(without, 0);
  EXPECT_FALSE(reused->Next(&r));
  EXPECT_FALSE(fresh->Next().has_value());
}

TEST(ScanLogTest, RewritingWhatWasReadGivesTheSameBytes) {
  // Exact to the written precision: a second write of the read data changes nothing.
  const SensorSpec s = TestSensor(21);
  const Recording rec = MakeRecording(s, 10, 7);
  const std::string a = TempPath("first.log"), b = TempPath("second.log");
  WriteRecording(a, s, rec);
  auto src = OpenScanLog(a);
  Recording again;
  while (auto r = src->Next()) {
    again.scans.push_back(r->scan);
    again.truth.push_back(r->truth);
  }
  WriteRecording(b, s, again);
  EXPECT_EQ(ReadFile(a), ReadFile(b));
}

TEST(ScanLogTest, WritesInfAndNanLiterally) {
  const SensorSpec s = TestSensor(3);
  const std::string path = TempPath("literal.log");
  {
    ScanLogWriter w(path, s);
    Scan scan;
    scan.stamp = 2.5;
    scan.ranges = {1.23456f, kInf, kNan};
    w.Write(scan, {{"rack-a", Pose2(1.0, -0.5, 0.25)}});
  }
  const std::string text = ReadFile(path);
  EXPECT_NE(text.find("\nscan 2.500000 1.2346 inf nan\n"), std::string::npos) << text;
  EXPECT_NE(text.find("\ntruth 2.500000 rack-a 1.000000 -0.500000 0.250000\n"), std::string::npos) << text;
  EXPECT_EQ(text.rfind("rackdet-scanlog 1\nsensor test-lidar ", 0), 0u) << text;
}

TEST(ScanLogTest, RoundTripGzip) {
  const SensorSpec s = TestSensor(64);
  const Recording rec = MakeRecording(s, 40, 3);
  const std::string path = TempPath("round_trip.log.gz");
  WriteRecording(path, s, rec);
  const std::string bytes = ReadFile(path);
  ASSERT_GE(bytes.size(), 2u);
  EXPECT_EQ(static_cast<unsigned char>(bytes[0]), 0x1f) << "a .gz path must be written gzip";
  EXPECT_EQ(static_cast<unsigned char>(bytes[1]), 0x8b);
  auto src = OpenScanLog(path);
  ExpectSameRecording(s, rec, *src);
}

TEST(ScanLogTest, GzipIsDetectedByContentNotByName) {
  const SensorSpec s = TestSensor(16);
  const Recording rec = MakeRecording(s, 12, 5);
  const std::string gz = TempPath("by_content.log.gz"), renamed = TempPath("by_content.txt");
  WriteRecording(gz, s, rec);
  fs::copy_file(gz, renamed, fs::copy_options::overwrite_existing);
  auto src = OpenScanLog(renamed);
  ExpectSameRecording(s, rec, *src);
}

TEST(ScanLogTest, TruncatedGzipIsAnErrorNotASilentEnd) {
  const SensorSpec s = TestSensor(200);
  const Recording rec = MakeRecording(s, 50, 9);
  const std::string gz = TempPath("whole.log.gz"), cut = TempPath("cut.log.gz");
  WriteRecording(gz, s, rec);
  const std::string bytes = ReadFile(gz);
  {
    std::ofstream f(cut, std::ios::binary);
    f.write(bytes.data(), static_cast<std::streamsize>(bytes.size() / 2));
  }
  auto read_all = [&] {
    auto src = OpenScanLog(cut);
    while (src->Next()) {
    }
  };
  // Cut mid-stream the last line is either short (a range count error) or the gzip
  // stream ends early; both are FormatErrors naming the file.
  try {
    read_all();
    FAIL() << "a truncated gzip log read to the end without an error";
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), cut);
    EXPECT_GT(e.line(), 2u);
  }
}

TEST(ScanLogTest, MissingFileThrowsRuntimeError) {
  EXPECT_THROW(OpenScanLog(TempPath("does_not_exist.log")), std::runtime_error);
  EXPECT_THROW(OpenScanLog(::testing::TempDir()), std::runtime_error) << "a directory";
}

TEST(ScanLogTest, WriterRejectsAScanOfTheWrongBeamCount) {
  ScanLogWriter w(TempPath("reject.log"), TestSensor(4));
  Scan scan;
  scan.ranges = {1.0f, 2.0f, 3.0f};
  EXPECT_THROW(w.Write(scan), std::invalid_argument);
  scan.ranges.push_back(4.0f);
  scan.intensities = {1.0f};
  EXPECT_THROW(w.Write(scan), std::invalid_argument);
  scan.intensities.clear();
  EXPECT_THROW(w.Write(scan, {{"two words", Pose2()}}), std::invalid_argument);
  EXPECT_NO_THROW(w.Write(scan));
}

std::unique_ptr<ScanSource> FromText(const std::string& text) {
  return OpenScanLog(std::make_unique<std::istringstream>(text), "mem.log");
}

std::vector<LogRecord> ReadAll(const std::string& text) {
  auto src = FromText(text);
  std::vector<LogRecord> out;
  while (auto r = src->Next()) out.push_back(std::move(*r));
  return out;
}

TEST(ScanLogTest, ParsesOutsideToolsNumberForms) {
  const std::string text =
      "# a log written by hand\n"
      "\n"
      "   # an indented comment\n"
      "rackdet-scanlog 1\r\n"
      "sensor hand 0 0.5 6 0.1 10 0.1\n"
      "scan 1e1\t1 +2.5 .5 INF +inf NaN\r\n"
      "intensity 10.0 1 2 3 4 5 6\n"
      "# a comment between a scan and its truth\n"
      "truth 10.0000001 rack-a 1E-1 -2 3.0\n"
      "scan 11 -inf 1.5e+0 2. 3 4 5\n";
  const auto recs = ReadAll(text);
  ASSERT_EQ(recs.size(), 2u);
  const Scan& a = recs[0].scan;
  EXPECT_EQ(a.stamp, 10.0);
  EXPECT_EQ(recs[0].line, 6u);
  ASSERT_EQ(a.ranges.size(), 6u);
  EXPECT_EQ(a.ranges[0], 1.0f);
  EXPECT_EQ(a.ranges[1], 2.5f);
  EXPECT_EQ(a.ranges[2], 0.5f);
  EXPECT_TRUE(std::isinf(a.ranges[3]) && a.ranges[3] > 0);
  EXPECT_TRUE(std::isinf(a.ranges[4]) && a.ranges[4] > 0);
  EXPECT_TRUE(std::isnan(a.ranges[5]));
  ASSERT_EQ(a.intensities.size(), 6u);
  EXPECT_EQ(a.intensities[5], 6.0f);
  ASSERT_EQ(recs[0].truth.size(), 1u);
  EXPECT_EQ(recs[0].truth[0].rack, "rack-a");
  EXPECT_DOUBLE_EQ(recs[0].truth[0].T_sensor_rack.x, 0.1);
  EXPECT_DOUBLE_EQ(recs[0].truth[0].T_sensor_rack.y, -2.0);
  EXPECT_DOUBLE_EQ(recs[0].truth[0].T_sensor_rack.yaw, 3.0);
  EXPECT_EQ(recs[1].line, 10u);
  EXPECT_TRUE(std::isinf(recs[1].scan.ranges[0]) && recs[1].scan.ranges[0] < 0);
  EXPECT_EQ(recs[1].scan.ranges[2], 2.0f);
  EXPECT_TRUE(recs[1].scan.intensities.empty());
  EXPECT_TRUE(recs[1].truth.empty());
  EXPECT_EQ(recs[1].scan.angle_increment, 0.5);
  EXPECT_EQ(recs[1].scan.range_max, 10.0);
}

// The reader's fast path for plain decimals must give the float std::from_chars gives, to
// the bit: every range a writer prints with 4 decimals up to 65.535 m, and random plain
// decimals of 1-8 digits with 0-11 decimals, signed (beyond the fast path's 7 digits and
// 10 decimals from_chars reads them), and "inf".
TEST(ScanLogTest, PlainDecimalsReadAsFromCharsReadsThem) {
  std::vector<std::string> tokens;
  char buf[32];
  for (int v = 0; v <= 655350; ++v) {
    std::snprintf(buf, sizeof buf, "%d.%04d", v / 10000, v % 10000);
    tokens.push_back(buf);
  }
  std::mt19937_64 rng(7);
  for (int i = 0; i < 200000; ++i) {
    const int digits = 1 + static_cast<int>(rng() % 8);
    const int decimals = static_cast<int>(rng() % 12);
    std::string t = (rng() & 1) ? "-" : "";
    std::string ds;
    for (int k = 0; k < digits; ++k) ds += static_cast<char>('0' + rng() % 10);
    if (decimals >= digits) ds = std::string(static_cast<std::size_t>(decimals - digits + 1), '0') + ds;
    const std::size_t point = ds.size() - static_cast<std::size_t>(decimals);
    t += ds.substr(0, point);
    if (decimals > 0) t += "." + ds.substr(point);
    tokens.push_back(t);
  }
  for (int i = 0; i < 1000; ++i) tokens.push_back("inf");  // the writer's beam without an echo
  constexpr std::size_t kBeams = 1000;
  while (tokens.size() % kBeams != 0) tokens.push_back("1.0");
  std::string text = "rackdet-scanlog 1\nsensor s 0 0.001 " + std::to_string(kBeams) + " 0 100 0.1\n";
  for (std::size_t i = 0; i < tokens.size(); i += kBeams) {
    text += "scan " + std::to_string(i / kBeams);
    for (std::size_t k = i; k < i + kBeams; ++k) text += " " + tokens[k];
    text += "\n";
  }
  const auto recs = ReadAll(text);
  ASSERT_EQ(recs.size(), tokens.size() / kBeams);
  std::size_t differ = 0;
  for (std::size_t i = 0; i < tokens.size(); ++i) {
    const std::string& t = tokens[i];
    float expected = 0.0f;
    const auto [ptr, ec] = std::from_chars(t.data(), t.data() + t.size(), expected);
    ASSERT_TRUE(ec == std::errc() && ptr == t.data() + t.size()) << t;
    const float got = recs[i / kBeams].scan.ranges[i % kBeams];
    if (std::memcmp(&got, &expected, sizeof got) != 0 && differ++ < 10) {
      ADD_FAILURE() << t << ": read " << got << ", from_chars " << expected;
    }
  }
  EXPECT_EQ(differ, 0u);
}

TEST(ScanLogTest, SensorIsKnownBeforeTheFirstScan) {
  auto src = FromText("rackdet-scanlog 1\nsensor s1 -1 0.5 5 0 8 0.05\n");
  ASSERT_EQ(src->sensors().size(), 1u);
  EXPECT_EQ(src->sensors()[0].name, "s1");
  EXPECT_EQ(src->sensors()[0].beam_count, 5);
  EXPECT_FALSE(src->Next().has_value()) << "a log with no scans has no records";
}

struct Malformed {
  const char* name;
  std::string text;
  std::uint64_t line;      // the line the error must name
  const char* what_part;   // a piece of the message
};

const std::string kHead = "rackdet-scanlog 1\nsensor s 0 0.1 3 0.05 20 0.1\n";

class ScanLogErrorTest : public ::testing::TestWithParam<Malformed> {};

TEST_P(ScanLogErrorTest, NamesFileAndLine) {
  const Malformed& m = GetParam();
  try {
    ReadAll(m.text);
    FAIL() << m.name << ": no error for\n" << m.text;
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), "mem.log");
    EXPECT_EQ(e.line(), m.line) << m.name << ": " << e.what();
    EXPECT_NE(std::string(e.what()).find(m.what_part), std::string::npos)
        << m.name << ": message '" << e.what() << "' lacks '" << m.what_part << "'";
    const std::string prefix = "mem.log:" + std::to_string(m.line) + ": ";
    EXPECT_EQ(std::string(e.what()).rfind(prefix, 0), 0u) << e.what();
  }
}

INSTANTIATE_TEST_SUITE_P(
    Table, ScanLogErrorTest,
    ::testing::Values(
        Malformed{"empty", "", 1, "header"},
        Malformed{"only_comments", "# nothing\n\n", 3, "header"},
        Malformed{"bad_header", "rackdet-scanlog-x 1\n", 1, "expected the header"},
        Malformed{"garbage", "\x01\x02garbage\xff\n", 1, "expected the header"},
        Malformed{"wrong_version", "# c\nrackdet-scanlog 2\n", 2, "version 2"},
        Malformed{"version_not_number", "rackdet-scanlog one\n", 1, "version"},
        Malformed{"sensor_missing", "rackdet-scanlog 1\nscan 0 1 2 3\n", 2, "sensor"},
        Malformed{"sensor_missing_eof", "rackdet-scanlog 1\n", 2, "sensor"},
        Malformed{"sensor_short", "rackdet-scanlog 1\nsensor s 0 0.1 3 0.05\n", 2, "range_max"},
        Malformed{"sensor_bad_count", "rackdet-scanlog 1\nsensor s 0 0.1 3.5 0.05 20 0.1\n", 2,
                  "beam count"},
        Malformed{"sensor_zero_count", "rackdet-scanlog 1\nsensor s 0 0.1 0 0.05 20 0.1\n", 2,
                  "beam count"},
        Malformed{"sensor_range_order", "rackdet-scanlog 1\nsensor s 0 0.1 3 5 2 0.1\n", 2,
                  "range_max"},
        Malformed{"sensor_extra", "rackdet-scanlog 1\nsensor s 0 0.1 3 0.05 20 0.1 7\n", 2,
                  "'7'"},
        Malformed{"second_sensor", kHead + "scan 0 1 2 3\nsensor t 0 0.1 3 0.05 20 0.1\n", 4,
                  "second sensor"},
        Malformed{"too_few_ranges", kHead + "scan 0 1 2 3\n\nscan 0.1 1 2\n", 5,
                  "expected 3 ranges after the stamp, got 2"},
        Malformed{"too_many_ranges", kHead + "scan 0 1 2 3 4 5\n", 3,
                  "expected 3 ranges after the stamp, got 5"},
        Malformed{"no_stamp", kHead + "scan\n", 3, "stamp"},
        Malformed{"non_number", kHead + "scan 0 1 2x 3\n", 3, "range 2 is not a number: '2x'"},
        Malformed{"non_number_stamp", kHead + "scan t0 1 2 3\n", 3, "stamp"},
        Malformed{"plus_minus", kHead + "scan 0 1 +-2 3\n", 3, "range 2"},
        Malformed{"truth_stamp_mismatch", kHead + "scan 0.5 1 2 3\ntruth 0.6 rack-a 1 2 3\n", 4,
                  "does not match"},
        Malformed{"truth_before_scan", kHead + "truth 0 rack-a 1 2 3\n", 3, "before the first scan"},
        Malformed{"truth_short", kHead + "scan 0 1 2 3\ntruth 0 rack-a 1 2\n", 4, "yaw"},
        Malformed{"truth_no_rack", kHead + "scan 0 1 2 3\ntruth 0\n", 4, "rack type"},
        Malformed{"truth_extra", kHead + "scan 0 1 2 3\ntruth 0 rack-a 1 2 3 4\n", 4, "'4'"},
        Malformed{"truth_nan_pose", kHead + "scan 0 1 2 3\ntruth 0 rack-a nan 2 3\n", 4, "finite"},
        Malformed{"intensity_mismatch", kHead + "scan 0 1 2 3\nintensity 1 1 2 3\n", 4,
                  "does not match"},
        Malformed{"intensity_count", kHead + "scan 0 1 2 3\nintensity 0 1 2\n", 4,
                  "expected 3 intensities"},
        Malformed{"intensity_twice", kHead + "scan 0 1 2 3\nintensity 0 1 2 3\nintensity 0 1 2 3\n",
                  5, "second intensity"},
        Malformed{"unknown_record", kHead + "scan 0 1 2 3\nodometry 0 1 2 3\n", 4,
                  "unknown record 'odometry'"},
        Malformed{"second_header", kHead + "rackdet-scanlog 1\n", 3, "unknown record"},
        Malformed{"truncated_last_line", kHead + "scan 0 1 2 3\nscan 0.1 1 2", 4,
                  "expected 3 ranges after the stamp, got 2"},
        Malformed{"truncated_truth", kHead + "scan 0 1 2 3\ntruth 0 rack-", 4, "x [m]"}),
    [](const ::testing::TestParamInfo<Malformed>& info) { return std::string(info.param.name); });

TEST(ScanLogTest, RecordsBeforeAnErrorAreDelivered) {
  auto src = FromText(kHead + "scan 0 1 2 3\nscan 0.1 4 5 6\ntruth 0.1 r 0 0 0\nscan 0.2 1 2\n");
  auto a = src->Next();
  ASSERT_TRUE(a.has_value());
  EXPECT_EQ(a->scan.ranges[2], 3.0f);
  auto b = src->Next();
  ASSERT_TRUE(b.has_value());
  EXPECT_EQ(b->truth.size(), 1u);
  EXPECT_THROW(src->Next(), FormatError);
}

/// A stream that makes up a log as it is read and counts the bytes it has handed out: a
/// reader that slurped the whole file would never return from the first Next().
class GeneratedLog : public std::streambuf {
 public:
  explicit GeneratedLog(int beams) : beams_(beams) {
    chunk_ = "rackdet-scanlog 1\nsensor gen 0 0.01 " + std::to_string(beams) + " 0.05 20 0.1\n";
    setg(chunk_.data(), chunk_.data(), chunk_.data() + chunk_.size());
  }
  std::uint64_t served() const { return served_ + static_cast<std::uint64_t>(gptr() - eback()); }
  std::uint64_t scans_made() const { return next_scan_; }

 protected:
  int_type underflow() override {
    if (gptr() < egptr()) return traits_type::to_int_type(*gptr());
    served_ += chunk_.size();
    // Never ends: one scan and one truth line per refill.
    chunk_ = "scan " + std::to_string(next_scan_) + ".0";
    for (int i = 0; i < beams_; ++i) chunk_ += " " + std::to_string(1 + (next_scan_ + i) % 10);
    chunk_ += "\ntruth " + std::to_string(next_scan_) + ".0 rack-a 1 2 0.5\n";
    ++next_scan_;
    setg(chunk_.data(), chunk_.data(), chunk_.data() + chunk_.size());
    return traits_type::to_int_type(*gptr());
  }

 private:
  int beams_;
  std::string chunk_;
  std::uint64_t served_ = 0;
  std::uint64_t next_scan_ = 0;
};

TEST(ScanLogTest, NextReadsIncrementallyFromAnEndlessStream) {
  auto buf = std::make_unique<GeneratedLog>(500);
  GeneratedLog* gen = buf.get();
  auto in = std::make_unique<std::istream>(gen);
  struct Owner : std::istream {  // keeps the streambuf alive as long as the stream
    Owner(std::unique_ptr<GeneratedLog> b) : std::istream(b.get()), buf(std::move(b)) {}
    std::unique_ptr<GeneratedLog> buf;
  };
  auto src = OpenScanLog(std::make_unique<Owner>(std::move(buf)), "generated");
  for (std::uint64_t k = 0; k < 200; ++k) {
    const auto r = src->Next();
    ASSERT_TRUE(r.has_value());
    EXPECT_EQ(r->scan.stamp, static_cast<double>(k));
    ASSERT_EQ(r->scan.ranges.size(), 500u);
    EXPECT_EQ(r->scan.ranges[0], static_cast<float>(1 + k % 10));
    ASSERT_EQ(r->truth.size(), 1u);
    // One scan of lookahead at most: the reader has asked for scan k+1, never k+2.
    EXPECT_LE(gen->scans_made(), k + 2) << "Next() read ahead of its one-line lookahead";
  }
}

}  // namespace
}  // namespace rackdet

namespace rackdet {
namespace {

// The comments before the first scan are kept (the simulator writes its settings there);
// later ones are not.
TEST(ScanLogTest, KeepsTheCommentsBeforeTheFirstScan) {
  auto src = OpenScanLog(std::make_unique<std::istringstream>(
                             "# first\nrackdet-scanlog 1\n#second\nsensor s 0 0.1 3 0.05 20 0.1\n"
                             "# noise sigma 0.01 m\n\nscan 0 1 2 3\n# later\nscan 0.1 1 2 3\n"),
                         "mem.log");
  ASSERT_TRUE(src->Next());
  EXPECT_EQ(src->header_comments(),
            (std::vector<std::string>{"first", "second", "noise sigma 0.01 m"}));
  ASSERT_TRUE(src->Next());
  EXPECT_EQ(src->header_comments().size(), 3u);
}

}  // namespace
}  // namespace rackdet
