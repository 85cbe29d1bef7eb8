// rackdet_fuzz_seeds DIR: writes small generated seeds that are awkward to commit as bytes:
// ROS bags (uncompressed, bz2 and lz4 chunks; with and without the index; a second,
// non-LaserScan connection; a wildcard md5sum) into DIR/rosbag_reader/, a few kB each, so
// the fuzzer mutates whole bags, index included, within its -max_len (the real bags of
// data/scans/real are megabytes and only their first bytes fit); and sensor sessions as
// the emulators' encoders write them (SCIP 2.0 PP + MD/GD replies, CoLa-A LMDscandata
// telegrams) into DIR/scip2/ and DIR/cola_a/; and scans in detector_fuzz's encoding (the
// first scans of two logs of data/scans, and the awkward cases) into DIR/detector/.
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/sensors/cola_a.h"
#include "rackdet/sensors/scip2.h"
#include "support/test_bag_writer.h"

namespace t = rackdet::testing;

namespace {

std::vector<t::TestMessage> Messages(int count, bool intensities) {
  std::vector<t::TestMessage> msgs;
  for (int i = 0; i < count; ++i) {
    t::TestScan scan;
    scan.seq = static_cast<std::uint32_t>(i);
    scan.sec = 100 + static_cast<std::uint32_t>(i);
    scan.ranges = {1.0f, 2.0f, 0.01f, 4.0f, 1e30f, 6.0f, 7.0f};
    if (intensities) scan.intensities = {10, 20, 30, 40, 50, 60, 70};
    msgs.push_back({0, scan.sec, 0, scan.Serialize()});
  }
  return msgs;
}

rackdet::Scan SensorScan(int beams, bool intensities) {
  rackdet::Scan scan;
  scan.angle_increment = 0.25 * rackdet::kPi / 180.0;
  scan.angle_min = -0.5 * (beams - 1) * scan.angle_increment;
  scan.range_min = 0.06;
  scan.range_max = 30.0;
  for (int i = 0; i < beams; ++i) {
    // A wall with a gap and an error code, so that every value class is present.
    scan.ranges.push_back(i % 17 == 0 ? 0.0f : i % 29 == 0 ? 0.01f : 1.0f + 0.01f * static_cast<float>(i % 100));
    if (intensities) scan.intensities.push_back(static_cast<float>(100 + i % 50));
  }
  return scan;
}

void WriteSensorSeeds(const std::filesystem::path& root) {
  namespace scip2 = rackdet::scip2;
  namespace cola_a = rackdet::cola_a;
  std::filesystem::create_directories(root / "scip2");
  std::filesystem::create_directories(root / "cola_a");
  for (int beams : {21, 181, 1081}) {
    const rackdet::Scan scan = SensorScan(beams, false);
    rackdet::SensorSpec spec;
    spec.name = "ust";
    spec.angle_min = scan.angle_min;
    spec.angle_increment = scan.angle_increment;
    spec.beam_count = beams;
    spec.range_min = scan.range_min;
    spec.range_max = scan.range_max;
    spec.scan_period = 0.025;
    const scip2::SensorParameters p = scip2::ParametersForSpec(spec);
    std::vector<std::uint32_t> mm;
    for (float r : scan.ranges) mm.push_back(static_cast<std::uint32_t>(r * 1000.0f));
    std::string md = scip2::MdCommand(p.amin, p.amax);
    md.pop_back();  // the echo, without its LF
    std::string session = scip2::EncodeParametersReply(p) + scip2::EncodeReply(md, "00") +
                          scip2::EncodeMeasurementReply(md, "99", 1234, mm) +
                          scip2::EncodeMeasurementReply(md, "99", 16777215, mm);
    std::string gd = "GD" + md.substr(2, 10);
    session += scip2::EncodeMeasurementReply(gd, "00", 77, mm);
    t::WriteFile((root / "scip2" / ("session-" + std::to_string(beams))).string(), session);

    for (bool rssi : {false, true}) {
      const cola_a::ScanData data = cola_a::ScanDataFromScan(SensorScan(beams, rssi));
      const std::string telegram = cola_a::Frame(cola_a::EncodeScanData(data));
      const std::string stream = cola_a::Frame("sEA LMDscandata 1") + "garbage" + telegram +
                                 telegram.substr(0, telegram.size() / 2) + telegram;
      t::WriteFile((root / "cola_a" / ("stream-" + std::to_string(beams) + (rssi ? "-rssi" : ""))).string(), stream);
    }
  }
}

template <typename T>
void Append(std::string* out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out->append(bytes, sizeof(T));
}

// A scan in detector_fuzz's input encoding (see test/fuzz/detector_fuzz.cc): mode, beam
// count, angles, range limits, the hint's bytes when the mode asks for one, the ranges.
std::string EncodeDetectorInput(std::uint8_t mode, std::uint32_t beams, const rackdet::Scan& scan,
                                const std::optional<rackdet::TruthRack>& hint,
                                std::uint8_t hint_rack) {
  std::string out;
  Append(&out, mode);
  // The target reads 1 + u32 % 4096, or with the top bit 1 + (the rest) % 100000.
  Append(&out, static_cast<std::uint32_t>(beams > 4096 ? (beams - 1) | 0x80000000u : beams - 1));
  Append(&out, scan.angle_min);
  Append(&out, scan.angle_increment);
  Append(&out, static_cast<float>(scan.range_min));
  Append(&out, static_cast<float>(scan.range_max));
  if (mode & 4) {
    const rackdet::Pose2 p = hint ? hint->T_sensor_rack : rackdet::Pose2();
    Append(&out, hint_rack);
    for (double v : {p.x, p.y, p.yaw, 0.5, 0.35}) Append(&out, static_cast<float>(v));
  }
  for (float r : scan.ranges) Append(&out, r);
  return out;
}

rackdet::LogRecord FirstRecord(const std::string& log) {
  const auto source = rackdet::OpenScanLog(std::string(RACKDET_SOURCE_DIR) + "/data/scans/" + log);
  std::optional<rackdet::LogRecord> rec = source->Next();
  if (!rec) throw std::runtime_error(log + " has no scan");
  return *rec;
}

void WriteDetectorSeeds(const std::filesystem::path& root) {
  const std::filesystem::path dir = root / "detector";
  std::filesystem::create_directories(dir);
  const auto write = [&dir](const std::string& name, const std::string& bytes) {
    t::WriteFile((dir / name).string(), bytes);
  };
  const rackdet::LogRecord a = FirstRecord("dock-approach-rack-a-tim571.log.gz");
  const rackdet::LogRecord b = FirstRecord("dock-approach-rack-b-ust10lx.log.gz");
  const auto beams_of = [](const rackdet::Scan& s) {
    return static_cast<std::uint32_t>(s.ranges.size());
  };
  const std::optional<rackdet::TruthRack> truth_a =
      a.truth.empty() ? std::nullopt : std::optional<rackdet::TruthRack>(a.truth[0]);
  const std::optional<rackdet::TruthRack> truth_b =
      b.truth.empty() ? std::nullopt : std::optional<rackdet::TruthRack>(b.truth[0]);
  write("real-rack-a-tim571", EncodeDetectorInput(0, beams_of(a.scan), a.scan, std::nullopt, 0));
  // Hint byte 2: the second rack type of the sorted list (rack-b), at the truth's pose.
  write("real-rack-b-ust10lx-hint", EncodeDetectorInput(4, beams_of(b.scan), b.scan, truth_b, 2));
  write("real-rack-a-tim571-hint-any",
        EncodeDetectorInput(4, beams_of(a.scan), a.scan, truth_a, 0));

  rackdet::Scan reversed = a.scan;  // the same beams, clockwise
  reversed.angle_min = a.scan.Angle(a.scan.ranges.size() - 1);
  reversed.angle_increment = -a.scan.angle_increment;
  std::reverse(reversed.ranges.begin(), reversed.ranges.end());
  write("real-rack-a-reversed",
        EncodeDetectorInput(0, beams_of(reversed), reversed, std::nullopt, 0));

  rackdet::Scan one = a.scan;
  one.ranges = {2.0f};
  write("one-beam", EncodeDetectorInput(0, 1, one, std::nullopt, 0));
  // The real ranges repeated over 100 000 beams and the same field of view.
  rackdet::Scan fine = a.scan;
  fine.angle_increment =
      a.scan.angle_increment * static_cast<double>(a.scan.ranges.size()) / 100000.0;
  write("100000-beams", EncodeDetectorInput(0, 100000, fine, std::nullopt, 0));
  // Three turns of 2000 beams, the real ranges repeated.
  rackdet::Scan turns = a.scan;
  turns.angle_min = -rackdet::kPi;
  turns.angle_increment = 3.0 * 2.0 * rackdet::kPi / 2000.0;
  write("three-turns", EncodeDetectorInput(0, 2000, turns, std::nullopt, 0));
  // An increment so large that the later beams' angles overflow to inf.
  rackdet::Scan huge = a.scan;
  huge.angle_increment = 1e304;
  write("angles-overflow", EncodeDetectorInput(0, 100000, huge, std::nullopt, 0));
  rackdet::Scan tiny = a.scan;
  tiny.angle_increment = 1e-300;
  write("tiny-increment", EncodeDetectorInput(0, beams_of(a.scan), tiny, std::nullopt, 0));

  rackdet::Scan special = a.scan;
  special.ranges = {1.5f};
  write("all-equal", EncodeDetectorInput(1, 811, special, std::nullopt, 0));
  write("all-nan", EncodeDetectorInput(2, 811, special, std::nullopt, 0));
  write("all-inf", EncodeDetectorInput(3, 811, special, std::nullopt, 0));
  special.ranges = {std::nanf(""), -HUGE_VALF, HUGE_VALF, -1.0f, 1e-40f, 0.0f, 3.0f};
  write("special-values", EncodeDetectorInput(0, 100000, special, std::nullopt, 0));
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: rackdet_fuzz_seeds DIR\n");
    return 2;
  }
  try {
    const std::filesystem::path dir = std::filesystem::path(argv[1]) / "rosbag_reader";
    std::filesystem::create_directories(dir);
    t::TestConnection other;
    other.id = 1;
    other.topic = "/chatter";
    other.type = "std_msgs/String";
    other.md5sum = "992ce8a1687cec8c8bd883ec73ca41d1";
    other.definition = "string data\n";
    t::TestConnection wildcard;
    wildcard.id = 2;
    wildcard.topic = "/scan_any";
    wildcard.md5sum = "*";
    for (const char* compression : {"none", "bz2", "lz4"}) {
      for (bool index : {true, false}) {
        t::TestBagOptions opt;
        opt.compression = compression;
        opt.write_index = index;
        opt.messages_per_chunk = 2;
        std::vector<t::TestMessage> msgs = Messages(4, index);
        msgs.push_back({1, 101, 5, t::U32(5) + "hello"});
        t::TestMessage any = msgs[0];
        any.conn = 2;
        msgs.push_back(any);
        const std::string name = std::string(compression) + (index ? "-indexed" : "-unindexed") + ".bag";
        t::WriteFile((dir / name).string(), t::BuildBag({t::TestConnection{}, other, wildcard}, msgs, opt));
      }
    }
    WriteSensorSeeds(argv[1]);
    WriteDetectorSeeds(argv[1]);
    t::TestBagOptions one;
    t::WriteFile((dir / "one-message.bag").string(), t::BuildBag({t::TestConnection{}}, Messages(1, false), one));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "rackdet_fuzz_seeds: %s\n", e.what());
    return 1;
  }
  return 0;
}
