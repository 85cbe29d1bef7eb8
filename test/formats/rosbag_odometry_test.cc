// nav_msgs/Odometry in ROS 1 bags: decoded, checked against its definition, and given to
// the next scan's record in reading order.
#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <gtest/gtest.h>

#include "rackdet/formats/rosbag_reader.h"
#include "support/test_bag_writer.h"

namespace rackdet {
namespace {

using testing::BuildBag;
using testing::TestBagOptions;
using testing::TestConnection;
using testing::TestMessage;
using testing::TestOdometry;
using testing::TestOdometryDefinition;
using testing::TestScan;
using testing::WriteFile;

std::string Temp(const std::string& name) { return ::testing::TempDir() + "odom_bag_" + name; }

TestConnection OdomConnection(std::uint32_t id = 1, const std::string& topic = "/odom") {
  TestConnection c;
  c.id = id;
  c.topic = topic;
  c.type = "nav_msgs/Odometry";
  c.md5sum = "cd5e73d190d741a2f92e81eda573aca7";
  c.definition = TestOdometryDefinition();
  return c;
}

// Odometry sample k: x = k, y = -0.5 k, yaw = 0.1 k - 1 (as a unit quaternion about z).
TestOdometry Odom(int k, std::uint32_t sec, std::uint32_t nsec) {
  TestOdometry o;
  o.seq = static_cast<std::uint32_t>(k);
  o.sec = sec;
  o.nsec = nsec;
  o.x = k;
  o.y = -0.5 * k;
  o.z = 0.25;  // not read
  const double yaw = 0.1 * k - 1.0;
  o.qz = std::sin(yaw / 2);
  o.qw = std::cos(yaw / 2);
  return o;
}

TestMessage ScanMessage(int i, std::uint32_t sec, std::uint32_t nsec) {
  TestScan s;
  s.seq = static_cast<std::uint32_t>(i);
  s.sec = sec;
  s.nsec = nsec;
  return {0, sec, nsec, s.Serialize()};
}

// 10 Hz scans at 1000.0 + 0.1 i (i from 1), 50 Hz odometry at 1000.0 + 0.02 k, by time;
// odometry after the last scan too.
std::vector<TestMessage> Interleaved(int scans, int odom) {
  std::vector<std::pair<std::uint64_t, TestMessage>> timed;
  for (int i = 1; i <= scans; ++i) {
    const auto nsec = static_cast<std::uint32_t>(i) * 100000000u;
    timed.push_back({static_cast<std::uint64_t>(i) * 100000000u + 1,
                     ScanMessage(i, 1000 + nsec / 1000000000u, nsec % 1000000000u)});
  }
  for (int k = 0; k < odom; ++k) {
    const auto nsec = static_cast<std::uint32_t>(k) * 20000000u;
    const std::uint32_t sec = 1000 + nsec / 1000000000u, ns = nsec % 1000000000u;
    timed.push_back(
        {static_cast<std::uint64_t>(k) * 20000000u, {1, sec, ns, Odom(k, sec, ns).Serialize()}});
  }
  std::stable_sort(timed.begin(), timed.end(),
                   [](const auto& a, const auto& b) { return a.first < b.first; });
  std::vector<TestMessage> msgs;
  for (auto& [t, m] : timed) msgs.push_back(std::move(m));
  return msgs;
}

std::vector<LogRecord> ReadAll(RosbagReader& reader) {
  std::vector<LogRecord> out;
  while (auto rec = reader.Next()) out.push_back(std::move(*rec));
  return out;
}

TEST(RosbagOdometryTest, Md5sumIsRosOwn) {
  // ROS's md5 of the definition text with each embedded type replaced by its md5sum,
  // computed from the definitions in TestOdometryDefinition().
  EXPECT_STREQ(kOdometryMd5, "cd5e73d190d741a2f92e81eda573aca7");
  EXPECT_TRUE(IsOdometryDefinition(TestOdometryDefinition()));
  EXPECT_TRUE(IsOdometryDefinition(
      "Header header\nstring child_frame_id\ngeometry_msgs/PoseWithCovariance pose\n"
      "geometry_msgs/TwistWithCovariance twist\n"));
  EXPECT_FALSE(IsOdometryDefinition(testing::TestLaserScanDefinition()));
  std::string float32_point = TestOdometryDefinition();
  const auto at = float32_point.find("MSG: geometry_msgs/Point\nfloat64 x");
  ASSERT_NE(at, std::string::npos);
  float32_point.replace(at + 25, 9, "float32 x");
  EXPECT_FALSE(IsOdometryDefinition(float32_point));
}

TEST(RosbagOdometryTest, DecodesThePoseAndSkipsCovarianceAndTwist) {
  TestOdometry o = Odom(3, 1234, 500000000);
  // A quaternion that is not normalized still gives its yaw.
  o.qz *= 3.0;
  o.qw *= 3.0;
  const std::string bytes = o.Serialize();
  std::string frame;
  const auto got =
      DecodeOdometry(reinterpret_cast<const std::uint8_t*>(bytes.data()), bytes.size(), &frame);
  ASSERT_TRUE(got.has_value());
  EXPECT_EQ(frame, "odom");
  EXPECT_DOUBLE_EQ(got->stamp, 1234.5);
  EXPECT_EQ(got->T_odom_base.x, 3.0);
  EXPECT_EQ(got->T_odom_base.y, -1.5);
  EXPECT_NEAR(got->T_odom_base.yaw, -0.7, 1e-12);
  const auto* data = reinterpret_cast<const std::uint8_t*>(bytes.data());
  EXPECT_FALSE(DecodeOdometry(data, bytes.size() - 8).has_value()) << "cut short";
  const std::string longer = bytes + "x";
  EXPECT_FALSE(DecodeOdometry(reinterpret_cast<const std::uint8_t*>(longer.data()), longer.size())
                   .has_value())
      << "trailing bytes";
}

TEST(RosbagOdometryTest, OdometryGoesToTheNextScanInTimeOrder) {
  const auto msgs = Interleaved(5, 30);  // odometry 0 .. 0.58 s, scans 0.1 .. 0.5 s
  for (const std::string compression : {"none", "lz4"}) {
    for (const bool use_index : {true, false}) {
      SCOPED_TRACE(compression + (use_index ? " indexed" : " sequential"));
      TestBagOptions opt;
      opt.compression = compression;
      opt.messages_per_chunk = 7;
      const std::string path = Temp("interleaved_" + compression + ".bag");
      WriteFile(path, BuildBag({TestConnection{}, OdomConnection()}, msgs, opt));
      RosbagReaderConfig config;
      config.use_index = use_index;
      RosbagReader reader(path, config);
      const auto records = ReadAll(reader);
      EXPECT_EQ(reader.skipped(), 0u);
      EXPECT_TRUE(reader.warnings().empty());
      ASSERT_EQ(records.size(), 5u);
      int k = 0;
      for (std::size_t i = 0; i < records.size(); ++i) {
        SCOPED_TRACE("scan " + std::to_string(i));
        EXPECT_EQ(records[i].line, i + 1) << "odometry messages are not scans";
        // Odometry at 0.02 k s up to the scan's 0.1 (i + 1) s: 5 per scan, 6 before the first.
        ASSERT_EQ(records[i].odom.size(), i == 0 ? 6u : 5u);
        for (const OdomSample& o : records[i].odom) {
          EXPECT_NEAR(o.stamp, 1000.0 + 0.02 * k, 1e-6);
          EXPECT_LE(o.stamp, records[i].scan.stamp);
          EXPECT_EQ(o.T_odom_base.x, k);
          EXPECT_EQ(o.T_odom_base.y, -0.5 * k);
          EXPECT_NEAR(o.T_odom_base.yaw, 0.1 * k - 1.0, 1e-12);
          ++k;
        }
      }
      EXPECT_EQ(k, 26) << "the four after the last scan reach no record";
    }
  }
}

TEST(RosbagOdometryTest, TheIndexOrdersOdometryByTimeAndSequentialReadingByFile) {
  // All odometry recorded after all scans, in its own chunk.
  std::vector<TestMessage> msgs;
  for (std::uint32_t i = 1; i <= 3; ++i)
    msgs.push_back(ScanMessage(static_cast<int>(i), 1000 + i, 0));
  for (int k = 0; k < 4; ++k) {
    const std::uint32_t sec = 1000 + static_cast<std::uint32_t>(k);
    msgs.push_back({1, sec, 500000000, Odom(k, sec, 500000000).Serialize()});
  }
  TestBagOptions opt;
  opt.messages_per_chunk = 3;
  const std::string path = Temp("late_odom.bag");
  WriteFile(path, BuildBag({TestConnection{}, OdomConnection()}, msgs, opt));
  RosbagReader indexed(path);
  const auto by_time = ReadAll(indexed);
  ASSERT_EQ(by_time.size(), 3u);
  EXPECT_EQ(by_time[0].odom.size(), 1u);  // 1000.5 before the scan at 1001
  EXPECT_EQ(by_time[1].odom.size(), 1u);
  EXPECT_EQ(by_time[2].odom.size(), 1u);  // 1002.5; 1003.5 comes after the last scan
  RosbagReaderConfig seq;
  seq.use_index = false;
  RosbagReader sequential(path, seq);
  for (const LogRecord& r : ReadAll(sequential)) EXPECT_TRUE(r.odom.empty());
}

TEST(RosbagOdometryTest, TheOdomTopicIsChosenAndABagWithoutItReadsAsBefore) {
  const auto msgs = Interleaved(3, 20);
  const std::string path = Temp("topics.bag");
  WriteFile(path, BuildBag({TestConnection{}, OdomConnection(1, "/wheel_odom")}, msgs));
  const auto odom_count = [&](const std::string& odom_topic) {
    RosbagReaderConfig config;
    config.odom_topic = odom_topic;
    RosbagReader reader(path, config);
    std::size_t n = 0, scans = 0;
    for (const LogRecord& r : ReadAll(reader)) {
      n += r.odom.size();
      ++scans;
    }
    EXPECT_EQ(scans, 3u);
    EXPECT_EQ(reader.skipped(), 0u);
    EXPECT_TRUE(reader.warnings().empty());
    return n;
  };
  EXPECT_EQ(odom_count("/odom"), 0u) << "no /odom in this bag: no odometry, no error";
  EXPECT_EQ(odom_count(""), 0u);
  EXPECT_EQ(odom_count("/wheel_odom"), 16u);  // 0 .. 0.3 s
  // Through OpenAnyScanSource.
  auto source = OpenAnyScanSource(path, "", "/wheel_odom");
  std::size_t n = 0;
  while (auto r = source->Next()) n += r->odom.size();
  EXPECT_EQ(n, 16u);
}

TEST(RosbagOdometryTest, AnOdomTopicOfAnotherDefinitionOrTypeIsSaidAndSkipped) {
  TestConnection wrong_md5 = OdomConnection();
  wrong_md5.md5sum = "0123456789abcdef0123456789abcdef";
  TestConnection wildcard = OdomConnection();
  wildcard.md5sum = "*";
  TestConnection wildcard_bad = wildcard;
  wildcard_bad.definition = "Header header\nstring child_frame_id\nfloat64 x\n";
  TestConnection md5_other_fields = OdomConnection();
  md5_other_fields.definition = wildcard_bad.definition;
  TestConnection other_type = OdomConnection();
  other_type.type = "geometry_msgs/PoseStamped";
  other_type.md5sum = "d3812c3cbc69362b77dc0b19b345f8f5";
  const auto msgs = Interleaved(3, 20);
  struct Case {
    const char* name;
    TestConnection conn;
    std::size_t odom, skipped;  // every odometry message is read, those after the last scan too
    const char* warning;
  };
  const Case cases[] = {
      {"wrong md5", wrong_md5, 0, 20, "Odometry definition differs: md5sum 0123"},
      {"wildcard", wildcard, 16, 0, nullptr},
      {"wildcard, other fields", wildcard_bad, 0, 20, "Odometry definition differs: md5sum *"},
      {"md5sum, other fields", md5_other_fields, 0, 20,
       "does not declare nav_msgs/Odometry's fields"},
      {"other type", other_type, 0, 0, "is geometry_msgs/PoseStamped, not nav_msgs/Odometry"}};
  for (const Case& c : cases) {
    for (const bool use_index : {true, false}) {
      SCOPED_TRACE(std::string(c.name) + (use_index ? " indexed" : " sequential"));
      const std::string path = Temp("definition.bag");
      WriteFile(path, BuildBag({TestConnection{}, c.conn}, msgs));
      RosbagReaderConfig config;
      config.use_index = use_index;
      RosbagReader reader(path, config);
      std::size_t odom = 0, scans = 0;
      for (const LogRecord& r : ReadAll(reader)) {
        odom += r.odom.size();
        ++scans;
      }
      EXPECT_EQ(scans, 3u);
      EXPECT_EQ(odom, c.odom);
      EXPECT_EQ(reader.skipped(), c.skipped);
      std::string all;
      for (const auto& w : reader.warnings()) all += w + "\n";
      if (c.warning) {
        EXPECT_NE(all.find(c.warning), std::string::npos) << all;
      } else {
        EXPECT_TRUE(all.empty()) << all;
      }
    }
  }
}

TEST(RosbagOdometryTest, MalformedOdometryIsSkippedAndAZeroStampTakesTheRecordTime) {
  TestOdometry zero = Odom(1, 0, 0);
  std::vector<TestMessage> msgs = {{1, 999, 250000000, zero.Serialize()},
                                   {1, 999, 500000000, zero.Serialize().substr(0, 100)},
                                   ScanMessage(1, 1000, 0)};
  const std::string path = Temp("malformed.bag");
  WriteFile(path, BuildBag({TestConnection{}, OdomConnection()}, msgs));
  RosbagReader reader(path);
  const auto records = ReadAll(reader);
  ASSERT_EQ(records.size(), 1u);
  ASSERT_EQ(records[0].odom.size(), 1u);
  EXPECT_DOUBLE_EQ(records[0].odom[0].stamp, 999.25);
  EXPECT_EQ(reader.skipped(), 1u);
  ASSERT_EQ(reader.warnings().size(), 1u);
  EXPECT_NE(reader.warnings()[0].find("malformed nav_msgs/Odometry on /odom"), std::string::npos)
      << reader.warnings()[0];
}

}  // namespace
}  // namespace rackdet
