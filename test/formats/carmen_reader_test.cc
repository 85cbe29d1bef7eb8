#include "rackdet/formats/carmen_reader.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>

#include <gtest/gtest.h>
#include <zlib.h>

namespace rackdet {
namespace {

namespace fs = std::filesystem;

std::string Shared(const std::string& name) {
  return std::string(RACKDET_SHARED_DIR) + "/data/real/" + name;
}

#define REQUIRE_SHARED(var, name)                                                      \
  const std::string var = Shared(name);                                                \
  if (!fs::exists(var)) GTEST_SKIP() << var << " is absent (the CARMEN logs are GPL-3 " \
                                        "sourced and live only in ../shared)"

std::string Temp(const std::string& name) { return ::testing::TempDir() + "rec_carmen_" + name; }

void WriteText(const std::string& path, const std::string& text) {
  std::ofstream(path, std::ios::binary | std::ios::trunc) << text;
}

void WriteGzip(const std::string& path, const std::string& text) {
  gzFile f = gzopen(path.c_str(), "wb");
  ASSERT_NE(f, nullptr);
  ASSERT_EQ(gzwrite(f, text.data(), static_cast<unsigned>(text.size())),
            static_cast<int>(text.size()));
  gzclose(f);
}

std::vector<LogRecord> ReadAll(CarmenReader& reader) {
  std::vector<LogRecord> out;
  while (auto rec = reader.Next()) out.push_back(std::move(*rec));
  return out;
}

int CountInf(const Scan& s) {
  int n = 0;
  for (float r : s.ranges) n += std::isinf(r) ? 1 : 0;
  return n;
}

struct RealCase {
  const char* file;
  int scans;
  double no_echo;
  double first_range0, first_stamp;
  int first_inf;
};

TEST(CarmenReaderTest, RealLogsGiveTheirExactScanCountsAndGeometry) {
  const RealCase cases[] = {
      {"intel-corrected.log.gz", 910, 80.0, 1.09, 32.9068, 15},
      {"aces-corrected.log.gz", 440, 50.0, 6.66, 21.0199, 16},
  };
  for (const RealCase& c : cases) {
    REQUIRE_SHARED(path, c.file);
    SCOPED_TRACE(c.file);
    CarmenReader reader(path);
    EXPECT_DOUBLE_EQ(reader.flaser_max_range(), c.no_echo);
    ASSERT_EQ(reader.sensors().size(), 1u);  // known before the first scan
    const auto records = ReadAll(reader);
    EXPECT_EQ(static_cast<int>(records.size()), c.scans);
    EXPECT_EQ(reader.skipped(), 0u);
    ASSERT_FALSE(records.empty());
    const LogRecord& first = records.front();
    EXPECT_EQ(first.sensor, "FLASER");
    EXPECT_DOUBLE_EQ(first.scan.angle_min, -kPi / 2);
    EXPECT_DOUBLE_EQ(first.scan.angle_increment, kPi / 180);
    EXPECT_EQ(first.scan.ranges.size(), 180u);
    EXPECT_DOUBLE_EQ(first.scan.range_min, kCarmenRangeMin);
    EXPECT_DOUBLE_EQ(first.scan.range_max, c.no_echo);
    EXPECT_FLOAT_EQ(first.scan.ranges[0], static_cast<float>(c.first_range0));
    EXPECT_NEAR(first.scan.stamp, c.first_stamp, 1e-9);
    EXPECT_EQ(CountInf(first.scan), c.first_inf);
    const SensorSpec spec = reader.sensors().front();
    EXPECT_EQ(spec.name, "FLASER");
    EXPECT_EQ(spec.beam_count, 180);
    // No reading at the no-echo value is left as a distance.
    for (const auto& r : records) {
      for (std::size_t i = 0; i < r.scan.ranges.size(); ++i) {
        if (r.scan.IsValid(i)) {
          ASSERT_LT(r.scan.ranges[i], c.no_echo - 0.001);
        }
      }
    }
  }
}

constexpr const char kMixedLog[] =
    "# message formats defined: PARAM SYNC ODOM FLASER RLASER TRUEPOS\n"
    "PARAM robot_frontlaser_offset 0.0 nohost 0\n"
    "ODOM 0 0 0 0 0 0 0.000246 pippo 0.000246\n"
    "FLASER 4 1.0 2.5 80.5 0.0 0 0 0 0 0 0 10.5 host 10.6\n"
    "FLASER 180 1 2 3\n"
    "FLASER 3 1 x 3 0 0 0 0 0 0 11.5 host 11.6\n"
    "RAWLASER1 0 -1.5708 3.14159 0.0174533 8.0 0.01 0 5 1.0 2.0 8.0 8.1 0.5 5 10 20 30 40 50 "
    "123.5 host 123.6\n"
    "ROBOTLASER1 0 -2.0 4.0 0.01 30.0 0.01 0 3 1 2 3 0 0 0 0 0 0 0 0 0 0 0 0 77.25 host 77.3\n";

std::string MixedLog() {
  std::string log = std::string(kMixedLog) + "RLASER 181 ";
  for (int i = 0; i < 181; ++i) log += "2.0 ";
  log += "0 0 0 0 0 0 12.5 host 12.6\n";
  log += "NEFF 15\n";
  log += "FLASER 3 1 2";  // no newline at the end, and too few fields
  return log;
}

TEST(CarmenReaderTest, ReadsEveryLaserRecordTypeAndSkipsMalformedLines) {
  const std::string path = Temp("mixed.log");
  WriteText(path, MixedLog());
  CarmenReader reader(path);
  const auto records = ReadAll(reader);
  ASSERT_EQ(records.size(), 4u);
  EXPECT_EQ(reader.skipped(), 3u);
  ASSERT_EQ(reader.warnings().size(), 3u);
  EXPECT_NE(reader.warnings()[0].find("mixed.log:5: FLASER has 5 fields, expected at least 189"),
            std::string::npos)
      << reader.warnings()[0];
  EXPECT_NE(reader.warnings()[1].find(":6: FLASER field 4 'x' is not a number"), std::string::npos)
      << reader.warnings()[1];
  EXPECT_NE(reader.warnings()[2].find(":11:"), std::string::npos) << reader.warnings()[2];

  const Scan& f = records[0].scan;  // FLASER, 4 beams: CARMEN guesses pi / 3 apart
  EXPECT_EQ(records[0].sensor, "FLASER");
  EXPECT_EQ(records[0].line, 4u);
  EXPECT_DOUBLE_EQ(f.stamp, 10.5);
  EXPECT_DOUBLE_EQ(f.angle_min, -kPi / 2);
  EXPECT_DOUBLE_EQ(f.angle_increment, kPi / 3);
  EXPECT_TRUE(std::isinf(f.ranges[2]));   // 80.5 >= the 80 m default: no echo
  EXPECT_FALSE(f.IsValid(3));             // 0.0 is no distance
  EXPECT_TRUE(f.IsValid(1));

  const Scan& raw = records[1].scan;
  EXPECT_EQ(records[1].sensor, "RAWLASER1");
  EXPECT_DOUBLE_EQ(raw.angle_min, -1.5708);
  EXPECT_DOUBLE_EQ(raw.angle_increment, 0.0174533);
  EXPECT_DOUBLE_EQ(raw.range_max, 8.0);
  EXPECT_DOUBLE_EQ(raw.stamp, 123.5);
  ASSERT_EQ(raw.ranges.size(), 5u);
  EXPECT_FLOAT_EQ(raw.ranges[1], 2.0f);
  EXPECT_TRUE(std::isinf(raw.ranges[2]));
  EXPECT_TRUE(std::isinf(raw.ranges[3]));
  ASSERT_EQ(raw.intensities.size(), 5u);
  EXPECT_FLOAT_EQ(raw.intensities[4], 50.0f);

  const Scan& robot = records[2].scan;
  EXPECT_EQ(records[2].sensor, "ROBOTLASER1");
  EXPECT_DOUBLE_EQ(robot.stamp, 77.25);
  EXPECT_DOUBLE_EQ(robot.angle_min, -2.0);
  EXPECT_DOUBLE_EQ(robot.range_max, 30.0);
  EXPECT_EQ(robot.ranges.size(), 3u);
  EXPECT_TRUE(robot.intensities.empty());

  const Scan& rear = records[3].scan;
  EXPECT_EQ(records[3].sensor, "RLASER");
  EXPECT_EQ(rear.ranges.size(), 181u);
  EXPECT_DOUBLE_EQ(rear.angle_increment, kPi / 180);
  EXPECT_DOUBLE_EQ(rear.stamp, 12.5);

  EXPECT_EQ(reader.sensors().size(), 4u);
}

TEST(CarmenReaderTest, GzipAndPlainReadTheSame) {
  const std::string plain = Temp("plain.log"), gz = Temp("packed.log.gz");
  WriteText(plain, MixedLog());
  WriteGzip(gz, MixedLog());
  CarmenReader a(plain), b(gz);
  const auto ra = ReadAll(a), rb = ReadAll(b);
  ASSERT_EQ(ra.size(), rb.size());
  for (std::size_t i = 0; i < ra.size(); ++i) {
    EXPECT_EQ(ra[i].sensor, rb[i].sensor);
    EXPECT_EQ(ra[i].scan.ranges, rb[i].scan.ranges);
  }
  EXPECT_EQ(a.skipped(), b.skipped());
}

TEST(CarmenReaderTest, ClippedLogsNoEchoValueIsDetectedOrGiven) {
  // Readings clipped at 50 m in many beams: 50 is that log's no-echo value.
  std::string log;
  for (int k = 0; k < 20; ++k) {
    log += "FLASER 180";
    for (int i = 0; i < 180; ++i) log += i % 30 == 0 ? " 50" : " " + std::to_string(1 + i % 7);
    log += " 0 0 0 0 0 0 " + std::to_string(k) + " host 0\n";
  }
  const std::string path = Temp("clipped.log");
  WriteText(path, log);
  {
    CarmenReader reader(path);
    EXPECT_DOUBLE_EQ(reader.flaser_max_range(), 50.0);
    const auto rec = reader.Next();
    ASSERT_TRUE(rec);
    EXPECT_EQ(CountInf(rec->scan), 6);
  }
  {
    CarmenReaderConfig config;
    config.flaser_max_range = 81.91;
    CarmenReader reader(path, config);
    EXPECT_DOUBLE_EQ(reader.flaser_max_range(), 81.91);
    const auto rec = reader.Next();
    ASSERT_TRUE(rec);
    EXPECT_EQ(CountInf(rec->scan), 0);
  }
  // A single far reading is a distance, not a clip value.
  const std::string lone = Temp("lone.log");
  WriteText(lone, "FLASER 3 1 2 42.5 0 0 0 0 0 0 1.0 host 1.0\n");
  CarmenReader reader(lone);
  EXPECT_DOUBLE_EQ(reader.flaser_max_range(), kCarmenDefaultMaxRange);
  const auto rec = reader.Next();
  ASSERT_TRUE(rec);
  EXPECT_TRUE(rec->scan.IsValid(2));
}

TEST(CarmenReaderTest, SensorFilterKeepsOneRecordType) {
  const std::string path = Temp("filter.log");
  WriteText(path, MixedLog());
  CarmenReaderConfig config;
  config.sensor = "RAWLASER1";
  CarmenReader reader(path, config);
  const auto records = ReadAll(reader);
  ASSERT_EQ(records.size(), 1u);
  EXPECT_EQ(records[0].sensor, "RAWLASER1");
  EXPECT_EQ(reader.skipped(), 0u);  // the malformed FLASER lines are not even looked at
}

TEST(CarmenReaderTest, BeamCountsGiveCarmensAngleIncrements) {
  const std::map<int, double> expected = {
      {180, kPi / 180}, {181, kPi / 180}, {360, kPi / 360}, {361, kPi / 360},
      {401, kPi / 720}, {91, kPi / 90}};
  for (const auto& [n, increment] : expected) {
    std::string line = "FLASER " + std::to_string(n);
    for (int i = 0; i < n; ++i) line += " 1";
    line += " 0 0 0 0 0 0 1 host 1\n";
    const std::string path = Temp("beams.log");
    WriteText(path, line);
    CarmenReader reader(path);
    const auto rec = reader.Next();
    ASSERT_TRUE(rec) << n;
    EXPECT_DOUBLE_EQ(rec->scan.angle_increment, increment) << n << " beams";
  }
}

TEST(CarmenReaderTest, TruncatedGzipIsACountedSkip) {
  REQUIRE_SHARED(path, "intel-corrected.log.gz");
  std::ifstream in(path, std::ios::binary);
  std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const std::string cut = Temp("cut.log.gz");
  std::ofstream(cut, std::ios::binary | std::ios::trunc).write(bytes.data(), 200000);
  CarmenReader reader(cut);
  const auto records = ReadAll(reader);
  EXPECT_GT(records.size(), 100u);
  EXPECT_LT(records.size(), 910u);
  EXPECT_GE(reader.skipped(), 1u);
}

TEST(CarmenReaderTest, MissingFileIsAnError) {
  EXPECT_THROW(CarmenReader reader(Temp("does_not_exist.log")), std::runtime_error);
}

}  // namespace
}  // namespace rackdet

