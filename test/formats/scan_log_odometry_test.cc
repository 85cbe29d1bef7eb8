// The scan log's odometry: `mounting` and `odom` lines, read, written and refused.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <limits>
#include <random>
#include <sstream>

#include <gtest/gtest.h>

#include "rackdet/formats/scan_log.h"

namespace rackdet {
namespace {

namespace fs = std::filesystem;

constexpr double kNan = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

const std::string kHead = "rackdet-scanlog 1\nsensor s 0 0.1 3 0.05 20 0.1\n";

std::string TempPath(const std::string& name) {
  const fs::path dir = fs::path(::testing::TempDir()) / "rackdet_scan_log_odometry_test";
  fs::create_directories(dir);
  return (dir / name).string();
}

std::string Slurp(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  return std::string(std::istreambuf_iterator<char>(f), std::istreambuf_iterator<char>());
}

std::unique_ptr<ScanSource> FromText(const std::string& text) {
  return OpenScanLog(std::make_unique<std::istringstream>(text), "mem.log");
}

std::vector<LogRecord> ReadAll(ScanSource& src) {
  std::vector<LogRecord> out;
  while (auto r = src.Next()) out.push_back(std::move(*r));
  return out;
}

SensorSpec ThreeBeams() {
  SensorSpec s;
  s.name = "s";
  s.angle_min = 0.0;
  s.angle_increment = 0.1;
  s.beam_count = 3;
  s.range_min = 0.05;
  s.range_max = 20.0;
  s.scan_period = 0.1;
  return s;
}

Scan ScanAt(double stamp) {
  Scan scan;
  scan.stamp = stamp;
  scan.angle_increment = 0.1;
  scan.range_min = 0.05;
  scan.range_max = 20.0;
  scan.ranges = {1.0f, 2.5f, 3.25f};
  return scan;
}

/// Equal, nan equal to nan.
bool Same(double a, double b) { return (std::isnan(a) && std::isnan(b)) || a == b; }

void ExpectSameOdom(const OdomSample& want, const OdomSample& got) {
  EXPECT_TRUE(Same(want.stamp, got.stamp)) << want.stamp << " vs " << got.stamp;
  EXPECT_TRUE(Same(want.T_odom_base.x, got.T_odom_base.x)) << want.T_odom_base.x;
  EXPECT_TRUE(Same(want.T_odom_base.y, got.T_odom_base.y)) << want.T_odom_base.y;
  EXPECT_TRUE(Same(want.T_odom_base.yaw, got.T_odom_base.yaw)) << want.T_odom_base.yaw;
}

TEST(ScanLogOdometryTest, MountingAndOdometryRoundTripExactly) {
  // Values with at most 6 decimals read back as the same double; nan and inf as such.
  const Pose2 mounting(0.315, -0.0205, 3.141593);
  const std::vector<std::vector<OdomSample>> odom = {
      {{99.98, {1.5, -2.25, 0.125}}, {100.0, {1.500001, -2.25, 0.130001}}},  // before scan 1
      {},                                                                    // none before 2
      {{100.02, {kNan, 0.0, 0.0}}, {100.04, {1.6, kInf, -kInf}}, {100.06, {1.7, -2.2, -3.14159}}},
      {{kNan, {0.0, 0.0, 0.0}}}};  // before scan 4: a nan stamp is the tracker's to judge
  const std::string path = TempPath("roundtrip.log");
  {
    ScanLogWriter w(path, ThreeBeams(), mounting);
    w.WriteComment("odometry round trip");
    for (std::size_t k = 0; k < odom.size(); ++k) {
      for (const OdomSample& o : odom[k]) w.WriteOdometry(o);
      w.Write(ScanAt(100.0 + 0.05 * static_cast<double>(k)), {{"rack-a", Pose2(1.0, 2.0, 0.5)}});
    }
    w.WriteOdometry({100.2, {9.0, 9.0, 9.0}});  // after the last scan: no record has it
    w.Close();
  }
  auto src = OpenScanLog(path);
  ASSERT_TRUE(src->mounting().has_value()) << "known before the first Next()";
  EXPECT_EQ(src->mounting()->x, mounting.x);
  EXPECT_EQ(src->mounting()->y, mounting.y);
  EXPECT_EQ(src->mounting()->yaw, mounting.yaw);
  const auto records = ReadAll(*src);
  ASSERT_EQ(records.size(), odom.size());
  for (std::size_t k = 0; k < odom.size(); ++k) {
    SCOPED_TRACE("scan " + std::to_string(k));
    ASSERT_EQ(records[k].odom.size(), odom[k].size());
    for (std::size_t j = 0; j < odom[k].size(); ++j) ExpectSameOdom(odom[k][j], records[k].odom[j]);
    EXPECT_EQ(records[k].truth.size(), 1u);
  }
  EXPECT_EQ(src->header_comments(), std::vector<std::string>{"odometry round trip"});

  // Written again from what was read: the same bytes.
  const std::string again = TempPath("roundtrip_again.log");
  {
    ScanLogWriter w(again, src->sensors()[0], *src->mounting());
    w.WriteComment("odometry round trip");
    for (const LogRecord& r : records) {
      for (const OdomSample& o : r.odom) w.WriteOdometry(o);
      w.Write(r.scan, r.truth);
    }
    w.WriteOdometry({100.2, {9.0, 9.0, 9.0}});
    w.Close();
  }
  EXPECT_EQ(Slurp(path), Slurp(again));
}

TEST(ScanLogOdometryTest, RandomOdometryRoundTripsToSixDecimals) {
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> pos(-500.0, 500.0), yaw(-kPi, kPi);
  const std::string path = TempPath("random.log.gz");
  std::vector<OdomSample> written;
  {
    ScanLogWriter w(path, ThreeBeams(), Pose2(pos(rng), pos(rng), yaw(rng)));
    for (int k = 0; k < 50; ++k) {
      for (int j = 0; j < 5; ++j) {  // 50 Hz odometry, 10 Hz scans
        const OdomSample o{1700000000.0 + 0.1 * k + 0.02 * j, {pos(rng), pos(rng), yaw(rng)}};
        w.WriteOdometry(o);
        written.push_back(o);
      }
      w.Write(ScanAt(1700000000.0 + 0.1 * k + 0.09));
    }
    w.Close();
  }
  auto src = OpenScanLog(path);
  std::size_t i = 0;
  while (auto r = src->Next()) {
    ASSERT_EQ(r->odom.size(), 5u);
    for (const OdomSample& o : r->odom) {
      EXPECT_NEAR(o.stamp, written[i].stamp, 0.5e-6 + 2.4e-7);  // 6 decimals, half an ulp
      EXPECT_NEAR(o.T_odom_base.x, written[i].T_odom_base.x, 0.5e-6 + 1e-12);
      EXPECT_NEAR(o.T_odom_base.y, written[i].T_odom_base.y, 0.5e-6 + 1e-12);
      EXPECT_NEAR(o.T_odom_base.yaw, written[i].T_odom_base.yaw, 0.5e-6 + 1e-12);
      ++i;
    }
  }
  EXPECT_EQ(i, written.size());
}

TEST(ScanLogOdometryTest, OdomLinesGoToTheNextScan) {
  auto src = FromText(kHead +
                      "odom 0.98 1 2 0.1\n"
                      "# a comment between\n"
                      "odom 1.0 1.1 2 0.1\n"
                      "scan 1.0 1 2 3\n"
                      "intensity 1.0 5 6 7\n"
                      "truth 1.0 rack-a 1 2 3\n"
                      "odom 1.02 1.2 2 0.1\n"
                      "scan 1.1 1 2 3\n"
                      "scan 1.2 1 2 3\n"
                      "truth 1.2 rack-a 1 2 3\n"
                      "odom 1.22 1.3 2 0.1\n"
                      "odom 1.24 1.4 2 0.1\n");
  EXPECT_FALSE(src->mounting().has_value()) << "no mounting line: the caller's default";
  const auto records = ReadAll(*src);
  ASSERT_EQ(records.size(), 3u);
  ASSERT_EQ(records[0].odom.size(), 2u);
  EXPECT_EQ(records[0].odom[0].stamp, 0.98);
  EXPECT_EQ(records[0].odom[1].T_odom_base.x, 1.1);
  EXPECT_EQ(records[0].line, 6u);
  EXPECT_EQ(records[0].scan.intensities.size(), 3u);
  EXPECT_EQ(records[0].truth.size(), 1u);
  ASSERT_EQ(records[1].odom.size(), 1u);
  EXPECT_EQ(records[1].odom[0].stamp, 1.02);
  EXPECT_EQ(records[1].odom[0].T_odom_base.y, 2.0);
  EXPECT_EQ(records[1].odom[0].T_odom_base.yaw, 0.1);
  EXPECT_TRUE(records[2].odom.empty());
  EXPECT_EQ(records[2].truth.size(), 1u);  // the two odom lines after it reach no record
}

TEST(ScanLogOdometryTest, OdomValuesMayBeNanOrInf) {
  auto src = FromText(kHead + "odom nan 1 NaN 0\nodom 2 inf -inf +inf\nscan 2 1 2 3\n");
  const auto r = src->Next();
  ASSERT_TRUE(r.has_value());
  ASSERT_EQ(r->odom.size(), 2u);
  EXPECT_TRUE(std::isnan(r->odom[0].stamp));
  EXPECT_EQ(r->odom[0].T_odom_base.x, 1.0);
  EXPECT_TRUE(std::isnan(r->odom[0].T_odom_base.y));
  EXPECT_EQ(r->odom[1].T_odom_base.x, kInf);
  EXPECT_EQ(r->odom[1].T_odom_base.y, -kInf);
  EXPECT_EQ(r->odom[1].T_odom_base.yaw, kInf);
}

TEST(ScanLogOdometryTest, MountingIsReadBeforeTheFirstScanWithTheComments) {
  auto src = FromText(
      "rackdet-scanlog 1\nsensor s 0 0.1 3 0.05 20 0.1\n# before\n"
      "mounting 0.2 -0.1 1.5\n# after\nscan 0 1 2 3\n");
  ASSERT_TRUE(src->mounting().has_value());
  EXPECT_EQ(src->mounting()->x, 0.2);
  EXPECT_EQ(src->mounting()->y, -0.1);
  EXPECT_EQ(src->mounting()->yaw, 1.5);
  ASSERT_TRUE(src->Next().has_value());
  EXPECT_EQ(src->header_comments(), (std::vector<std::string>{"before", "after"}));
}

struct Malformed {
  const char* name;
  std::string text;
  std::uint64_t line;     // the line the error must name
  const char* what_part;  // a piece of the message
};

class ScanLogOdometryErrorTest : public ::testing::TestWithParam<Malformed> {};

TEST_P(ScanLogOdometryErrorTest, NamesFileAndLine) {
  const Malformed& m = GetParam();
  try {
    auto src = FromText(m.text);
    ReadAll(*src);
    FAIL() << m.name << ": no error for\n" << m.text;
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), "mem.log");
    EXPECT_EQ(e.line(), m.line) << m.name << ": " << e.what();
    EXPECT_NE(std::string(e.what()).find(m.what_part), std::string::npos)
        << m.name << ": message '" << e.what() << "' lacks '" << m.what_part << "'";
    EXPECT_EQ(std::string(e.what()).rfind("mem.log:" + std::to_string(m.line) + ": ", 0), 0u);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Table, ScanLogOdometryErrorTest,
    ::testing::Values(
        Malformed{"mounting_after_scan", kHead + "scan 0 1 2 3\nmounting 0 0 0\n", 4,
                  "not right after the sensor line"},
        Malformed{"mounting_after_scans_truth",
                  kHead + "scan 0 1 2 3\ntruth 0 r 1 2 3\nscan 1 1 2 3\nmounting 0 0 0\n", 6,
                  "not right after the sensor line"},
        Malformed{"mounting_twice", kHead + "mounting 0 0 0\n# c\nmounting 0 0 0\nscan 0 1 2 3\n",
                  5, "second mounting line"},
        Malformed{"mounting_after_odom", kHead + "odom 0 0 0 0\nmounting 0 0 0\n", 4,
                  "not right after the sensor line"},
        Malformed{"mounting_short", kHead + "mounting 0.1 0.2\n", 3, "yaw"},
        Malformed{"mounting_extra", kHead + "mounting 0.1 0.2 0.3 4\n", 3, "'4'"},
        Malformed{"mounting_not_number", kHead + "mounting 0.1 y 0.3\n", 3, "'y'"},
        Malformed{"mounting_nan", kHead + "mounting nan 0 0\n", 3, "finite"},
        Malformed{"odom_short", kHead + "scan 0 1 2 3\nodom 0.1 1 2\n", 4, "yaw"},
        Malformed{"odom_extra", kHead + "odom 0.1 1 2 3 4\n", 3, "'4'"},
        Malformed{"odom_not_number", kHead + "scan 0 1 2 3\nodom 0.1 1 2x 3\n", 4, "'2x'"},
        Malformed{"odom_no_stamp", kHead + "odom\n", 3, "stamp"},
        Malformed{"truth_after_odom", kHead + "scan 0 1 2 3\nodom 0.01 1 2 3\ntruth 0 r 1 2 3\n", 5,
                  "does not follow its scan"},
        Malformed{"intensity_after_odom",
                  kHead + "scan 0 1 2 3\nodom 0.01 1 2 3\nintensity 0 1 2 3\n", 5,
                  "does not follow its scan"},
        Malformed{"truth_before_first_scan", kHead + "odom 0 1 2 3\ntruth 0 r 1 2 3\n", 4,
                  "before the first scan"}),
    [](const ::testing::TestParamInfo<Malformed>& info) { return std::string(info.param.name); });

TEST(ScanLogOdometryTest, WriterRefusesANonFiniteMounting) {
  const std::string path = TempPath("bad_mounting.log");
  std::error_code ec;
  fs::remove(path, ec);
  EXPECT_THROW({ ScanLogWriter w(path, ThreeBeams(), Pose2(0.0, kNan, 0.0)); },
               std::invalid_argument);
  EXPECT_FALSE(fs::exists(path)) << "a refused header leaves no file";
}

TEST(ScanLogOdometryTest, OpenAnyScanSourceGivesTheNativeLogsOdometry) {
  const std::string path = TempPath("any.log");
  {
    ScanLogWriter w(path, ThreeBeams(), Pose2(0.1, 0.0, 0.0));
    w.WriteOdometry({5.0, {1.0, 2.0, 0.5}});
    w.Write(ScanAt(5.0));
    w.Close();
  }
  auto src = OpenAnyScanSource(path, "", "/unused-odom-topic");
  ASSERT_TRUE(src->mounting().has_value());
  EXPECT_EQ(src->mounting()->x, 0.1);
  const auto r = src->Next();
  ASSERT_TRUE(r.has_value());
  ASSERT_EQ(r->odom.size(), 1u);
  EXPECT_EQ(r->odom[0].T_odom_base.yaw, 0.5);
}

}  // namespace
}  // namespace rackdet
