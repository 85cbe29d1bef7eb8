// Fault tests of the daemon: rackdetd_fake (the real loop, protocol, config and inputs with
// the deterministic fake detector of daemon_fake.h) against misbehaving sensors (the SCIP 2.0
// and CoLa-A emulators told to fail, recordings with invalid scans and stamps out of order),
// misbehaving clients (many, flooding, garbage, vanishing) and a hostile host (a closed
// stderr, a socket path that is taken or cannot be made, a bad configuration on SIGHUP).
// Each test asserts that the daemon survives, counts what happened in "stats", keeps serving
// the healthy clients and never publishes a detection from an invalid scan. Waits are
// generous (qemu); no assertion is on time.
#include <arpa/inet.h>
#include <fcntl.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "daemon/daemon_fake.h"
#include "daemon/daemon_fake_harness.h"
#include "daemon/log.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/protocol/json.h"
#include "rackdet/sim/sensor_emulators.h"

namespace rackdet {
namespace {

using daemon::JsonValue;
using testing::Client;
using testing::DaemonProcess;
using testing::IsDetection;
using testing::IsStatus;
using testing::kWaitS;
using testing::Num;
using testing::ReadFile;
using testing::Type;
using testing::WriteFile;
namespace fs = std::filesystem;

class DaemonFaultTest : public testing::DaemonFixture {
 protected:
  /// A stats reply (nullopt on timeout); the messages before it go to `before` if given.
  static std::optional<JsonValue> Stats(Client& c, const std::string& id,
                                        std::vector<JsonValue>* before = nullptr) {
    c.Send(R"({"request":"stats","id":")" + id + "\"}");
    return c.ReadUntil(
        [&](const JsonValue& m) {
          const JsonValue* i = m.Find("id");
          return Type(m) == "reply" && i && i->is_string() && i->as_string() == id;
        },
        kWaitS, before);
  }
  /// Stats once every received scan is accounted for (none waiting or in hand any more);
  /// the detections published on the way are appended to `detections`.
  static std::optional<JsonValue> SettledStats(Client& c, std::vector<JsonValue>* detections);
};

double Counter(const JsonValue& stats, const std::string& key);

std::optional<JsonValue> DaemonFaultTest::SettledStats(Client& c,
                                                       std::vector<JsonValue>* detections) {
  const double end = testing::Now() + kWaitS;
  for (int i = 0; testing::Now() < end; ++i) {
    std::vector<JsonValue> before;
    auto s = Stats(c, "settled" + std::to_string(i), &before);
    for (auto& m : before) {
      if (IsDetection(m)) detections->push_back(std::move(m));
    }
    if (!s) return s;
    const double accounted = Counter(*s, "scans_processed") + Counter(*s, "scans_dropped") +
                             Counter(*s, "scans_skipped") + Counter(*s, "scans_malformed") +
                             Counter(*s, "scans_out_of_order");
    if (accounted == Counter(*s, "scans_received")) return s;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  return std::nullopt;
}

double Counter(const JsonValue& stats, const std::string& key) {
  const JsonValue* v = stats.Find(key);
  EXPECT_TRUE(v && v->is_number()) << "stats has no counter '" << key << "'";
  return v && v->is_number() ? v->as_number() : std::nan("");
}

/// Lines of `text` that contain `what`.
int CountLines(const std::string& text, const std::string& what) {
  int n = 0;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) n += line.find(what) != std::string::npos ? 1 : 0;
  return n;
}

/// The N of every "KIND: suppressed N similar messages" line, summed.
std::uint64_t SuppressedCount(const std::string& text, const std::string& kind) {
  std::uint64_t sum = 0;
  const std::string key = kind + ": suppressed ";
  for (std::size_t at = text.find(key); at != std::string::npos; at = text.find(key, at + 1)) {
    sum += std::stoull(text.substr(at + key.size()));
  }
  return sum;
}

std::size_t DetectionCount(const JsonValue& m) { return m.Find("detections")->as_array().size(); }

/// Reads `n` detections; their seq must strictly increase (across calls, through `last_seq`).
::testing::AssertionResult ReadStream(Client& c, int n, double* last_seq,
                                      std::vector<JsonValue>* out = nullptr,
                                      double timeout_s = kWaitS) {
  for (int i = 0; i < n; ++i) {
    const auto m = c.ReadUntil(IsDetection, timeout_s);
    if (!m)
      return ::testing::AssertionFailure()
             << "the stream stopped after " << i << " of " << n << " detections";
    const double seq = Num(*m, "seq");
    if (!(seq > *last_seq)) {
      return ::testing::AssertionFailure()
             << "seq " << seq << " after " << *last_seq << ": not increasing";
    }
    *last_seq = seq;
    if (out) out->push_back(*m);
  }
  return ::testing::AssertionSuccess();
}

bool IsValidUtf8(const std::string& s) {
  for (std::size_t i = 0; i < s.size();) {
    const auto c = static_cast<unsigned char>(s[i]);
    const int extra = c < 0x80           ? 0
                      : (c >> 5) == 0x6  ? 1
                      : (c >> 4) == 0xE  ? 2
                      : (c >> 3) == 0x1E ? 3
                                         : -1;
    if (extra < 0 || i + static_cast<std::size_t>(extra) >= s.size() + (extra == 0 ? 1 : 0))
      return false;
    for (int k = 1; k <= extra; ++k) {
      if ((static_cast<unsigned char>(s[i + static_cast<std::size_t>(k)]) >> 6) != 0x2)
        return false;
    }
    i += static_cast<std::size_t>(extra) + 1;
  }
  return true;
}

// ---------------------------------------------------------------------------------------
// Sensors

SensorSpec UstSpec() {
  SensorSpec s;
  s.name = "UST-10LX";
  s.angle_min = DegToRad(-135.0);
  s.angle_increment = DegToRad(0.25);
  s.beam_count = 1081;
  s.range_min = 0.02;
  s.range_max = 30.0;
  s.scan_period = 0.025;
  return s;
}

SensorSpec TimSpec() {
  SensorSpec s;
  s.name = "TiM571";
  s.angle_min = DegToRad(-135.0);
  s.angle_increment = DegToRad(1.0);
  s.beam_count = 271;
  s.range_min = 0.05;
  s.range_max = 25.0;
  s.scan_period = 1.0 / 15.0;
  return s;
}

ScanFeed SyntheticFeed(const SensorSpec& spec) {
  return [spec, i = std::uint64_t{0}]() mutable -> std::optional<Scan> {
    return SyntheticScan(spec, i++);
  };
}

/// The sensor fault tests, for each protocol: an emulator at 40 Hz and the daemon on it.
class SensorFaultTest : public DaemonFaultTest,
                        public ::testing::WithParamInterface<SensorProtocol> {
 protected:
  SensorSpec Spec() const { return GetParam() == SensorProtocol::kScip2 ? UstSpec() : TimSpec(); }

  std::unique_ptr<DaemonProcess> StartWithEmulator(ScanFeed feed,
                                                   const std::string& input_extra = "") {
    EmulatorOptions eo;
    eo.protocol = GetParam();
    eo.rate_hz = 40.0;
    // Far from the counter's wrap: a stamp 1 s back (kStampBack) is then not mistaken for it.
    eo.clock_start = GetParam() == SensorProtocol::kScip2 ? 1000000u : 1000000000u;
    emulator_ = std::make_unique<SensorEmulator>(eo, Spec(), std::move(feed));
    const std::string scheme = GetParam() == SensorProtocol::kScip2 ? "scip2" : "cola-a";
    // A generous stale timeout: a loaded machine (or qemu) must not look like a stall.
    return Start("[input]\nuri = \"" + scheme +
                 "://127.0.0.1:" + std::to_string(emulator_->port()) +
                 "\"\nreconnect_min_s = 0.05\nreconnect_max_s = 0.5\n" +
                 (input_extra.empty() ? "stale_timeout_s = 3.0\n" : input_extra) +
                 "[output]\nsocket = \"" + socket_ + "\"\nstatus_interval_s = 0\n");
  }

  std::unique_ptr<SensorEmulator> emulator_;
};

const auto kSensorLost = [](const JsonValue& m) {
  return IsStatus(m, "sensor") && m.Find("connected") && !m.Find("connected")->as_bool();
};
const auto kSensorUp = [](const JsonValue& m) {
  return IsStatus(m, "sensor") && m.Find("connected") && m.Find("connected")->as_bool();
};

TEST_P(SensorFaultTest, DropMidFrameIsCountedReconnectedAndStreamingResumes) {
  auto d = StartWithEmulator(SyntheticFeed(Spec()));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  double seq = 0;
  ASSERT_TRUE(ReadStream(c, 5, &seq));
  emulator_->InjectFault(EmulatorFault::kDropMidFrame);
  ASSERT_TRUE(c.ReadUntil(kSensorLost)) << "the drop was not reported";
  ASSERT_TRUE(c.ReadUntil(kSensorUp)) << "the sensor was not reconnected";
  ASSERT_TRUE(ReadStream(c, 5, &seq)) << "detections did not resume";
  const auto s = Stats(c, "s");
  ASSERT_TRUE(s);
  EXPECT_GE(Counter(*s, "sensor_losses"), 1.0);
  EXPECT_GE(Counter(*s, "sensor_connects"), 2.0);
  EXPECT_TRUE(s->Find("sensor_connected")->as_bool());
  EXPECT_GE(emulator_->stats().connections, 2u);
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_P(SensorFaultTest, GarbageAndBadChecksumsAreCountedNotFatal) {
  auto d = StartWithEmulator(SyntheticFeed(Spec()));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  double seq = 0;
  ASSERT_TRUE(ReadStream(c, 5, &seq));
  const auto before = Stats(c, "a");
  ASSERT_TRUE(before);
  for (int i = 0; i < 3; ++i) {
    emulator_->InjectFault(EmulatorFault::kGarbage);
    ASSERT_TRUE(ReadStream(c, 3, &seq));
    emulator_->InjectFault(EmulatorFault::kBadChecksum);
    ASSERT_TRUE(ReadStream(c, 3, &seq));
  }
  const auto after = Stats(c, "b");
  ASSERT_TRUE(after);
  // Each corrupt scan is at least one input error; garbage may be more than one.
  EXPECT_GE(Counter(*after, "input_errors") - Counter(*before, "input_errors"), 3.0);
  EXPECT_EQ(Counter(*after, "sensor_losses"), Counter(*before, "sensor_losses"))
      << "no reason to reconnect";
  EXPECT_EQ(emulator_->stats().connections, 1u);
  EXPECT_NE(ReadFile(log_).find("input error: "), std::string::npos) << "logged";
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_P(SensorFaultTest, StallIsDetectedAsStaleReportedAndReconnected) {
  constexpr double kStaleS = 1.0;
  auto d =
      StartWithEmulator(SyntheticFeed(Spec()), "stale_timeout_s = 1.0\nconnect_timeout_s = 5.0\n");
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  double seq = 0;
  ASSERT_TRUE(ReadStream(c, 5, &seq));
  emulator_->InjectFault(EmulatorFault::kStall);
  // The first loss after the stall (a loaded machine may add an earlier one: skip those
  // that are not stale).
  std::optional<JsonValue> lost;
  for (int i = 0; i < 5 && !lost; ++i) {
    auto m = c.ReadUntil(kSensorLost);
    ASSERT_TRUE(m) << "the stall was not reported";
    if (m->Find("detail")->as_string().find("(stale)") != std::string::npos) lost = m;
  }
  ASSERT_TRUE(lost) << "no loss reported as stale";
  const std::string detail = lost->Find("detail")->as_string();
  // "no scan for X s (stale)": X is at least the configured timeout.
  const std::size_t at = detail.find("no scan for ");
  ASSERT_NE(at, std::string::npos) << detail;
  EXPECT_GE(std::stod(detail.substr(at + 12)), kStaleS) << detail;
  ASSERT_TRUE(c.ReadUntil(kSensorUp)) << "the stalled sensor was not reconnected";
  ASSERT_TRUE(ReadStream(c, 5, &seq)) << "detections did not resume";
  const auto s = Stats(c, "s");
  ASSERT_TRUE(s);
  EXPECT_GE(Counter(*s, "sensor_stale"), 1.0);
  EXPECT_GE(Counter(*s, "sensor_losses"), Counter(*s, "sensor_stale"));
  EXPECT_NE(ReadFile(log_).find("(stale)"), std::string::npos) << "the stale loss is logged";
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_P(SensorFaultTest, ReconnectWithAnotherBeamCountKeepsStreaming) {
  auto d = StartWithEmulator(SyntheticFeed(Spec()));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  double seq = 0;
  ASSERT_TRUE(ReadStream(c, 5, &seq));
  SensorSpec narrow = Spec();
  narrow.beam_count = Spec().beam_count / 2 + 1;
  narrow.angle_min = -0.5 * (narrow.beam_count - 1) * narrow.angle_increment;
  emulator_->ReplaceOnReconnect(narrow, SyntheticFeed(narrow));
  emulator_->InjectFault(EmulatorFault::kDisconnect);
  const std::string beams = std::to_string(narrow.beam_count) + " beams";
  const auto up = c.ReadUntil(kSensorUp);
  ASSERT_TRUE(up) << "not reconnected";
  EXPECT_NE(up->Find("input")->as_string().find(beams), std::string::npos)
      << up->Find("input")->as_string();
  ASSERT_TRUE(ReadStream(c, 10, &seq)) << "detections did not resume with " << beams;
  const auto s = Stats(c, "s");
  ASSERT_TRUE(s);
  EXPECT_NE(s->Find("input")->as_string().find(beams), std::string::npos)
      << s->Find("input")->as_string();
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_P(SensorFaultTest, ScansWithoutAValidBeamNeverYieldADetection) {
  // The feed cycles: a normal scan, every beam NaN, every beam inf, every beam below
  // range_min. On the wire they become the protocols' error codes; decoded, no beam is valid.
  const SensorSpec spec = Spec();
  const auto feed = [spec, i = std::uint64_t{0}]() mutable -> std::optional<Scan> {
    Scan s = SyntheticScan(spec, i);
    const float fill[] = {0.0f, std::nanf(""), std::numeric_limits<float>::infinity(), 0.001f};
    if (i % 4 != 0) std::fill(s.ranges.begin(), s.ranges.end(), fill[i % 4]);
    ++i;
    return s;
  };
  auto d = StartWithEmulator(feed);
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  double seq = 0;
  std::vector<JsonValue> got;
  ASSERT_TRUE(ReadStream(c, 40, &seq, &got));
  int empty = 0, full = 0;
  for (const JsonValue& m : got) {
    // The fake detector finds both racks in any scan it is given, at x = mean valid range
    // (+1 for the second): so an empty message is a scan it was not given.
    if (DetectionCount(m) == 0) {
      ++empty;
      continue;
    }
    ++full;
    EXPECT_EQ(DetectionCount(m), 2u);
    EXPECT_GT(Num(m.Find("detections")->as_array()[0], "x"), 0.5)
        << "a detection from a scan without valid beams";
  }
  EXPECT_GT(empty, 0) << "the invalid scans are published as empty (no rack seen)";
  EXPECT_GT(full, 0);
  const auto s = Stats(c, "s");
  ASSERT_TRUE(s);
  EXPECT_GE(Counter(*s, "scans_no_valid_beam"), static_cast<double>(empty));
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_P(SensorFaultTest, AStampBeforeThePreviousIsNotPublished) {
  auto d = StartWithEmulator(SyntheticFeed(Spec()));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  double seq = 0;
  std::vector<JsonValue> got;
  ASSERT_TRUE(ReadStream(c, 5, &seq, &got));
  // The emulator takes a fault at its next scan, and two injected before that scan would be
  // one: wait for each to be counted before the next (a loaded machine may buffer many
  // detections, so reading a few of them says nothing about the emulator's progress).
  std::optional<JsonValue> s;
  for (int i = 0; i < 3; ++i) {
    emulator_->InjectFault(EmulatorFault::kStampBack);
    const double end = testing::Now() + kWaitS;
    for (int k = 0; testing::Now() < end; ++k) {
      std::vector<JsonValue> before;
      s = Stats(c, "s" + std::to_string(i) + "-" + std::to_string(k), &before);
      ASSERT_TRUE(s);
      for (auto& m : before) {
        if (IsDetection(m)) got.push_back(std::move(m));
      }
      if (Counter(*s, "scans_out_of_order") >= i + 1.0) break;
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  }
  ASSERT_TRUE(ReadStream(c, 5, &seq, &got));
  s = Stats(c, "s");
  ASSERT_TRUE(s);
  EXPECT_EQ(Counter(*s, "scans_out_of_order"), 3.0);
  EXPECT_EQ(Counter(*s, "sensor_losses"), 0.0);
  for (std::size_t k = 1; k < got.size(); ++k) {
    EXPECT_GE(Num(got[k], "stamp"), Num(got[k - 1], "stamp"))
        << "published stamps go back at seq " << Num(got[k], "seq");
  }
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

INSTANTIATE_TEST_SUITE_P(Protocols, SensorFaultTest,
                         ::testing::Values(SensorProtocol::kScip2, SensorProtocol::kColaA),
                         [](const auto& info) {
                           return info.param == SensorProtocol::kScip2 ? "Scip2" : "ColaA";
                         });

/// Writes a scan log of FakeScan geometry (181 beams) with `scans`, and reads them back
/// into it (the log keeps ranges to 0.1 mm: the daemon sees the read-back values).
std::string WriteLog(const std::string& path, std::vector<Scan>& scans) {
  SensorSpec spec;
  spec.name = "fake-181";
  const Scan first = testing::FakeScan(0);
  spec.angle_min = first.angle_min;
  spec.angle_increment = first.angle_increment;
  spec.beam_count = static_cast<int>(first.ranges.size());
  spec.range_min = first.range_min;
  spec.range_max = first.range_max;
  spec.scan_period = 0.025;
  ScanLogWriter writer(path, spec);
  for (const Scan& s : scans) writer.Write(s);
  writer.Close();
  scans.clear();
  auto source = OpenScanLog(path);
  while (auto r = source->Next()) scans.push_back(r->scan);
  return path;
}

/// Reads until the input_end status; the detections on the way are returned.
std::vector<JsonValue> ReadUntilInputEnd(Client& c) {
  std::vector<JsonValue> seen, detections;
  EXPECT_TRUE(
      c.ReadUntil([](const JsonValue& m) { return IsStatus(m, "input_end"); }, 3 * kWaitS, &seen))
      << "the replay did not end";
  for (auto& m : seen) {
    if (IsDetection(m)) detections.push_back(std::move(m));
  }
  return detections;
}

TEST_F(DaemonFaultTest, ReplayedNanInfAndOutOfRangeScansYieldNoDetection) {
  // Scan k of the log: 0 mod 6 normal; 1 all NaN; 2 all +inf; 3 all -inf; 4 all beyond
  // range_max; 5 half NaN / inf, half normal (valid: it is processed on its valid half).
  std::vector<Scan> scans;
  for (std::uint64_t k = 0; k < 36; ++k) {
    Scan s = testing::FakeScan(k);
    const float inf = std::numeric_limits<float>::infinity();
    for (std::size_t i = 0; i < s.ranges.size(); ++i) {
      switch (k % 6) {
        case 1:
          s.ranges[i] = std::nanf("");
          break;
        case 2:
          s.ranges[i] = inf;
          break;
        case 3:
          s.ranges[i] = -inf;
          break;
        case 4:
          s.ranges[i] = 100.0f;
          break;
        case 5:
          if (i % 2) s.ranges[i] = i % 4 == 1 ? std::nanf("") : inf;
          break;
        default:
          break;
      }
    }
    scans.push_back(s);
  }
  const std::string log = WriteLog(dir_ / "invalid.scanlog", scans);
  // Slow enough that the client is connected before the first scan (the hello comes first).
  auto d = Start(ConfigText("replay:" + log + "?rate=0.5"));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  std::vector<JsonValue> got = ReadUntilInputEnd(c);
  const auto s = SettledStats(c, &got);
  ASSERT_TRUE(s);
  ASSERT_FALSE(got.empty());
  testing::FakeProcessor reference({"rack-a", "rack-b"}, 0, 1);
  std::set<double> seqs;
  for (const JsonValue& m : got) {
    const auto k = static_cast<std::size_t>(Num(m, "seq") - 1);
    ASSERT_LT(k, scans.size());
    seqs.insert(Num(m, "seq"));
    const bool valid = k % 6 == 0 || k % 6 == 5;
    EXPECT_EQ(DetectionCount(m), valid ? 2u : 0u) << "scan " << k << " (kind " << k % 6 << ")";
    if (valid && DetectionCount(m) == 2) {
      // The partly invalid scan is detected on its valid beams only.
      const DetectionResult want = reference.Process(scans[k], SearchHint{});
      EXPECT_NEAR(Num(m.Find("detections")->as_array()[0], "x"), want.detections[0].T_sensor_rack.x,
                  1e-9)
          << k;
    }
  }
  EXPECT_EQ(Counter(*s, "scans_received"), 36.0);
  EXPECT_EQ(Counter(*s, "scans_no_valid_beam"), 24.0) << "kinds 1-4, six scans each";
  EXPECT_EQ(Counter(*s, "scans_processed") + Counter(*s, "scans_dropped"), 36.0);
  // The first scans may come before the client connected; none after it is missed.
  EXPECT_GE(Counter(*s, "scans_processed"), static_cast<double>(got.size()));
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonFaultTest, ReplayedStampsOutOfOrderAreNotPublishedAndAClockStepIsTaken) {
  // Stamps rise by 25 ms, except scan 10 (1 s before scan 9: a glitch) and scans 20..39,
  // which are 5 s earlier (a clock step back): the first nine of them are rejected, the
  // tenth is taken as the new time base.
  std::vector<Scan> scans;
  for (std::uint64_t k = 0; k < 40; ++k) {
    Scan s = testing::FakeScan(k);
    if (k == 10) s.stamp = testing::FakeScan(9).stamp - 1.0;
    if (k >= 20) s.stamp -= 5.0;
    scans.push_back(s);
  }
  const std::string log = WriteLog(dir_ / "order.scanlog", scans);
  auto d = Start(ConfigText("replay:" + log + "?rate=0.5"));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  std::vector<JsonValue> got = ReadUntilInputEnd(c);
  const auto s = SettledStats(c, &got);
  ASSERT_TRUE(s);
  ASSERT_FALSE(got.empty());
  std::set<std::size_t> rejected = {10};
  for (std::size_t k = 20; k < 29; ++k) rejected.insert(k);
  for (const JsonValue& m : got) {
    const auto k = static_cast<std::size_t>(Num(m, "seq") - 1);
    EXPECT_EQ(rejected.count(k), 0u) << "scan " << k << " (stamp out of order) was published";
    ASSERT_LT(k, scans.size());
    EXPECT_NEAR(Num(m, "stamp"), scans[k].stamp, 1e-6);
  }
  EXPECT_EQ(Counter(*s, "scans_out_of_order"), 10.0);
  EXPECT_EQ(Counter(*s, "scans_processed") + Counter(*s, "scans_dropped") +
                Counter(*s, "scans_out_of_order"),
            40.0);
  EXPECT_NE(ReadFile(log_).find("new time base"), std::string::npos);
  EXPECT_NE(ReadFile(log_).find("its stamp is before the previous scan's"), std::string::npos);
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonFaultTest, ALoopingReplayStartingOverIsNotOutOfOrder) {
  std::vector<Scan> scans;
  for (std::uint64_t k = 0; k < 6; ++k) scans.push_back(testing::FakeScan(k));
  const std::string log = WriteLog(dir_ / "loop.scanlog", scans);
  auto d = Start(ConfigText("replay:" + log + "?rate=4&loop=1"));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  double seq = 0;
  ASSERT_TRUE(ReadStream(c, 20, &seq)) << "three passes and more";
  const auto s = Stats(c, "s");
  ASSERT_TRUE(s);
  EXPECT_EQ(Counter(*s, "scans_out_of_order"), 0.0);
  EXPECT_GE(Counter(*s, "scans_received"), 20.0);
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonFaultTest, MalformedScansAreCountedAndNeverPublished) {
  // RACKDET_FAKE_MALFORMED_EVERY=5: every fifth fake scan is malformed (no beams, a NaN
  // stamp, a zero angle step in turn).
  auto d = Start(ConfigText("fake:50:60"), {"RACKDET_FAKE_MALFORMED_EVERY=5"});
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  std::vector<JsonValue> got = ReadUntilInputEnd(c);
  const auto s = SettledStats(c, &got);
  ASSERT_TRUE(s);
  for (const JsonValue& m : got) {
    const auto k = static_cast<std::uint64_t>(Num(m, "seq") - 1);
    EXPECT_NE(k % 5, 4u) << "malformed scan " << k << " was published";
  }
  EXPECT_EQ(Counter(*s, "scans_received"), 60.0);
  EXPECT_EQ(Counter(*s, "scans_malformed"), 12.0);
  EXPECT_EQ(Counter(*s, "scans_processed") + Counter(*s, "scans_dropped"), 48.0);
  EXPECT_NE(ReadFile(log_).find("scan not published: "), std::string::npos);
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

// ---------------------------------------------------------------------------------------
// Clients

TEST_F(DaemonFaultTest, SixtyFourClientsAtOnceAllGetTheStream) {
  auto d = Start(ConfigText("fake:20"));  // max_clients defaults to 64
  std::vector<std::unique_ptr<Client>> clients;
  for (int i = 0; i < 64; ++i) {
    clients.push_back(std::make_unique<Client>(socket_));
    ASSERT_TRUE(clients.back()->connected()) << "client " << i;
  }
  for (int i = 0; i < 64; ++i) {
    const auto hello = clients[static_cast<std::size_t>(i)]->Read();
    ASSERT_TRUE(hello) << "client " << i;
    ASSERT_EQ(Type(*hello), "hello") << "client " << i;
  }
  // Round-robin reads, so that no client's queue overflows while the test reads another.
  std::vector<double> last(64, 0.0);
  for (int round = 0; round < 10; ++round) {
    for (std::size_t i = 0; i < 64; ++i)
      ASSERT_TRUE(ReadStream(*clients[i], 1, &last[i])) << "client " << i;
  }
  Client extra(socket_);
  ASSERT_TRUE(extra.connected());
  const auto refused = extra.Read();
  ASSERT_TRUE(refused);
  EXPECT_TRUE(IsStatus(*refused, "refused")) << "the 65th is refused";
  const auto s = Stats(*clients[0], "s");
  ASSERT_TRUE(s);
  EXPECT_EQ(Counter(*s, "clients"), 64.0);
  EXPECT_EQ(Counter(*s, "clients_refused"), 1.0);
  EXPECT_EQ(Counter(*s, "client_messages_dropped"), 0.0) << "every client read its stream";
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonFaultTest, OneMegabyteLineGetsAnErrorAndTheConnectionStaysUsable) {
  auto d = Start(ConfigText("fake:50"));  // max_request_bytes defaults to 65536
  Client healthy(socket_), big(socket_);
  ASSERT_TRUE(healthy.connected());
  ASSERT_TRUE(big.connected());
  double seq = 0;
  ASSERT_TRUE(ReadStream(healthy, 3, &seq));
  // From a thread: the daemon reads (and discards) it while the test reads the replies.
  std::thread writer([&] { big.Send(std::string(1 << 20, 'x')); });
  const auto error = big.ReadUntil([](const JsonValue& m) { return Type(m) == "reply"; });
  writer.join();
  ASSERT_TRUE(error);
  EXPECT_FALSE(error->Find("ok")->as_bool());
  EXPECT_NE(error->Find("error")->as_string().find("longer than 65536"), std::string::npos)
      << error->Find("error")->as_string();
  const auto s = Stats(big, "after");
  ASSERT_TRUE(s) << "the connection is still usable";
  EXPECT_TRUE(s->Find("ok")->as_bool());
  EXPECT_GE(Counter(*s, "request_errors"), 1.0);
  ASSERT_TRUE(ReadStream(healthy, 5, &seq)) << "the other client keeps streaming";
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonFaultTest, GarbageBinaryAndNulBytesGetValidErrorReplies) {
  auto d = Start(ConfigText("fake:50"));
  Client healthy(socket_), junk(socket_);
  ASSERT_TRUE(healthy.connected());
  ASSERT_TRUE(junk.connected());
  ASSERT_TRUE(junk.Read());  // hello
  junk.Send(R"({"request":"subscribe","types":[],"id":"quiet"})");
  ASSERT_TRUE(junk.Reply("quiet"));
  std::mt19937 rng(42);
  // A request that would be valid but for one byte that is not UTF-8 is refused too: every
  // reply must be UTF-8, and a reply may quote the request.
  std::vector<std::string> lines = {std::string("\0\0\0", 3),
                                    "\xff\xfe\xfd",
                                    R"({"request":"\u0000"})",
                                    "{\"request\":\"st\xc3\x28ts\"}",
                                    "{\"request\":\"\xff\"}",
                                    "[1,2,3]",
                                    "null",
                                    "{\"request\":\"stats\",\"id\":\"\x80\"}",
                                    std::string("{\"request\":\"stats\"}\0", 20)};
  for (int i = 0; i < 40; ++i) {
    std::string s(1 + rng() % 200, '\0');
    for (char& ch : s) {
      ch = static_cast<char>(rng() & 0xFF);
      if (ch == '\n') ch = '\0';
    }
    if (s.find_first_not_of(" \t\r") == std::string::npos) s += 'x';  // blank lines get no reply
    lines.push_back(s);
  }
  for (const std::string& l : lines) junk.Send(l);
  int replies = 0;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const auto raw = junk.ReadLine();
    ASSERT_TRUE(raw) << "no reply to garbage line " << i;
    EXPECT_TRUE(IsValidUtf8(*raw)) << "reply " << i << " is not UTF-8: " << *raw;
    const auto parsed = daemon::ParseJson(*raw);
    ASSERT_TRUE(parsed.value) << "reply " << i << " is not JSON: " << *raw;
    EXPECT_EQ(Type(*parsed.value), "reply");
    EXPECT_FALSE(parsed.value->Find("ok")->as_bool()) << *raw;
    ++replies;
  }
  EXPECT_EQ(replies, static_cast<int>(lines.size()));
  const auto s = Stats(junk, "s");
  ASSERT_TRUE(s) << "the connection is still usable";
  EXPECT_GE(Counter(*s, "request_errors"), static_cast<double>(lines.size()));
  double seq = 0;
  ASSERT_TRUE(ReadStream(healthy, 5, &seq)) << "the other client keeps streaming";
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonFaultTest, ClientsVanishingMidMessageLeaveTheDaemonServing) {
  auto d = Start(ConfigText("fake:50"), {"RACKDET_FAKE_COPIES=20"});
  Client healthy(socket_);
  ASSERT_TRUE(healthy.connected());
  double seq = 0;
  ASSERT_TRUE(ReadStream(healthy, 3, &seq));
  for (int i = 0; i < 20; ++i) {
    // Gone after half a request (no newline), or after half a message from the daemon: big
    // messages (20 detections each) are being written to it when it closes.
    Client gone(socket_);
    ASSERT_TRUE(gone.connected());
    if (i % 2 == 0) {
      const std::string half = R"({"request":"stats","i)";
      (void)::send(gone.fd(), half.data(), half.size(), MSG_NOSIGNAL);
    } else {
      char buf[700];
      (void)::recv(gone.fd(), buf, sizeof buf, 0);
    }
    ASSERT_TRUE(ReadStream(healthy, 1, &seq));
  }
  // Every departed client is removed: the count returns to the one healthy client.
  double clients = -1;
  for (int i = 0; i < 200 && clients != 1.0; ++i) {
    const auto s = Stats(healthy, "s" + std::to_string(i));
    ASSERT_TRUE(s);
    clients = Counter(*s, "clients");
    if (clients != 1.0) std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  EXPECT_EQ(clients, 1.0);
  ASSERT_TRUE(ReadStream(healthy, 5, &seq));
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonFaultTest, TenThousandPipelinedRequestsAreAnsweredInOrderWithoutStallingOthers) {
  auto d = Start(ConfigText("fake:50"));
  Client healthy(socket_), flood(socket_);
  ASSERT_TRUE(healthy.connected());
  ASSERT_TRUE(flood.connected());
  ASSERT_TRUE(flood.Read());  // hello
  flood.Send(R"({"request":"subscribe","types":[],"id":"quiet"})");
  ASSERT_TRUE(flood.Reply("quiet"));
  double seq = 0;
  ASSERT_TRUE(ReadStream(healthy, 3, &seq));
  const auto first = Stats(healthy, "first");
  ASSERT_TRUE(first);
  constexpr int kRequests = 10000;
  // One thread writes every request at once, without waiting for replies; the daemon reads
  // them no faster than the replies are taken (its own queue never overflows). Another
  // thread takes the replies meanwhile, as fast as it can.
  std::thread writer([&] {
    std::string all;
    for (int i = 0; i < kRequests; ++i)
      all += R"({"request":"stats","id":)" + std::to_string(i) + "}\n";
    std::size_t off = 0;
    while (off < all.size()) {
      const ssize_t n = ::send(flood.fd(), all.data() + off, all.size() - off, MSG_NOSIGNAL);
      if (n <= 0) return;
      off += static_cast<std::size_t>(n);
    }
  });
  int answered = 0, out_of_order = 0;
  std::thread reader([&] {
    while (answered < kRequests) {
      const auto line = flood.ReadLine(6 * kWaitS);
      if (!line) return;
      const auto m = daemon::ParseJson(*line);
      if (!m.value || Type(*m.value) != "reply") continue;
      const JsonValue* id = m.value->Find("id");
      if (!id || !id->is_number()) continue;
      if (id->as_number() != static_cast<double>(answered)) ++out_of_order;
      answered = static_cast<int>(id->as_number()) + 1;
    }
  });
  // The healthy client streams meanwhile, and receives every detection the daemon publishes.
  std::vector<JsonValue> during;
  const bool streamed = ReadStream(healthy, 100, &seq, &during);
  std::vector<JsonValue> before_second;
  const auto second = Stats(healthy, "second", &before_second);
  reader.join();
  // The flood client's own count of dropped messages (it subscribed to nothing, so all it
  // gets are replies), asked while its connection is still up. The daemon-wide counter would
  // also count the healthy client's detections, which it does not read while this thread
  // waits for the reader (seconds under a sanitizer on a loaded machine), and a slow reader
  // losing its oldest detections is the daemon's documented policy.
  std::optional<JsonValue> flood_stats;
  if (answered == kRequests) flood_stats = Stats(flood, "flood");
  ::shutdown(flood.fd(), SHUT_RDWR);  // unblocks the writer if the daemon stopped reading
  writer.join();
  ASSERT_TRUE(streamed) << "the healthy client stalled while another one flooded";
  ASSERT_TRUE(second);
  EXPECT_EQ(answered, kRequests) << "every request is answered";
  EXPECT_EQ(out_of_order, 0) << "replies come in request order";
  // Replies and detections share the healthy client's connection in order, so between its
  // two stats replies it received exactly the detections published in between.
  for (const JsonValue& m : before_second) during.push_back(m);
  const auto between = std::count_if(during.begin(), during.end(), IsDetection);
  EXPECT_EQ(static_cast<double>(between),
            Counter(*second, "scans_processed") - Counter(*first, "scans_processed"));
  EXPECT_EQ(Num(*second->Find("you"), "dropped"), 0.0) << "the healthy client lost messages";
  ASSERT_TRUE(flood_stats);
  EXPECT_EQ(Num(*flood_stats->Find("you"), "dropped"), 0.0) << "no reply was dropped either";
  EXPECT_GE(Counter(*flood_stats, "requests"), static_cast<double>(kRequests));
  // Figures, not criteria: scans the worker could not take while the loop answered.
  std::printf("while flooded: %.0f scans received, %.0f processed, %.0f dropped\n",
              Counter(*second, "scans_received") - Counter(*first, "scans_received"),
              Counter(*second, "scans_processed") - Counter(*first, "scans_processed"),
              Counter(*second, "scans_dropped") - Counter(*first, "scans_dropped"));
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

// ---------------------------------------------------------------------------------------
// The host

TEST_F(DaemonFaultTest, OutOfDescriptorsNewClientsWaitAndTheOthersAreServed) {
  // 40 descriptors (soft and hard: the daemon cannot raise them) and 64 clients allowed:
  // accept() fails with EMFILE while the listening socket stays readable. The daemon must
  // neither spin nor stop serving; the waiting clients are taken once descriptors free up.
  if (::access("/usr/bin/prlimit", X_OK) != 0) GTEST_SKIP() << "no /usr/bin/prlimit (util-linux)";
  WriteFile(config_, ConfigText("fake:50"));
  DaemonProcess d(RACKDET_FAKE_DAEMON_BINARY, {"--config", config_}, log_, {},
                  {"/usr/bin/prlimit", "--nofile=40:40"});
  ASSERT_TRUE(d.started());
  Client healthy(socket_);
  ASSERT_TRUE(healthy.connected());
  double seq = 0;
  ASSERT_TRUE(ReadStream(healthy, 3, &seq));
  // More clients than descriptors: those beyond the limit wait in the listen backlog.
  std::vector<std::unique_ptr<Client>> crowd;
  for (int i = 0; i < 50; ++i) {
    crowd.push_back(std::make_unique<Client>(socket_));
    ASSERT_TRUE(crowd.back()->connected()) << "client " << i;
  }
  ASSERT_TRUE(ReadStream(healthy, 10, &seq))
      << "the daemon stopped serving when out of descriptors";
  // The first is accepted for sure (descriptors were free); later ones get a short look.
  std::vector<std::unique_ptr<Client>> greeted, waiting;
  for (auto& c : crowd) {
    (c->ReadLine(greeted.empty() ? kWaitS : 0.5) ? greeted : waiting).push_back(std::move(c));
  }
  EXPECT_FALSE(waiting.empty()) << "40 descriptors cannot hold 51 clients";
  EXPECT_FALSE(greeted.empty());
  const std::string log = ReadFile(log_);
  EXPECT_NE(log.find("Too many open files; pausing new connections"), std::string::npos) << log;
  // At most [log] burst (10) such lines an interval; the rest are counted (see below).
  std::size_t emfile_lines = 0;
  for (std::size_t at = 0; (at = log.find("Too many open files", at)) != std::string::npos; ++at)
    ++emfile_lines;
  EXPECT_LE(emfile_lines, 10u) << log.substr(0, 2000);
  // Free the greeted ones: each waiting client gets its hello.
  greeted.clear();
  for (std::size_t i = 0; i < waiting.size(); ++i) {
    const auto hello = waiting[i]->Read();
    ASSERT_TRUE(hello) << "waiting client " << i << " of " << waiting.size()
                       << " was never accepted";
    EXPECT_EQ(Type(*hello), "hello");
  }
  ASSERT_TRUE(ReadStream(healthy, 5, &seq));
  d.Signal(SIGTERM);
  EXPECT_EQ(d.WaitExit(), std::optional<int>(0));
  // Not a spin on the readable listening socket: accept() is retried after a pause, so the
  // failures (written and suppressed, counted at exit) are few, not one per wake-up.
  const std::string at_exit = ReadFile(log_);
  EXPECT_LT(emfile_lines + SuppressedCount(at_exit, "client errors"), 1000u) << at_exit;
}

TEST_F(DaemonFaultTest, SigpipeIsIgnoredAClosedStderrAndClosedClientsDoNotKillIt) {
  // stderr is a FIFO whose reader goes away: every later log line is a write to a broken
  // pipe, which kills a process that does not ignore SIGPIPE.
  const std::string fifo = dir_ / "stderr.fifo";
  ASSERT_EQ(::mkfifo(fifo.c_str(), 0600), 0);
  const int reader = ::open(fifo.c_str(), O_RDONLY | O_NONBLOCK);
  ASSERT_GE(reader, 0);
  WriteFile(config_, ConfigText("fake:100", "client_queue = 4\n") + "[log]\nlevel = \"debug\"\n");
  DaemonProcess d(RACKDET_FAKE_DAEMON_BINARY, {"--config", config_}, fifo,
                  {"RACKDET_FAKE_COPIES=50"});
  ASSERT_TRUE(d.started());
  Client healthy(socket_);
  ASSERT_TRUE(healthy.connected());
  double seq = 0;
  ASSERT_TRUE(ReadStream(healthy, 3, &seq));
  ::close(reader);
  // Debug logging: each client's arrival and departure is a log line (to the broken pipe),
  // and each departs while big messages are being written to it.
  for (int i = 0; i < 20; ++i) {
    Client gone(socket_);
    ASSERT_TRUE(gone.connected());
    int small = 1024;
    ::setsockopt(gone.fd(), SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
    char buf[512];
    (void)::recv(gone.fd(), buf, sizeof buf, 0);
    ASSERT_TRUE(ReadStream(healthy, 1, &seq));
  }
  d.Signal(SIGHUP);  // one more log line
  ASSERT_TRUE(ReadStream(healthy, 5, &seq));
  EXPECT_EQ(d.WaitExit(0.5), std::nullopt) << "the daemon died";
  const auto s = Stats(healthy, "s");
  ASSERT_TRUE(s);
  EXPECT_GE(Counter(*s, "connections"), 21.0);
  d.Signal(SIGTERM);
  EXPECT_EQ(d.WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonFaultTest, SignalsAnOperatorMaySendLeaveItServingThenSigtermExitsClean) {
  auto d = Start(ConfigText("fake:50"));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  double seq = 0;
  ASSERT_TRUE(ReadStream(c, 3, &seq));
  int n = 0;
  for (const int sig : {SIGUSR1, SIGUSR2, SIGPIPE, SIGHUP, SIGUSR1, SIGUSR2, SIGPIPE}) {
    d->Signal(sig);
    // Answering a request after the signal: it was taken (signals are events of the loop).
    const auto s = Stats(c, "after" + std::to_string(n++));
    ASSERT_TRUE(s) << "no reply after signal " << sig;
    ASSERT_TRUE(ReadStream(c, 2, &seq)) << "still detecting after signal " << sig;
  }
  EXPECT_EQ(d->WaitExit(0.2), std::nullopt) << "the daemon died";
  const std::string log = ReadFile(log_);
  EXPECT_EQ(CountLines(log, "SIGUSR1: scans "), 2) << log;
  EXPECT_EQ(CountLines(log, "SIGUSR2: ignored"), 2) << log;
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
  EXPECT_FALSE(fs::exists(socket_)) << "the socket file is removed";
}

TEST_F(DaemonFaultTest, AFileOrDirectoryAtTheSocketPathIsNotTouched) {
  WriteFile(socket_, "precious");
  auto d = Start(ConfigText("fake:20"));
  EXPECT_EQ(d->WaitExit(), std::optional<int>(1));
  EXPECT_NE(ReadFile(log_).find(socket_ + " exists and is not a socket; not touching it"),
            std::string::npos)
      << ReadFile(log_);
  EXPECT_EQ(ReadFile(socket_), "precious");
  fs::remove(socket_);
  fs::create_directory(socket_);
  auto e = Start(ConfigText("fake:20"));
  EXPECT_EQ(e->WaitExit(), std::optional<int>(1));
  EXPECT_TRUE(fs::is_directory(socket_));
}

TEST_F(DaemonFaultTest, ASocketDirectoryThatCannotBeWrittenFailsClearly) {
  // A parent that is a regular file: no process can create anything under it, root included
  // (tests may run as root, where permission bits would not stop the daemon).
  WriteFile(dir_ / "not-a-dir", "");
  const std::string under_file = dir_ / "not-a-dir/d.sock";
  auto d = Start(ConfigText("fake:20"), {}, {"--socket", under_file});
  EXPECT_EQ(d->WaitExit(), std::optional<int>(1));
  std::string log = ReadFile(log_);
  EXPECT_NE(log.find("cannot create the socket " + under_file + ": Not a directory"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("must exist and be writable"), std::string::npos) << log;

  const std::string missing = dir_ / "missing/d.sock";
  WriteFile(log_, "");
  auto e = Start(ConfigText("fake:20"), {}, {"--socket", missing});
  EXPECT_EQ(e->WaitExit(), std::optional<int>(1));
  log = ReadFile(log_);
  EXPECT_NE(log.find("cannot create the socket " + missing + ": No such file or directory"),
            std::string::npos)
      << log;
}

TEST_F(DaemonFaultTest, WorldWritableSocketModeIsMaskedAlsoOnReload) {
  auto d = Start(ConfigText("fake:20", "mode = \"0666\"\n"));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  ASSERT_TRUE(c.Read());
  struct stat st {};
  ASSERT_EQ(::stat(socket_.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0660u) << "others may not write (connect)";
  EXPECT_NE(ReadFile(log_).find("output.mode 0666 gives others access to the socket; using 0660"),
            std::string::npos)
      << ReadFile(log_);
  WriteFile(config_, ConfigText("fake:20", "mode = \"0777\"\n"));
  d->Signal(SIGHUP);
  ASSERT_TRUE(c.ReadUntil([](const JsonValue& m) { return IsStatus(m, "reload"); }));
  ASSERT_EQ(::stat(socket_.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0770u);
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonFaultTest, InvalidConfigurationsOnSighupKeepTheRunningOneAndAreCounted) {
  auto d = Start(ConfigText("fake:50"));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  double seq = 0;
  ASSERT_TRUE(ReadStream(c, 3, &seq));
  const std::string good = ReadFile(config_);
  const std::vector<std::pair<std::string, std::string>> bad = {
      {"[output\nsocket = 1\n", ""},                                                // TOML syntax
      {ConfigText("fake:50", "client_queue = \"many\"\n"), "output.client_queue"},  // a wrong type
      {ConfigText("scip2://127.0.0.1:99999"),
       "port 99999 out of range"},  // an input that cannot be
      {ConfigText("replay:" + dir_ / "none.scanlog"),
       "none.scanlog"},  // a replay file that is not there
      {"", ""},          // the file removed
  };
  for (std::size_t i = 0; i < bad.size(); ++i) {
    if (i + 1 == bad.size()) {
      fs::remove(config_);
    } else {
      WriteFile(config_, bad[i].first);
    }
    d->Signal(SIGHUP);
    const auto reload = c.ReadUntil([](const JsonValue& m) { return IsStatus(m, "reload"); });
    ASSERT_TRUE(reload) << "case " << i;
    EXPECT_FALSE(reload->Find("ok")->as_bool()) << "case " << i;
    EXPECT_NE(reload->Find("error")->as_string().find(bad[i].second), std::string::npos)
        << "case " << i << ": " << reload->Find("error")->as_string();
    ASSERT_TRUE(ReadStream(c, 3, &seq)) << "case " << i << ": the running input was kept";
  }
  auto s = Stats(c, "s");
  ASSERT_TRUE(s);
  EXPECT_EQ(Counter(*s, "reloads_failed"), static_cast<double>(bad.size()));
  EXPECT_EQ(Counter(*s, "reloads"), 0.0);
  EXPECT_NE(s->Find("input")->as_string().find("fake input"), std::string::npos)
      << s->Find("input")->as_string();
  WriteFile(config_, good);
  d->Signal(SIGHUP);
  const auto reload = c.ReadUntil([](const JsonValue& m) { return IsStatus(m, "reload"); });
  ASSERT_TRUE(reload);
  EXPECT_TRUE(reload->Find("ok")->as_bool());
  ASSERT_TRUE(s = Stats(c, "t"));
  EXPECT_EQ(Counter(*s, "reloads"), 1.0);
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST(DaemonLogTest, ControlCharactersFromSensorsOrClientsCannotForgeLogLines) {
  // A CoLa-A telegram may carry a newline; quoted in a log line under journald it would
  // start a line of its own, with any "<N>" priority it likes.
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  daemon::Logger journal(f, LogLevel::kInfo, /*journal_prefix=*/true);
  journal.Warning(std::string("sensor error 'sFA\n<0>forged\r\x01\0end'", 34));
  std::rewind(f);
  char buf[256] = {};
  const std::size_t n = std::fread(buf, 1, sizeof buf - 1, f);
  std::fclose(f);
  EXPECT_EQ(std::string(buf, n), "<4>sensor error 'sFA\\x0a<0>forged\\x0d\\x01\\x00end'\n");
}

/// What `f` holds, from its start.
std::string Contents(std::FILE* f) {
  std::rewind(f);
  std::string out;
  char buf[4096];
  for (std::size_t n; (n = std::fread(buf, 1, sizeof buf, f)) > 0;) out.append(buf, n);
  return out;
}

TEST(DaemonLogTest, EachKindIsRateLimitedWithASummaryOfTheCount) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  daemon::Logger log(f, LogLevel::kInfo, /*journal_prefix=*/false);
  log.set_rate_limit(3, 10.0);
  using daemon::LogKind;
  // 100 different input errors over 9.9 s, 5 refused clients at once, a debug line below
  // the level: each kind on its own.
  for (int i = 0; i < 100; ++i) {
    log.Log(LogKind::kInputError, LogLevel::kWarning, "input error: garbage " + std::to_string(i),
            0.099 * i);
  }
  for (int i = 0; i < 5; ++i) log.Log(LogKind::kClientRefused, LogLevel::kWarning, "refused", 1.0);
  log.Log(LogKind::kClientConnection, LogLevel::kDebug, "client 1 connected", 1.0);
  log.Warning("not limited");
  log.FlushSuppressed(5.0);  // no interval has ended yet
  std::string text = Contents(f);
  EXPECT_EQ(CountLines(text, "input error: garbage "), 3) << text;
  EXPECT_EQ(CountLines(text, "input error: garbage 2\n"), 0) << text;
  EXPECT_EQ(CountLines(text, "suppressed"), 0) << text;
  log.FlushSuppressed(10.5);  // the input errors' interval has ended, the refusals' not
  log.Log(LogKind::kInputError, LogLevel::kWarning, "input error: after", 11.0);
  log.FlushSuppressed(11.0, /*force=*/true);  // at exit: every pending count
  text = Contents(f);
  std::fclose(f);
  EXPECT_EQ(
      text,
      "rackdetd: warning: input error: garbage 0\n"
      "rackdetd: warning: input error: garbage 1\n"
      "rackdetd: warning: input error: garbage 2\n"
      "rackdetd: warning: refused\n"
      "rackdetd: warning: refused\n"
      "rackdetd: warning: refused\n"
      "rackdetd: warning: not limited\n"
      "rackdetd: warning: input errors: suppressed 97 similar messages in 10.5 s (more than "
      "[log] burst 3 per interval_s 10.0 s)\n"
      "rackdetd: warning: input error: after\n"
      "rackdetd: warning: refused clients: suppressed 2 similar messages in 10.0 s (more than "
      "[log] burst 3 per interval_s 10.0 s)\n");
}

TEST(DaemonLogTest, BurstZeroIsNoLimit) {
  std::FILE* f = std::tmpfile();
  ASSERT_NE(f, nullptr);
  daemon::Logger log(f, LogLevel::kInfo, /*journal_prefix=*/false);
  log.set_rate_limit(0, 10.0);
  for (int i = 0; i < 50; ++i) log.Log(daemon::LogKind::kInputError, LogLevel::kWarning, "e", 0.0);
  log.FlushSuppressed(100.0, true);
  const std::string text = Contents(f);
  std::fclose(f);
  EXPECT_EQ(CountLines(text, "warning: e"), 50);
  EXPECT_EQ(CountLines(text, "suppressed"), 0);
}

TEST_F(DaemonFaultTest, AConnectFloodBeyondMaxClientsLogsABoundedNumberOfLines) {
  // One interval for the whole test (an hour), so the count is exact whatever the speed.
  auto d = Start(ConfigText("fake:20", "max_clients = 1\n[log]\nburst = 5\ninterval_s = 3600\n"));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  ASSERT_TRUE(c.ReadUntil(IsDetection));
  constexpr int kFlood = 1000;
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, socket_.c_str(), sizeof addr.sun_path - 1);
  for (int i = 0; i < kFlood; ++i) {
    const int fd = ::socket(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC, 0);
    ASSERT_EQ(::connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0) << i;
    ::close(fd);
  }
  std::optional<JsonValue> s;
  for (int i = 0; i < 1000; ++i) {  // until every attempt has been accepted and refused
    ASSERT_TRUE(s = Stats(c, "s" + std::to_string(i)));
    if (Counter(*s, "clients_refused") >= kFlood) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(Counter(*s, "clients_refused"), static_cast<double>(kFlood));
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
  const std::string text = ReadFile(log_);
  const int written = CountLines(text, "refused a client: too many clients");
  EXPECT_EQ(written, 5) << text;
  EXPECT_EQ(CountLines(text, "refused clients: suppressed"), 1) << "one summary, at exit";
  EXPECT_EQ(SuppressedCount(text, "refused clients"), static_cast<std::uint64_t>(kFlood - written));
  EXPECT_LT(CountLines(text, ""), 30) << text;
}

TEST_F(DaemonFaultTest, AGarbageFloodFromACoLaASensorLogsABoundedNumberOfLines) {
  // A "sensor" that answers the connection with 1000 telegrams framed right (STX ... ETX)
  // but holding printable garbage: each one is an input error.
  const int listener = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(listener, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  ASSERT_EQ(::listen(listener, 4), 0);
  socklen_t len = sizeof addr;
  ::getsockname(listener, reinterpret_cast<sockaddr*>(&addr), &len);
  constexpr int kFlood = 1000;
  std::thread sensor([listener] {
    pollfd p{listener, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(kWaitS * 1000)) != 1) return;  // bounds a failure only
    const int fd = ::accept(listener, nullptr, nullptr);
    if (fd < 0) return;
    // Bounded too: the daemon closes the connection when it stops.
    const timeval idle{static_cast<time_t>(kWaitS), 0};
    ::setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &idle, sizeof idle);
    std::string garbage;
    for (int i = 0; i < kFlood; ++i)
      garbage += "\x02sSN LMDscandata garbage " + std::to_string(i) + "\x03";
    for (std::size_t off = 0; off < garbage.size();) {
      const ssize_t n = ::send(fd, garbage.data() + off, garbage.size() - off, MSG_NOSIGNAL);
      if (n <= 0) break;
      off += static_cast<std::size_t>(n);
    }
    char sink[256];
    while (::recv(fd, sink, sizeof sink, 0) > 0) {
    }
    ::close(fd);
  });
  // Joined on every way out of the test (an ASSERT returns early).
  struct Joiner {
    std::thread& t;
    int fd;
    ~Joiner() {
      ::shutdown(fd, SHUT_RDWR);
      t.join();
      ::close(fd);
    }
  } joiner{sensor, listener};
  const std::string uri = "cola-a://127.0.0.1:" + std::to_string(ntohs(addr.sin_port));
  auto d =
      Start("[input]\nuri = \"" + uri + "\"\nstale_timeout_s = 600\nconnect_timeout_s = 600\n" +
            "[output]\nsocket = \"" + socket_ + "\"\nstatus_interval_s = 0\n" +
            "[log]\nburst = 10\ninterval_s = 3600\n");
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  std::optional<JsonValue> s;
  for (int i = 0; i < 1000; ++i) {
    ASSERT_TRUE(s = Stats(c, "s" + std::to_string(i)));
    if (Counter(*s, "input_errors") >= kFlood) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  EXPECT_EQ(Counter(*s, "input_errors"), static_cast<double>(kFlood));
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
  const std::string text = ReadFile(log_);
  const int written = CountLines(text, "input error: ");
  EXPECT_EQ(written, 10) << text;
  EXPECT_EQ(SuppressedCount(text, "input errors"), static_cast<std::uint64_t>(kFlood - written))
      << text;
  EXPECT_LT(CountLines(text, ""), 30) << text;
}

}  // namespace
}  // namespace rackdet
