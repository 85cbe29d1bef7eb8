// The daemon's inputs end to end on loopback: the SCIP 2.0 and CoLa-A emulators serve
// scans, the real SensorInput receives them through a small poll loop like the daemon's;
// faults (a drop in the middle of a frame, a stall, garbage, bad checksums, a new beam
// count) must be survived. Replay pacing is checked with explicit clock values.
#include "rackdet/sensors/sensor_input.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cmath>
#include <ctime>
#include <filesystem>
#include <functional>

#include "rackdet/formats/scan_log.h"
#include "rackdet/sim/sensor_emulators.h"

namespace rackdet {
namespace {

double Clock(clockid_t id) {
  timespec ts{};
  clock_gettime(id, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
double Mono() { return Clock(CLOCK_MONOTONIC); }

struct Recorder {
  std::vector<Scan> scans;
  std::vector<std::pair<bool, std::string>> connections;
  std::vector<std::string> errors;
  int ends = 0;
  int restarts = 0;
  std::vector<double> stale;  ///< [s] silences reported by on_stale

  SensorEvents Events() {
    SensorEvents e;
    e.on_scan = [this](Scan&& s) { scans.push_back(std::move(s)); };
    e.on_connection = [this](bool up, const std::string& why) {
      connections.emplace_back(up, why);
    };
    e.on_input_error = [this](const std::string& what) { errors.push_back(what); };
    e.on_end = [this] { ++ends; };
    e.on_restart = [this] { ++restarts; };
    e.on_stale = [this](double silent_s) { stale.push_back(silent_s); };
    return e;
  }
  int losses() const {
    int n = 0;
    for (const auto& c : connections) n += c.first ? 0 : 1;
    return n;
  }
  std::string Log() const {
    std::string s;
    for (const auto& c : connections)
      s += std::string(c.first ? "  up: " : "  down: ") + c.second + "\n";
    for (const auto& e : errors) s += "  error: " + e + "\n";
    return s;
  }
};

// Polls the input the way the daemon's loop does (its fd, want_write, a tick at least
// every 10 ms) until done() or the time limit. False on timeout.
bool Drive(SensorInput& input, const std::function<bool()>& done, double limit_s = 4.0) {
  const double end = Mono() + limit_s;
  while (!done()) {
    if (Mono() > end) return false;
    const int fd = input.fd();
    if (fd >= 0) {
      pollfd p{fd, static_cast<short>(POLLIN | (input.want_write() ? POLLOUT : 0)), 0};
      poll(&p, 1, 10);
      if (p.revents & POLLOUT) input.OnWritable(Mono());
      if (input.fd() == fd && (p.revents & (POLLIN | POLLHUP | POLLERR))) input.OnReadable(Mono());
    } else {
      usleep(10000);
    }
    input.OnTick(Mono());
  }
  return true;
}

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

// Synthetic scans 0, 1, 2, ... with intensities (CoLa-A carries them).
ScanFeed SyntheticFeed(const SensorSpec& spec) {
  return [spec, i = std::uint64_t{0}]() mutable -> std::optional<Scan> {
    Scan s = SyntheticScan(spec, i);
    s.intensities.resize(s.ranges.size());
    for (std::size_t b = 0; b < s.ranges.size(); ++b)
      s.intensities[b] = static_cast<float>((b + i) % 200);
    ++i;
    return s;
  };
}

std::string Uri(SensorProtocol protocol, int port) {
  return std::string(protocol == SensorProtocol::kScip2 ? "scip2" : "cola-a") +
         "://127.0.0.1:" + std::to_string(port);
}

SensorInputOptions FastOptions() {
  SensorInputOptions o;
  o.reconnect_min_s = 0.05;
  o.reconnect_max_s = 0.2;
  o.stale_timeout_s = 1.5;  // generous: a busy machine (or qemu) must not look like a stall
  o.connect_timeout_s = 1.0;
  return o;
}

// Scan k of the stream must be synthetic scan k, to the protocol's millimetre.
void ExpectSyntheticScan(const Scan& got, const SensorSpec& spec, std::uint64_t k,
                         bool intensities) {
  const Scan want = SyntheticScan(spec, k);
  ASSERT_EQ(got.ranges.size(), want.ranges.size());
  EXPECT_NEAR(got.angle_min, spec.angle_min, 1e-9);
  EXPECT_NEAR(got.angle_increment, spec.angle_increment, 1e-9);
  int mismatches = 0;
  for (std::size_t i = 0; i < want.ranges.size(); ++i) {
    const bool valid = want.IsValid(i);
    if (valid != got.IsValid(i) || (valid && std::abs(got.ranges[i] - want.ranges[i]) > 0.0005f)) {
      if (++mismatches < 5) {
        ADD_FAILURE() << "scan " << k << " beam " << i << ": expected " << want.ranges[i] << " got "
                      << got.ranges[i];
      }
    }
    if (intensities && i < got.intensities.size()) {
      EXPECT_FLOAT_EQ(got.intensities[i], static_cast<float>((i + k) % 200)) << "beam " << i;
    }
  }
  EXPECT_EQ(mismatches, 0) << "scan " << k;
}

// ---- URIs

TEST(SensorInputTest, ParsesTheThreeKindsOfUri) {
  EXPECT_EQ(MakeSensorInput("scip2://127.0.0.1:10940", {}, {})->Describe(),
            "scip2://127.0.0.1:10940");
  EXPECT_EQ(MakeSensorInput("scip2://127.0.0.1", {}, {})->Describe(), "scip2://127.0.0.1:10940");
  EXPECT_EQ(MakeSensorInput("cola-a://127.0.0.1", {}, {})->Describe(), "cola-a://127.0.0.1:2112");
  EXPECT_EQ(MakeSensorInput("cola-a://[::1]:2111", {}, {})->Describe(), "cola-a://[::1]:2111");
  for (const char* bad :
       {"foo://127.0.0.1:1", "scip2://", "scip2://127.0.0.1:99999", "scip2://127.0.0.1:12ab",
        "cola-a://[::1", "replay:", "replay:/x.log?rate=0", "replay:/x.log?speed=2",
        "replay:/x.log?loop=maybe"}) {
    EXPECT_THROW(MakeSensorInput(bad, {}, {}), std::invalid_argument) << bad;
  }
  EXPECT_ANY_THROW(MakeSensorInput("replay:/nonexistent/scans.log", {}, {}));
  EXPECT_EQ(MakeSensorInput("scip2://localhost:1", {}, {})->Describe(), "scip2://localhost:1");
  SensorInputOptions backwards;
  backwards.reconnect_max_s = 0.1;
  backwards.reconnect_min_s = 1.0;
  EXPECT_THROW(MakeSensorInput("scip2://127.0.0.1", backwards, {}), std::invalid_argument);
}

TEST(SensorInputTest, HostAndPortAreCheckedBeforeAnyLookup) {
  // Each is refused with the reason, without asking a name server.
  const std::pair<const char*, const char*> cases[] = {
      {"scip2://127.0.0.1:", "no port after ':'"},
      {"cola-a://[::1]:", "no port after ':'"},
      {"scip2://host:99999", "out of range (1-65535)"},
      {"scip2://host:0", "out of range"},
      {"scip2://host:-1", "not a number"},
      {"scip2://host:+80", "not a number"},
      {"cola-a://not a host:2112", "'not a host' is not a host name"},
      {"cola-a://-sick.local:2112", "not a host name"},
      {"cola-a://sick..local:2112", "not a host name"},
      {"cola-a://sick_1:2112", "not a host name"},
      {"scip2://::1:10940", "in brackets"},
      {"scip2://[not-v6]:10940", "not an IPv6 address"},
      {"http://127.0.0.1:80", "unknown scheme"},
  };
  for (const auto& [uri, reason] : cases) {
    try {
      MakeSensorInput(uri, {}, {});
      ADD_FAILURE() << uri << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find(reason), std::string::npos) << uri << ": " << e.what();
    }
  }
}

// ---- Both protocols, through the emulators

class LiveInputTest : public ::testing::TestWithParam<SensorProtocol> {
 protected:
  SensorSpec Spec() const { return GetParam() == SensorProtocol::kScip2 ? UstSpec() : TimSpec(); }
  bool Intensities() const { return GetParam() == SensorProtocol::kColaA; }

  void StartAll(const SensorInputOptions& options = FastOptions()) {
    EmulatorOptions eo;
    eo.protocol = GetParam();
    eo.rate_hz = 50.0;
    // Start the sensor clock just before its counter wraps, so every test crosses it.
    eo.clock_start =
        GetParam() == SensorProtocol::kScip2 ? (1u << 24) - 300 : 0xFFFFFFFFull - 300000;
    emulator_ = std::make_unique<SensorEmulator>(eo, Spec(), SyntheticFeed(Spec()));
    input_ = MakeSensorInput(Uri(GetParam(), emulator_->port()), options, rec_.Events());
    input_->Start(Mono());
  }
  bool DriveUntilScans(std::size_t n, double limit_s = 4.0) {
    return Drive(
        *input_, [&] { return rec_.scans.size() >= n; }, limit_s);
  }

  Recorder rec_;
  std::unique_ptr<SensorEmulator> emulator_;
  std::unique_ptr<SensorInput> input_;
};

TEST_P(LiveInputTest, StreamsDecodedScans) {
  const double before = Clock(CLOCK_REALTIME);
  StartAll();
  ASSERT_TRUE(DriveUntilScans(25)) << rec_.Log();
  const double after = Clock(CLOCK_REALTIME);
  ASSERT_FALSE(rec_.connections.empty());
  EXPECT_TRUE(rec_.connections.front().first) << rec_.Log();
  EXPECT_EQ(rec_.losses(), 0) << rec_.Log();
  EXPECT_TRUE(rec_.errors.empty()) << rec_.Log();
  EXPECT_NE(input_->Describe().find(std::to_string(Spec().beam_count) + " beams"),
            std::string::npos)
      << input_->Describe();
  double sum_period = 0.0;
  for (std::size_t k = 0; k < rec_.scans.size(); ++k) {
    ExpectSyntheticScan(rec_.scans[k], Spec(), k, Intensities());
    // Host time of the first beam: within the test's wall-clock window, never backwards
    // across the sensor counter's wrap (equal when two scans arrive in one read before the
    // clock mapping has seen a faster one).
    EXPECT_GT(rec_.scans[k].stamp, before - 1.0) << "scan " << k;
    EXPECT_LT(rec_.scans[k].stamp, after + 0.1) << "scan " << k;
    sum_period += k > 0 ? rec_.scans[k].stamp - rec_.scans[k - 1].stamp : 0.0;
    if (k > 0) {
      EXPECT_GE(rec_.scans[k].stamp, rec_.scans[k - 1].stamp) << "scan " << k;
    }
  }
  // The stamps advance by the sensor's clock: over the run they span the emulator's
  // 1 / 50 Hz per scan (up to the first scans' latency, which the mapping learns away).
  EXPECT_GT(sum_period, 0.5 * 0.02 * static_cast<double>(rec_.scans.size() - 1));
  EXPECT_EQ(emulator_->stats().connections, 1u);
}

TEST_P(LiveInputTest, DroppedMidFrameIsReconnectedAndScansResume) {
  StartAll();
  ASSERT_TRUE(DriveUntilScans(3)) << rec_.Log();
  emulator_->InjectFault(EmulatorFault::kDropMidFrame);
  ASSERT_TRUE(Drive(*input_, [&] { return rec_.losses() >= 1; })) << rec_.Log();
  EXPECT_NE(rec_.connections.back().second.find("closed by the sensor"), std::string::npos)
      << rec_.Log();
  const std::size_t at_loss = rec_.scans.size();
  ASSERT_TRUE(DriveUntilScans(at_loss + 5)) << rec_.Log();
  EXPECT_EQ(emulator_->stats().connections, 2u);
  EXPECT_TRUE(rec_.connections.back().first) << rec_.Log();  // reported back up
  // Every delivered scan is whole: the half frame was never delivered.
  for (const Scan& s : rec_.scans)
    EXPECT_EQ(s.ranges.size(), static_cast<std::size_t>(Spec().beam_count));
}

TEST_P(LiveInputTest, StallIsDetectedAsStaleAndReconnected) {
  SensorInputOptions options = FastOptions();
  options.stale_timeout_s = 0.5;
  StartAll(options);
  ASSERT_TRUE(DriveUntilScans(3)) << rec_.Log();
  emulator_->InjectFault(EmulatorFault::kStall);
  ASSERT_TRUE(Drive(*input_, [&] { return rec_.losses() >= 1; })) << rec_.Log();
  EXPECT_NE(rec_.connections.back().second.find("stale"), std::string::npos) << rec_.Log();
  ASSERT_EQ(rec_.stale.size(), 1u) << "on_stale before the loss";
  EXPECT_GT(rec_.stale[0], options.stale_timeout_s);
  const std::size_t at_loss = rec_.scans.size();
  ASSERT_TRUE(DriveUntilScans(at_loss + 5)) << rec_.Log();
  EXPECT_EQ(emulator_->stats().connections, 2u);
}

TEST_P(LiveInputTest, GarbageAndCorruptScansAreCountedNotFatal) {
  StartAll();
  ASSERT_TRUE(DriveUntilScans(3)) << rec_.Log();
  emulator_->InjectFault(EmulatorFault::kGarbage);
  ASSERT_TRUE(Drive(*input_, [&] { return !rec_.errors.empty() && rec_.scans.size() >= 8; }))
      << rec_.Log();
  const std::size_t errors_after_garbage = rec_.errors.size();
  emulator_->InjectFault(EmulatorFault::kBadChecksum);
  ASSERT_TRUE(Drive(*input_, [&] {
    return rec_.errors.size() > errors_after_garbage && rec_.scans.size() >= 14;
  })) << rec_.Log();
  const std::string& corrupt = rec_.errors.back();
  EXPECT_NE(corrupt.find(GetParam() == SensorProtocol::kScip2 ? "checksum" : "hexadecimal"),
            std::string::npos)
      << corrupt;
  EXPECT_EQ(rec_.losses(), 0) << rec_.Log();  // neither is a reason to reconnect
  EXPECT_EQ(emulator_->stats().connections, 1u);
  // The scans on either side of the bad ones are intact.
  for (const Scan& s : rec_.scans)
    EXPECT_EQ(s.ranges.size(), static_cast<std::size_t>(Spec().beam_count));
}

TEST_P(LiveInputTest, BeamCountMayChangeOnReconnect) {
  StartAll();
  ASSERT_TRUE(DriveUntilScans(3)) << rec_.Log();
  SensorSpec narrow = Spec();
  narrow.beam_count = Spec().beam_count / 2 + 1;
  narrow.angle_min = -0.5 * (narrow.beam_count - 1) * narrow.angle_increment;
  emulator_->ReplaceOnReconnect(narrow, SyntheticFeed(narrow));
  emulator_->InjectFault(EmulatorFault::kDisconnect);
  ASSERT_TRUE(Drive(*input_, [&] {
    return !rec_.scans.empty() &&
           rec_.scans.back().ranges.size() == static_cast<std::size_t>(narrow.beam_count);
  })) << rec_.Log();
  const std::size_t first_narrow = rec_.scans.size() - 1;
  ExpectSyntheticScan(rec_.scans[first_narrow], narrow, 0, Intensities());
  EXPECT_NE(input_->Describe().find(std::to_string(narrow.beam_count) + " beams"),
            std::string::npos)
      << input_->Describe();
}

INSTANTIATE_TEST_SUITE_P(Protocols, LiveInputTest,
                         ::testing::Values(SensorProtocol::kScip2, SensorProtocol::kColaA),
                         [](const auto& info) {
                           return info.param == SensorProtocol::kScip2 ? "Scip2" : "ColaA";
                         });

TEST(SensorInputTest, UnreachableSensorIsRetriedWithExponentialBackoff) {
  // A port nobody listens on: bind one, note it, close it.
  const int s = socket(AF_INET, SOCK_STREAM, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(bind(s, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  socklen_t len = sizeof addr;
  getsockname(s, reinterpret_cast<sockaddr*>(&addr), &len);
  close(s);
  SensorInputOptions o;
  o.reconnect_min_s = 0.02;
  o.reconnect_max_s = 0.08;
  Recorder rec;
  auto input =
      MakeSensorInput("scip2://127.0.0.1:" + std::to_string(ntohs(addr.sin_port)), o, rec.Events());
  input->Start(Mono());
  ASSERT_TRUE(Drive(*input, [&] { return rec.connections.size() >= 5; })) << rec.Log();
  const char* delays[] = {"retrying in 0.02 s", "retrying in 0.04 s", "retrying in 0.08 s",
                          "retrying in 0.08 s", "retrying in 0.08 s"};
  for (int i = 0; i < 5; ++i) {
    EXPECT_FALSE(rec.connections[i].first);
    EXPECT_NE(rec.connections[i].second.find("refused"), std::string::npos)
        << rec.connections[i].second;
    EXPECT_NE(rec.connections[i].second.find(delays[i]), std::string::npos)
        << rec.connections[i].second;
  }
  input->Stop();
  EXPECT_EQ(input->fd(), -1);
}

// ---- Replay

class ReplayInputTest : public ::testing::Test {
 protected:
  void SetUp() override {
    path_ = ::testing::TempDir() + "/sensor_input_replay_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name() + ".log";
    SensorSpec spec = TimSpec();
    spec.scan_period = 0.1;
    ScanLogWriter writer(path_, spec);
    for (int k = 0; k < 5; ++k) {
      Scan s = SyntheticScan(spec, static_cast<std::uint64_t>(k));
      s.stamp = 10.0 + 0.1 * k;
      writer.Write(s);
    }
    writer.Close();
  }
  void TearDown() override { std::filesystem::remove(path_); }

  std::string path_;
  Recorder rec_;
};

TEST_F(ReplayInputTest, PacesByTheRecordedStampsAndKeepsThem) {
  auto input = MakeSensorInput("replay:" + path_ + "?rate=2", {}, rec_.Events());
  input->Start(100.0);
  EXPECT_GE(input->fd(), 0);
  ASSERT_EQ(rec_.scans.size(), 1u);  // the first at once
  input->OnTick(100.04);
  EXPECT_EQ(rec_.scans.size(), 1u);  // 0.1 s recorded = 0.05 s at rate 2
  input->OnTick(100.051);
  EXPECT_EQ(rec_.scans.size(), 2u);
  input->OnTick(100.201);
  ASSERT_EQ(rec_.scans.size(), 5u);
  for (int k = 0; k < 5; ++k) EXPECT_NEAR(rec_.scans[k].stamp, 10.0 + 0.1 * k, 1e-9) << k;
  EXPECT_EQ(rec_.ends, 0);
  input->OnTick(100.26);  // one scan period after the last: the end
  EXPECT_EQ(rec_.ends, 1);
  EXPECT_EQ(input->fd(), -1);
  input->OnTick(101.0);
  EXPECT_EQ(rec_.scans.size(), 5u);
  EXPECT_EQ(rec_.ends, 1);
}

TEST_F(ReplayInputTest, LoopsForeverWithTheSameStamps) {
  auto input = MakeSensorInput("replay:" + path_ + "?loop=1&rate=10", {}, rec_.Events());
  input->Start(0.0);
  for (int t = 1; t <= 115; ++t) input->OnTick(0.001 * t);  // 0.115 s: due every 0.01 s at 10x
  ASSERT_EQ(rec_.scans.size(), 12u);
  for (std::size_t k = 0; k < rec_.scans.size(); ++k) {
    EXPECT_NEAR(rec_.scans[k].stamp, 10.0 + 0.1 * static_cast<double>(k % 5), 1e-9) << k;
  }
  EXPECT_EQ(rec_.ends, 0);
  EXPECT_GE(input->fd(), 0);
}

TEST_F(ReplayInputTest, RateMaxIgnoresTheStampsAndReportsEachNewPass) {
  auto once = MakeSensorInput("replay:" + path_ + "?rate=max", {}, rec_.Events());
  EXPECT_NE(once->Describe().find("at maximum speed"), std::string::npos) << once->Describe();
  once->Start(100.0);  // no time passes: every scan is due at once
  EXPECT_EQ(rec_.scans.size(), 5u);
  EXPECT_EQ(rec_.ends, 1);
  EXPECT_EQ(rec_.restarts, 0);

  Recorder looped;
  auto loop = MakeSensorInput("replay:" + path_ + "?rate=max&loop=1", {}, looped.Events());
  loop->Start(100.0);
  const std::size_t first_call = looped.scans.size();
  EXPECT_GT(first_call, 5u) << "several passes at once";
  EXPECT_LE(first_call, 64u) << "bounded work per call";
  loop->OnTick(100.0);
  const std::size_t n = looped.scans.size();
  ASSERT_GT(n, first_call);
  // A new pass (on_restart) before scan 6, 11, 16, ...
  EXPECT_GE(looped.restarts, static_cast<int>((n - 1) / 5));
  EXPECT_LE(looped.restarts, static_cast<int>(n / 5));
  for (std::size_t k = 0; k < looped.scans.size(); ++k) {
    EXPECT_NEAR(looped.scans[k].stamp, 10.0 + 0.1 * static_cast<double>(k % 5), 1e-9) << k;
  }
  EXPECT_EQ(looped.ends, 0);
  EXPECT_THROW(MakeSensorInput("replay:" + path_ + "?rate=maximum", {}, {}), std::invalid_argument);
}

TEST_F(ReplayInputTest, RateMaxWaitsForTheConsumerAndLosesNothing) {
  // A consumer that takes one scan, then is busy until the test says it is ready again.
  bool ready = false;
  SensorEvents events = rec_.Events();
  events.on_scan = [&](Scan&& s) {
    rec_.scans.push_back(std::move(s));
    ready = false;
  };
  events.ready_for_scan = [&] { return ready; };
  auto input = MakeSensorInput("replay:" + path_ + "?rate=max&loop=1", {}, std::move(events));
  input->Start(100.0);
  EXPECT_TRUE(rec_.scans.empty()) << "held while the consumer is busy";
  pollfd p{input->fd(), POLLIN, 0};
  EXPECT_EQ(poll(&p, 1, 0), 0) << "no timer armed while waiting (it would fire at once, again)";
  for (int k = 0; k < 12; ++k) {
    input->OnTick(100.0);
    EXPECT_EQ(rec_.scans.size(), static_cast<std::size_t>(k)) << "still busy";
    ready = true;
    input->OnTick(100.0);
    ASSERT_EQ(rec_.scans.size(), static_cast<std::size_t>(k + 1));
    EXPECT_NEAR(rec_.scans[static_cast<std::size_t>(k)].stamp, 10.0 + 0.1 * (k % 5), 1e-9) << k;
  }
  EXPECT_EQ(rec_.restarts, 2);
  EXPECT_EQ(rec_.ends, 0);
}

TEST_F(ReplayInputTest, TimerDescriptorDrivesAPollLoop) {
  auto input = MakeSensorInput("replay:" + path_ + "?rate=8", {}, rec_.Events());
  input->Start(Mono());
  // Only the timerfd wakes this loop; ticks are rare (every 10 ms is Drive's, harmless).
  ASSERT_TRUE(Drive(
      *input, [&] { return rec_.ends == 1; }, 3.0))
      << rec_.Log();
  EXPECT_EQ(rec_.scans.size(), 5u);
  ASSERT_FALSE(rec_.connections.empty());
  EXPECT_TRUE(rec_.connections.front().first);
}

}  // namespace
}  // namespace rackdet
