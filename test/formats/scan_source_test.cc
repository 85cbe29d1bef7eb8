#include "rackdet/formats/scan_source.h"

#include <filesystem>
#include <map>

#include <gtest/gtest.h>
#include <zlib.h>

#include "rackdet/formats/carmen_reader.h"
#include "rackdet/formats/rosbag_reader.h"
#include "rackdet/formats/scan_log.h"
#include "support/test_bag_writer.h"

namespace rackdet {
namespace {

namespace fs = std::filesystem;
using namespace rackdet::testing;

std::string Temp(const std::string& name) { return ::testing::TempDir() + "rec_source_" + name; }

std::string RealFile(const std::string& name) {
  for (const std::string& dir : {std::string(RACKDET_SOURCE_DIR) + "/data/scans/real/",
                                std::string(RACKDET_SHARED_DIR) + "/data/real/"}) {
    if (fs::exists(dir + name)) return dir + name;
  }
  return "";
}

void WriteGzip(const std::string& path, const std::string& text) {
  gzFile f = gzopen(path.c_str(), "wb");
  ASSERT_NE(f, nullptr);
  gzwrite(f, text.data(), static_cast<unsigned>(text.size()));
  gzclose(f);
}

std::map<std::string, int> CountPerSensor(ScanSource& source) {
  std::map<std::string, int> n;
  while (auto rec = source.Next()) ++n[rec->sensor];
  return n;
}

const char kCarmen[] =
    "# CARMEN Logfile\n"
    "# message formats defined: PARAM SYNC ODOM FLASER RLASER TRUEPOS\n"
    "ODOM 0 0 0 0 0 0 0.000246 pippo 0.000246\n"
    "FLASER 3 1 2 3 0 0 0 0 0 0 10.5 host 10.6\n"
    "FLASER 3 1 2 3 0 0 0 0 0 0 10.7 host 10.8\n";

void WriteNative(const std::string& path) {
  SensorSpec spec;
  spec.name = "front";
  spec.angle_min = -1.0;
  spec.angle_increment = 0.5;
  spec.beam_count = 5;
  spec.range_min = 0.05;
  spec.range_max = 20.0;
  spec.scan_period = 0.1;
  ScanLogWriter writer(path, spec);
  writer.WriteComment("a test log");
  for (int i = 0; i < 3; ++i) {
    Scan s;
    s.stamp = i * 0.1;
    s.angle_min = spec.angle_min;
    s.angle_increment = spec.angle_increment;
    s.range_min = spec.range_min;
    s.range_max = spec.range_max;
    s.ranges = {1, 2, 3, 4, 5};
    writer.Write(s);
  }
  writer.Close();
}

TEST(ScanSourceTest, DetectsEachFormatByContentWhateverItsName) {
  // Misleading names on purpose: the content decides.
  const std::string bag = Temp("recording.log.gz");
  TestBagOptions opt;
  TestScan scan;
  WriteFile(bag, BuildBag({TestConnection{}}, {{0, 100, 0, scan.Serialize()}}, opt));
  const std::string carmen_plain = Temp("carmen.bag");
  WriteFile(carmen_plain, kCarmen);
  const std::string carmen_gz = Temp("carmen.scanlog");
  WriteGzip(carmen_gz, kCarmen);
  const std::string native_plain = Temp("native.bag");
  WriteNative(native_plain);
  const std::string native_gz = Temp("native_tmp.gz");
  WriteNative(native_gz);
  const std::string native_gz_renamed = Temp("native.carmen");
  fs::rename(native_gz, native_gz_renamed);

  const std::pair<std::string, ScanFormat> cases[] = {
      {bag, ScanFormat::kRosbag},           {carmen_plain, ScanFormat::kCarmen},
      {carmen_gz, ScanFormat::kCarmen},     {native_plain, ScanFormat::kNative},
      {native_gz_renamed, ScanFormat::kNative}};
  for (const auto& [path, format] : cases) {
    std::string why;
    EXPECT_EQ(DetectScanFormat(path, &why), format)
        << path << " detected as " << ScanFormatName(DetectScanFormat(path)) << ": " << why;
  }

  auto b = OpenAnyScanSource(bag);
  EXPECT_NE(dynamic_cast<RosbagReader*>(b.get()), nullptr);
  EXPECT_EQ(CountPerSensor(*b), (std::map<std::string, int>{{"/scan", 1}}));
  for (const auto& path : {carmen_plain, carmen_gz}) {
    auto c = OpenAnyScanSource(path);
    EXPECT_NE(dynamic_cast<CarmenReader*>(c.get()), nullptr) << path;
    EXPECT_EQ(CountPerSensor(*c), (std::map<std::string, int>{{"FLASER", 2}})) << path;
  }
  for (const auto& path : {native_plain, native_gz_renamed}) {
    auto n = OpenAnyScanSource(path);
    EXPECT_EQ(dynamic_cast<RosbagReader*>(n.get()), nullptr) << path;
    EXPECT_EQ(dynamic_cast<CarmenReader*>(n.get()), nullptr) << path;
    ASSERT_EQ(n->sensors().size(), 1u);
    EXPECT_EQ(n->sensors()[0].name, "front");
    EXPECT_EQ(CountPerSensor(*n), (std::map<std::string, int>{{"front", 3}})) << path;
  }
}

TEST(ScanSourceTest, UnrecognizedContentIsAClearError) {
  const std::string dir = ::testing::TempDir();
  const std::pair<std::string, std::string> cases[] = {
      {"", "empty"},
      {std::string("\x01\x02\x00\x03garbage", 11), "binary"},
      {"# only a comment\n\n", "only comments"},
      {"hello world\n", "'hello'"},
      {"#ROSBAG V1.2\nold bag", "version 1.2"},
  };
  int i = 0;
  for (const auto& [content, reason] : cases) {
    const std::string path = Temp("unknown_" + std::to_string(i++) + ".scanlog");
    WriteFile(path, content);
    try {
      OpenAnyScanSource(path);
      ADD_FAILURE() << "no error for content of case " << i;
    } catch (const std::runtime_error& e) {
      const std::string what = e.what();
      EXPECT_NE(what.find(path), std::string::npos) << what;
      EXPECT_NE(what.find(reason), std::string::npos) << what;
    }
  }
  // A gzip-compressed bag: said so, not "unknown".
  const std::string gz_bag = Temp("bag.gz");
  WriteGzip(gz_bag, BuildBag({TestConnection{}}, {}));
  try {
    OpenAnyScanSource(gz_bag);
    ADD_FAILURE() << "no error for a gzip-compressed bag";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("gzip-compressed ROS bag"), std::string::npos) << e.what();
  }
  EXPECT_THROW(OpenAnyScanSource(Temp("does_not_exist")), std::runtime_error);
}

TEST(ScanSourceTest, TopicSelectsASensorInEveryFormat) {
  const std::string carmen = Temp("topic.log");
  WriteFile(carmen, kCarmen);
  EXPECT_EQ(CountPerSensor(*OpenAnyScanSource(carmen, "FLASER")),
            (std::map<std::string, int>{{"FLASER", 2}}));
  EXPECT_THROW(OpenAnyScanSource(carmen, "RLASER"), std::runtime_error);
  const std::string native = Temp("topic.scanlog");
  WriteNative(native);
  EXPECT_EQ(CountPerSensor(*OpenAnyScanSource(native, "front")),
            (std::map<std::string, int>{{"front", 3}}));
  EXPECT_THROW(OpenAnyScanSource(native, "rear"), std::runtime_error);
}

TEST(ScanSourceTest, EveryRealRecordingOpensWithItsExactScanCounts) {
  const std::pair<const char*, std::map<std::string, int>> cases[] = {
      {"hokuyo-uhg08lx-rooms-negative.bag",
       {{"/left_scan", 435}, {"/rear_scan", 435}, {"/right_scan", 434}}},
      {"hokuyo-uhg08lx-people-legs.bag", {{"/training_scan", 197}}},
      {"hokuyo-urg04lx-lab.bag", {{"/scan", 360}}},
      {"intel-corrected.log.gz", {{"FLASER", 910}}},
      {"aces-corrected.log.gz", {{"FLASER", 440}}},
  };
  int found = 0;
  for (const auto& [name, counts] : cases) {
    const std::string path = RealFile(name);
    if (path.empty()) continue;
    ++found;
    auto source = OpenAnyScanSource(path);
    EXPECT_EQ(CountPerSensor(*source), counts) << name;
    EXPECT_EQ(source->skipped(), 0u) << name;
  }
  if (found == 0) GTEST_SKIP() << "no real recording in data/scans/real/ or ../shared/data/real/";
}

}  // namespace
}  // namespace rackdet
