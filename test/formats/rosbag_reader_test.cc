#include "rackdet/formats/rosbag_reader.h"

#include <sys/resource.h>

#include <cmath>
#include <filesystem>
#include <map>
#include <random>

#include <gtest/gtest.h>

#include "support/test_bag_writer.h"

namespace rackdet {
namespace {

namespace fs = std::filesystem;
using namespace rackdet::testing;

// A real bag: the repository's copy, else ../shared's; empty if neither is there.
std::string RealBag(const std::string& name) {
  for (const std::string& dir : {std::string(RACKDET_SOURCE_DIR) + "/data/scans/real/",
                                std::string(RACKDET_SHARED_DIR) + "/data/real/"}) {
    if (fs::exists(dir + name)) return dir + name;
  }
  return "";
}

#define REQUIRE_BAG(var, name)                                                        \
  const std::string var = RealBag(name);                                              \
  if (var.empty()) GTEST_SKIP() << name << " is in neither data/scans/real/ nor "     \
                                << RACKDET_SHARED_DIR "/data/real/"

std::string Temp(const std::string& name) { return ::testing::TempDir() + "rec_bag_" + name; }

struct Counted {
  std::map<std::string, int> per_topic;
  std::vector<LogRecord> records;
};

Counted ReadAll(RosbagReader& reader) {
  Counted c;
  while (auto rec = reader.Next()) {
    ++c.per_topic[rec->sensor];
    c.records.push_back(std::move(*rec));
  }
  return c;
}

struct RealCase {
  const char* file;
  std::map<std::string, int> counts;
  double angle_min, angle_increment, range_min, range_max;
  int beams;
  const char* first_topic;
  double first_stamp;
};

const RealCase kRealBags[] = {
    {"hokuyo-uhg08lx-rooms-negative.bag",
     {{"/left_scan", 435}, {"/rear_scan", 435}, {"/right_scan", 434}},
     -2.3561945, 0.00613592332, 0.03, 11.0, 768, "/left_scan", 1394219504.572257250},
    {"hokuyo-uhg08lx-people-legs.bag", {{"/training_scan", 197}},
     -2.3561945, 0.00613592332, 0.03, 11.0, 768, "/training_scan", 1393615837.429165250},
    {"hokuyo-urg04lx-lab.bag", {{"/scan", 360}},
     -2.08621383, 0.00613592332, 0.02, 5.6, 681, "/scan", 1282836370.970876375},
};

TEST(RosbagReaderTest, RealBagsGiveTheirExactScanCountsAndGeometry) {
  for (const RealCase& c : kRealBags) {
    REQUIRE_BAG(path, c.file);
    for (const bool use_index : {true, false}) {
      SCOPED_TRACE(std::string(c.file) + (use_index ? " through the index" : " sequentially"));
      RosbagReaderConfig config;
      config.use_index = use_index;
      RosbagReader reader(path, config);
      EXPECT_EQ(reader.indexed(), use_index) << reader.note();
      const Counted got = ReadAll(reader);
      EXPECT_EQ(got.per_topic, c.counts);
      EXPECT_EQ(reader.skipped(), 0u);
      ASSERT_FALSE(got.records.empty());
      const LogRecord& first = got.records.front();
      EXPECT_EQ(first.sensor, c.first_topic);
      EXPECT_NEAR(first.scan.stamp, c.first_stamp, 1e-6);
      EXPECT_NEAR(first.scan.angle_min, c.angle_min, 1e-6);
      EXPECT_NEAR(first.scan.angle_increment, c.angle_increment, 1e-9);
      EXPECT_NEAR(first.scan.range_min, c.range_min, 1e-6);
      EXPECT_NEAR(first.scan.range_max, c.range_max, 1e-6);
      EXPECT_EQ(static_cast<int>(first.scan.ranges.size()), c.beams);
      // Every topic is a sensor with the same geometry.
      ASSERT_EQ(reader.sensors().size(), c.counts.size());
      for (const SensorSpec& s : reader.sensors()) {
        EXPECT_EQ(c.counts.count(s.name), 1u) << s.name;
        EXPECT_EQ(s.beam_count, c.beams);
        EXPECT_NEAR(s.angle_increment, c.angle_increment, 1e-9);
      }
    }
  }
}

TEST(RosbagReaderTest, IndexGivesEveryTopicsSensorBeforeTheFirstScan) {
  REQUIRE_BAG(path, "hokuyo-uhg08lx-rooms-negative.bag");
  RosbagReader reader(path);
  ASSERT_TRUE(reader.indexed()) << reader.note();
  const auto sensors = reader.sensors();
  ASSERT_EQ(sensors.size(), 3u);
  EXPECT_EQ(sensors[0].name, "/left_scan");
  EXPECT_NEAR(sensors[0].scan_period, 0.13333334, 1e-6);
}

TEST(RosbagReaderTest, IndexedMessagesAreInTimeOrderAndMatchSequentialReading) {
  REQUIRE_BAG(path, "hokuyo-uhg08lx-rooms-negative.bag");
  RosbagReader indexed(path);
  RosbagReaderConfig seq_config;
  seq_config.use_index = false;
  RosbagReader sequential(path, seq_config);
  const Counted a = ReadAll(indexed), b = ReadAll(sequential);
  ASSERT_EQ(a.records.size(), b.records.size());
  for (std::size_t i = 1; i < a.records.size(); ++i) {
    ASSERT_LE(a.records[i - 1].scan.stamp, a.records[i].scan.stamp) << "record " << i;
  }
  // Same scans, whichever way they were found: compare per topic in order.
  std::map<std::string, std::vector<const Scan*>> by_topic_a, by_topic_b;
  for (const auto& r : a.records) by_topic_a[r.sensor].push_back(&r.scan);
  for (const auto& r : b.records) by_topic_b[r.sensor].push_back(&r.scan);
  for (const auto& [topic, scans] : by_topic_a) {
    ASSERT_EQ(scans.size(), by_topic_b[topic].size()) << topic;
    for (std::size_t i = 0; i < scans.size(); ++i) {
      EXPECT_EQ(scans[i]->stamp, by_topic_b[topic][i]->stamp) << topic << " " << i;
      EXPECT_EQ(scans[i]->ranges, by_topic_b[topic][i]->ranges) << topic << " " << i;
    }
  }
}

TEST(RosbagReaderTest, HokuyoErrorCodesStayInvalidBeams) {
  REQUIRE_BAG(path, "hokuyo-uhg08lx-rooms-negative.bag");
  RosbagReader reader(path);
  const auto rec = reader.Next();
  ASSERT_TRUE(rec);
  // The first /left_scan has 217 ranges below range_min (error codes), kept as recorded.
  int below = 0;
  for (std::size_t i = 0; i < rec->scan.ranges.size(); ++i) {
    if (rec->scan.ranges[i] < rec->scan.range_min) {
      ++below;
      EXPECT_FALSE(rec->scan.IsValid(i)) << "beam " << i << " = " << rec->scan.ranges[i];
    }
  }
  EXPECT_EQ(below, 217);
  EXPECT_FLOAT_EQ(rec->scan.ranges[0], 0.118f);
}

TEST(RosbagReaderTest, TopicSelectsOneSensorAndUnknownTopicsAreClearErrors) {
  REQUIRE_BAG(path, "hokuyo-uhg08lx-rooms-negative.bag");
  RosbagReaderConfig config;
  config.topic = "/rear_scan";
  RosbagReader reader(path, config);
  const Counted got = ReadAll(reader);
  EXPECT_EQ(got.per_topic, (std::map<std::string, int>{{"/rear_scan", 435}}));
  config.topic = "/front_scan";
  try {
    RosbagReader bad(path, config);
    FAIL() << "expected an error for a missing topic";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/left_scan, /rear_scan, /right_scan"), std::string::npos)
        << e.what();
  }
}

TEST(RosbagReaderTest, NonScanTopicIsAClearError) {
  REQUIRE_BAG(path, "hokuyo-uhg08lx-people-legs.bag");
  RosbagReaderConfig config;
  config.topic = "/leg_cluster_positions";
  try {
    RosbagReader bad(path, config);
    FAIL() << "expected an error for a PoseArray topic";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("geometry_msgs/PoseArray"), std::string::npos) << e.what();
  }
}

std::vector<TestMessage> ScanMessages(int n, std::uint32_t conn = 0) {
  std::vector<TestMessage> msgs;
  for (int i = 0; i < n; ++i) {
    TestScan s;
    s.seq = static_cast<std::uint32_t>(i);
    s.sec = 1000 + static_cast<std::uint32_t>(i);
    s.nsec = 250000000;
    s.ranges = {0.01f, 1.5f + static_cast<float>(i), 3.25f, INFINITY, 0.0f, 9.5f, 12.0f};
    s.intensities = {1, 2, 3, 4, 5, 6, static_cast<float>(i)};
    msgs.push_back({conn, s.sec, s.nsec, s.Serialize()});
  }
  return msgs;
}

TEST(RosbagReaderTest, DecodesUncompressedBz2AndLz4ChunksExactly) {
  const auto msgs = ScanMessages(25);
  for (const std::string compression : {"none", "bz2", "lz4"}) {
    for (const bool use_index : {true, false}) {
      SCOPED_TRACE(compression + (use_index ? " indexed" : " sequential"));
      TestBagOptions opt;
      opt.compression = compression;
      opt.messages_per_chunk = 10;  // three chunks
      const std::string path = Temp("codec_" + compression + ".bag");
      WriteFile(path, BuildBag({TestConnection{}}, msgs, opt));
      RosbagReaderConfig config;
      config.use_index = use_index;
      RosbagReader reader(path, config);
      EXPECT_EQ(reader.indexed(), use_index) << reader.note();
      const Counted got = ReadAll(reader);
      EXPECT_EQ(reader.skipped(), 0u);
      ASSERT_EQ(got.records.size(), 25u);
      for (int i = 0; i < 25; ++i) {
        const Scan& s = got.records[static_cast<std::size_t>(i)].scan;
        EXPECT_DOUBLE_EQ(s.stamp, 1000.25 + i);
        EXPECT_FLOAT_EQ(s.ranges[1], 1.5f + static_cast<float>(i));
        EXPECT_TRUE(std::isinf(s.ranges[3]));
        ASSERT_EQ(s.intensities.size(), 7u);
        EXPECT_EQ(s.intensities[6], static_cast<float>(i));
        EXPECT_FLOAT_EQ(static_cast<float>(s.angle_min), -1.5f);
        EXPECT_FLOAT_EQ(static_cast<float>(s.range_min), 0.05f);
      }
      // Beam 0 is below range_min (an error code), beam 4 is 0: both invalid.
      EXPECT_FALSE(got.records[0].scan.IsValid(0));
      EXPECT_FALSE(got.records[0].scan.IsValid(4));
      EXPECT_TRUE(got.records[0].scan.IsValid(1));
    }
  }
}

TEST(RosbagReaderTest, IndexOrdersMessagesByTime) {
  auto msgs = ScanMessages(6);
  std::swap(msgs[1], msgs[4]);  // recorded out of order
  const std::string path = Temp("order.bag");
  WriteFile(path, BuildBag({TestConnection{}}, msgs));
  RosbagReader indexed(path);
  RosbagReaderConfig seq;
  seq.use_index = false;
  RosbagReader sequential(path, seq);
  const Counted a = ReadAll(indexed), b = ReadAll(sequential);
  ASSERT_EQ(a.records.size(), 6u);
  ASSERT_EQ(b.records.size(), 6u);
  for (int i = 0; i < 6; ++i) {
    EXPECT_DOUBLE_EQ(a.records[static_cast<std::size_t>(i)].scan.stamp, 1000.25 + i);
  }
  EXPECT_DOUBLE_EQ(b.records[1].scan.stamp, 1004.25);  // file order
}

TEST(RosbagReaderTest, ADifferentLaserScanDefinitionIsSkippedOrAnError) {
  TestConnection good;
  good.id = 0;
  good.topic = "/good";
  TestConnection other_md5 = good;
  other_md5.id = 1;
  other_md5.topic = "/other_md5";
  other_md5.md5sum = "0123456789abcdef0123456789abcdef";
  TestConnection other_def = good;
  other_def.id = 2;
  other_def.topic = "/other_def";
  other_def.md5sum = "*";
  other_def.definition = "Header header\nfloat64 angle_min\nfloat64[] ranges\n";
  TestConnection wildcard = good;
  wildcard.id = 3;
  wildcard.topic = "/wildcard";
  wildcard.md5sum = "*";
  std::vector<TestMessage> msgs;
  for (std::uint32_t c = 0; c < 4; ++c) {
    for (const auto& m : ScanMessages(4, c)) msgs.push_back(m);
  }
  const std::string path = Temp("definition.bag");
  WriteFile(path, BuildBag({good, other_md5, other_def, wildcard}, msgs));
  for (const bool use_index : {true, false}) {
    SCOPED_TRACE(use_index ? "indexed" : "sequential");
    RosbagReaderConfig config;
    config.use_index = use_index;
    RosbagReader reader(path, config);
    const Counted got = ReadAll(reader);
    EXPECT_EQ(got.per_topic, (std::map<std::string, int>{{"/good", 4}, {"/wildcard", 4}}));
    EXPECT_EQ(reader.skipped(), 8u);
    std::string all;
    for (const auto& w : reader.warnings()) all += w + "\n";
    EXPECT_NE(all.find("/other_md5: LaserScan definition differs: md5sum 0123"), std::string::npos)
        << all;
    EXPECT_NE(all.find("/other_def: LaserScan definition differs"), std::string::npos) << all;
  }
  RosbagReaderConfig chosen;
  chosen.topic = "/other_md5";
  EXPECT_THROW(RosbagReader(path, chosen), FormatError);
}

TEST(RosbagReaderTest, MissingIndexIsReadSequentially) {
  TestBagOptions opt;
  opt.write_index = false;
  opt.messages_per_chunk = 4;
  const std::string path = Temp("unindexed.bag");
  WriteFile(path, BuildBag({TestConnection{}}, ScanMessages(9), opt));
  RosbagReader reader(path);
  EXPECT_FALSE(reader.indexed());
  EXPECT_NE(reader.note().find("no index"), std::string::npos) << reader.note();
  EXPECT_EQ(ReadAll(reader).records.size(), 9u);
  EXPECT_EQ(reader.skipped(), 0u);
}

// Patches the bag header's index_pos (at byte 13 + 4 + field offsets) of a copy.
std::string WithIndexPos(const std::string& bag, std::uint64_t index_pos) {
  std::string b = bag;
  const auto at = b.find("index_pos=");
  if (at == std::string::npos || at > 200) throw std::logic_error("no index_pos");
  std::memcpy(&b[at + 10], &index_pos, 8);
  return b;
}

TEST(RosbagReaderTest, BrokenIndexFallsBackToSequentialWithTheSameScans) {
  REQUIRE_BAG(path, "hokuyo-urg04lx-lab.bag");
  const std::string bag = ReadFile(path);
  for (const std::uint64_t bad : {std::uint64_t{5000}, std::uint64_t{bag.size() + 10},
                                  std::uint64_t{bag.size() - 7}, std::uint64_t{0}}) {
    SCOPED_TRACE("index_pos " + std::to_string(bad));
    const std::string copy = Temp("broken_index.bag");
    WriteFile(copy, WithIndexPos(bag, bad));
    RosbagReader reader(copy);
    EXPECT_FALSE(reader.indexed());
    EXPECT_FALSE(reader.note().empty());
    const Counted got = ReadAll(reader);
    EXPECT_EQ(got.per_topic, (std::map<std::string, int>{{"/scan", 360}}));
    EXPECT_EQ(reader.skipped(), 0u);
  }
}

TEST(RosbagReaderTest, TruncatedBagIsAClearErrorOrACountedSkip) {
  REQUIRE_BAG(path, "hokuyo-uhg08lx-people-legs.bag");
  const std::string bag = ReadFile(path);
  const std::string copy = Temp("truncated.bag");
  // Inside the magic, inside the bag header, right after it, inside the chunk, in its index
  // records, in the connection records at the end, in the last chunk info.
  for (const std::size_t cut : {std::size_t{6}, std::size_t{60}, std::size_t{4117},
                                std::size_t{4200}, std::size_t{400000}, std::size_t{736700},
                                std::size_t{745000}, bag.size() - 10}) {
    SCOPED_TRACE("cut at " + std::to_string(cut));
    WriteFile(copy, bag.substr(0, cut));
    if (cut < 4117) {
      EXPECT_THROW(RosbagReader reader(copy), FormatError);
      continue;
    }
    RosbagReader reader(copy);
    EXPECT_FALSE(reader.indexed());
    const Counted got = ReadAll(reader);
    const int n = got.per_topic.count("/training_scan") ? got.per_topic.at("/training_scan") : 0;
    EXPECT_LE(n, 197);
    if (cut >= 736666) {
      EXPECT_EQ(n, 197);  // the chunk is whole: only index records are lost
    } else if (cut > 4117) {
      EXPECT_LT(n, 197);
    }
    if (cut > 4117) {
      EXPECT_EQ(reader.skipped(), 1u);
      ASSERT_FALSE(reader.warnings().empty());
    }
  }
}

TEST(RosbagReaderTest, TruncatedCompressedChunksAreACountedSkip) {
  for (const std::string compression : {"bz2", "lz4"}) {
    SCOPED_TRACE(compression);
    TestBagOptions opt;
    opt.compression = compression;
    const std::string bag = BuildBag({TestConnection{}}, ScanMessages(40), opt);
    const std::string copy = Temp("truncated_" + compression + ".bag");
    // The first chunk follows the 4117-byte start; cut inside its length field and data.
    std::uint32_t header_len = 0, data_len = 0;
    std::memcpy(&header_len, &bag[4117], 4);
    std::memcpy(&data_len, &bag[4117 + 4 + header_len], 4);
    const std::size_t data_pos = 4117 + 8 + header_len;
    for (const std::size_t cut : {data_pos - 2, data_pos + data_len / 5, data_pos + data_len / 2,
                                  data_pos + data_len - 1}) {
      WriteFile(copy, bag.substr(0, cut));
      RosbagReader reader(copy);
      const Counted got = ReadAll(reader);
      EXPECT_LE(got.records.size(), 40u) << "cut " << cut;  // a lost frame trailer loses no data
      EXPECT_EQ(reader.skipped(), 1u) << "cut " << cut;
      for (std::size_t i = 0; i < got.records.size(); ++i) {
        EXPECT_DOUBLE_EQ(got.records[i].scan.stamp, 1000.25 + static_cast<double>(i));
      }
    }
  }
}

TEST(RosbagReaderTest, MalformedMessageIsACountedSkip) {
  auto msgs = ScanMessages(5);
  msgs[2].data.resize(msgs[2].data.size() - 6);  // ranges cut short
  msgs[3].data += "xx";                          // trailing bytes
  const std::string path = Temp("malformed.bag");
  WriteFile(path, BuildBag({TestConnection{}}, msgs));
  RosbagReader reader(path);
  EXPECT_EQ(ReadAll(reader).records.size(), 3u);
  EXPECT_EQ(reader.skipped(), 2u);
}

TEST(RosbagReaderTest, CorruptedBytesNeverCrash) {
  TestBagOptions opt;
  opt.messages_per_chunk = 5;
  const std::string bag = BuildBag({TestConnection{}}, ScanMessages(12), opt);
  std::mt19937 rng(42);
  std::uniform_int_distribution<std::size_t> where(13, bag.size() - 1);
  std::uniform_int_distribution<int> byte(0, 255);
  const std::string copy = Temp("corrupt.bag");
  int opened = 0;
  for (int trial = 0; trial < 200; ++trial) {
    std::string b = bag;
    for (int k = 0; k < 4; ++k) b[where(rng)] = static_cast<char>(byte(rng));
    WriteFile(copy, b);
    try {
      RosbagReader reader(copy);
      ++opened;
      std::size_t n = 0;
      while (reader.Next()) ++n;
      EXPECT_LE(n, 12u);
    } catch (const std::runtime_error&) {
      // a clear error at open (bag header hit) is fine
    }
  }
  EXPECT_GT(opened, 150);
}

TEST(RosbagReaderTest, DefinitionCheckAcceptsRealAndRejectsOtherDefinitions) {
  EXPECT_TRUE(IsLaserScanDefinition(TestLaserScanDefinition()));
  std::string old_header = TestLaserScanDefinition();
  old_header.replace(old_header.find("std_msgs/Header"), 15, "roslib/Header");
  EXPECT_TRUE(IsLaserScanDefinition(old_header));
  std::string swapped = TestLaserScanDefinition();
  swapped.replace(swapped.find("float32 angle_max"), 17, "float64 angle_max");
  EXPECT_FALSE(IsLaserScanDefinition(swapped));
  std::string header = TestLaserScanDefinition();
  header.replace(header.find("uint32 seq"), 10, "uint64 seq");
  EXPECT_FALSE(IsLaserScanDefinition(header));
  EXPECT_FALSE(IsLaserScanDefinition("Header header\nfloat32[] ranges\n"));
}

TEST(RosbagReaderTest, NotABagIsAFormatError) {
  const std::string path = Temp("not_a_bag.bag");
  WriteFile(path, "FLASER 3 1 2 3\n");
  EXPECT_THROW(RosbagReader reader(path), FormatError);
  EXPECT_THROW(RosbagReader reader(Temp("does_not_exist.bag")), std::runtime_error);
}

// [MB] the process's peak resident set so far.
double PeakRssMb() {
  rusage usage{};
  getrusage(RUSAGE_SELF, &usage);
  return static_cast<double>(usage.ru_maxrss) / 1024.0;  // ru_maxrss is in kB on Linux
}

// Patches the "size" field of the first chunk record of a bag (its declared uncompressed size).
std::string WithChunkSize(const std::string& bag, std::uint32_t size) {
  std::string b = bag;
  const auto at = b.find("size=", b.find("compression="));
  if (at == std::string::npos) throw std::logic_error("no chunk size field");
  std::memcpy(&b[at + 5], &size, 4);
  return b;
}

// Found by fuzzing (scripts/fuzz.sh, rosbag_reader): a compressed chunk declaring ~1 GB made
// the reader allocate and zero-fill all of it before decompressing a few bytes: seconds, and
// more memory than the i.MX6Q has. The buffer now grows with the real output.
TEST(RosbagReaderTest, ChunkDeclaringAGigabyteIsReportedWithoutAllocatingIt) {
  const double before_mb = PeakRssMb();
  for (const char* compression : {"bz2", "lz4"}) {
    for (bool index : {true, false}) {
      SCOPED_TRACE(std::string(compression) + (index ? " indexed" : " sequential"));
      TestBagOptions opt;
      opt.compression = compression;
      opt.messages_per_chunk = 3;
      const std::string path = Temp("chunk_1gb.bag");
      WriteFile(path, WithChunkSize(BuildBag({TestConnection{}}, ScanMessages(6), opt), 0x3fffffffu));
      RosbagReaderConfig config;
      config.use_index = index;
      RosbagReader reader(path, config);
      const Counted got = ReadAll(reader);
      // The short chunk is reported, and its messages salvaged as for any short chunk.
      EXPECT_EQ(got.records.size(), 6u);
      ASSERT_FALSE(reader.warnings().empty());
      EXPECT_NE(reader.warnings().front().find("fewer bytes than the chunk's declared size"), std::string::npos)
          << reader.warnings().front();
    }
  }
  {
    // The fuzzer's own input (a mutated bz2 seed bag).
    const std::string path =
        std::string(RACKDET_SOURCE_DIR) + "/test/fuzz/regressions/rosbag_reader/bz2-chunk-declares-1gb.bag";
    ASSERT_TRUE(fs::exists(path)) << path;
    for (bool index : {true, false}) {
      RosbagReaderConfig config;
      config.use_index = index;
      try {
        RosbagReader reader(path, config);
        ReadAll(reader);
        EXPECT_FALSE(reader.warnings().empty());
      } catch (const FormatError& e) {
        ADD_FAILURE() << "the bag header is intact, expected skipped records: " << e.what();
      }
    }
  }
  const double after_mb = PeakRssMb();
  EXPECT_LT(after_mb - before_mb, 256.0) << "peak RSS " << before_mb << " MB -> " << after_mb << " MB";
}

// Chunks larger than the first output buffer (256 kB) still decompress whole.
TEST(RosbagReaderTest, LargeCompressedChunksDecompressWhole) {
  std::vector<TestMessage> msgs;
  for (int i = 0; i < 80; ++i) {
    TestScan s;
    s.seq = static_cast<std::uint32_t>(i);
    s.sec = 1000 + static_cast<std::uint32_t>(i);
    s.ranges.assign(1081, 1.0f + 0.001f * static_cast<float>(i));  // 4.3 kB a message
    msgs.push_back({0, s.sec, 0, s.Serialize()});
  }
  for (const char* compression : {"bz2", "lz4"}) {
    SCOPED_TRACE(compression);
    TestBagOptions opt;
    opt.compression = compression;
    const std::string path = Temp("large_chunk.bag");
    WriteFile(path, BuildBag({TestConnection{}}, msgs, opt));  // one chunk of ~350 kB
    RosbagReader reader(path);
    const Counted got = ReadAll(reader);
    ASSERT_EQ(got.records.size(), 80u);
    EXPECT_EQ(reader.skipped(), 0u);
    EXPECT_FLOAT_EQ(got.records.back().scan.ranges.back(), 1.079f);
  }
}

}  // namespace
}  // namespace rackdet