namespace rackdet {
namespace {

TEST(CarmenReaderTest, OdomRecordsBecomeTheNextLaserRecordsOdometry) {
  const std::string path = Temp("odom.log");
  WriteText(path,
            "# message formats defined: PARAM SYNC ODOM FLASER RLASER TRUEPOS\n"
            "ODOM 0 0 0 0 0 0 0.000246 pippo 0.000246\n"
            "ODOM 0.1 -0.2 0.3 0.5 0.1 0 0.011612 pippo 0.011612\n"
            "FLASER 3 1 2 3 0 0 0 0 0 0 0.02 host 0.02\n"
            "NEFF 0.5\n"
            "ODOM 0.2 -0.2 nan 0 0 0 0.03 pippo 0.03\n"
            "ODOM 0.3 -0.2 0.3 0 0\n"  // too few fields: skipped and counted
            "RAWLASER1 0 -1.5 3 1.5 20 0.01 0 3 1 2 3 0 0.04 host 0.04\n"
            "FLASER 3 1 2 3 0 0 0 0 0 0 0.05 host 0.05\n"
            "ODOM 0.4 -0.2 0.3 0 0 0 0.06 pippo 0.06\n");  // after the last laser: no record
  CarmenReader reader(path);
  const auto records = ReadAll(reader);
  ASSERT_EQ(records.size(), 3u);
  ASSERT_EQ(records[0].odom.size(), 2u);
  EXPECT_EQ(records[0].odom[0].stamp, 0.000246);  // the timestamp field, as for lasers
  EXPECT_EQ(records[0].odom[1].stamp, 0.011612);
  EXPECT_EQ(records[0].odom[1].T_odom_base.x, 0.1);
  EXPECT_EQ(records[0].odom[1].T_odom_base.y, -0.2);
  EXPECT_EQ(records[0].odom[1].T_odom_base.yaw, 0.3);
  ASSERT_EQ(records[1].odom.size(), 1u);  // the RAWLASER1 record
  EXPECT_EQ(records[1].sensor, "RAWLASER1");
  EXPECT_TRUE(std::isnan(records[1].odom[0].T_odom_base.yaw));  // the tracker judges it
  EXPECT_TRUE(records[2].odom.empty());
  EXPECT_EQ(reader.skipped(), 1u);
  ASSERT_EQ(reader.warnings().size(), 1u);
  EXPECT_NE(reader.warnings()[0].find("odom.log:7: ODOM has 6 fields, expected at least 8"),
            std::string::npos)
      << reader.warnings()[0];

  // With one record type selected, the odometry before the others goes to the next one kept.
  CarmenReaderConfig flaser;
  flaser.sensor = "FLASER";
  CarmenReader only(path, flaser);
  const auto kept = ReadAll(only);
  ASSERT_EQ(kept.size(), 2u);
  EXPECT_EQ(kept[0].odom.size(), 2u);
  EXPECT_EQ(kept[1].odom.size(), 1u);
}

TEST(CarmenReaderTest, RealLogsOdometryGoesWithTheirScans) {
  struct Case {
    const char* file;
    std::size_t first_odom, total_odom;  // ODOM lines before the first / the last FLASER
    double first_x;                      // of the last ODOM before the first FLASER
  };
  const Case cases[] = {{"intel-corrected.log.gz", 170, 14493, 0.698035},
                        {"aces-corrected.log.gz", 137, 7625, 0.909588}};
  for (const Case& c : cases) {
    REQUIRE_SHARED(path, c.file);
    SCOPED_TRACE(c.file);
    CarmenReader reader(path);
    const auto records = ReadAll(reader);
    ASSERT_FALSE(records.empty());
    ASSERT_EQ(records[0].odom.size(), c.first_odom);
    EXPECT_EQ(records[0].odom.back().T_odom_base.x, c.first_x);
    EXPECT_EQ(records[0].odom.back().stamp, records[0].scan.stamp);
    std::size_t total = 0;
    // In file order: Intel's has 156 ODOM records stamped after the FLASER that follows
    // them; they stay with it (the tracker judges stamps, the reader does not).
    for (const LogRecord& r : records) total += r.odom.size();
    EXPECT_EQ(total, c.total_odom);
    EXPECT_EQ(reader.skipped(), 0u);
  }
}

}  // namespace
}  // namespace rackdet
