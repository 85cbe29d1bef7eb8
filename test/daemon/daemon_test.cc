// Integration tests: rackdetd started as a process (rackdetd_fake: the real loop, protocol,
// config and inputs with the deterministic fake detector of daemon_fake.h), talked to over a
// UNIX socket in a temporary directory. Every wait is bounded; the child is killed on failure.
#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/stat.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

#include "daemon/daemon_fake.h"
#include "daemon/daemon_fake_harness.h"
#include "rackdet/config/config.h"
#include "rackdet/core/thread_pool.h"
#include "rackdet/formats/detector_io.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/protocol/json.h"
#include "rackdet/protocol/protocol.h"
#include "rackdet/sim/sensor_emulators.h"
#include "rackdet/sim/simulator.h"

namespace rackdet {
namespace {

using testing::Client;
using testing::DaemonProcess;
using testing::IsDetection;
using testing::IsStatus;
using testing::kWaitS;
using testing::Now;
using testing::Num;
using testing::ReadFile;
using testing::TempDir;
using testing::Type;
using testing::WriteFile;
namespace fs = std::filesystem;
using daemon::JsonValue;

class DaemonTest : public testing::DaemonFixture {};

/// Compares a detection message with FakeProcessor on the same scan, within 1e-9.
void ExpectMatchesReference(const JsonValue& msg, const Scan& scan, const Pose2& T_base_sensor) {
  testing::FakeProcessor reference({"rack-a", "rack-b"}, 0, 1);
  const DetectionResult expected = reference.Process(scan, SearchHint{});
  const auto& got = msg.Find("detections")->as_array();
  ASSERT_EQ(got.size(), expected.detections.size());
  EXPECT_NEAR(Num(msg, "stamp"), scan.stamp, 1e-9);
  for (std::size_t i = 0; i < got.size(); ++i) {
    const Detection& e = expected.detections[i];
    const JsonValue& g = got[i];
    EXPECT_EQ(g.Find("rack")->as_string(), e.rack);
    EXPECT_NEAR(Num(g, "x"), e.T_sensor_rack.x, 1e-9);
    EXPECT_NEAR(Num(g, "y"), e.T_sensor_rack.y, 1e-9);
    EXPECT_NEAR(Num(g, "yaw"), e.T_sensor_rack.yaw, 1e-9);
    EXPECT_NEAR(Num(g, "score"), e.score, 1e-9);
    EXPECT_NEAR(Num(g, "fit_error"), e.fit_error, 1e-9);
    const Pose2 T_base_rack = T_base_sensor * e.T_sensor_rack;
    EXPECT_NEAR(Num(*g.Find("base"), "x"), T_base_rack.x, 1e-9);
    EXPECT_NEAR(Num(*g.Find("base"), "y"), T_base_rack.y, 1e-9);
    const Pose2 T_rack_base = T_base_rack.Inverse();
    EXPECT_NEAR(Num(*g.Find("robot_in_rack"), "x"), T_rack_base.x, 1e-9);
    EXPECT_NEAR(Num(*g.Find("robot_in_rack"), "yaw"), T_rack_base.yaw, 1e-9);
  }
}

TEST_F(DaemonTest, HelloThenPosesEqualToTheInProcessReference) {
  auto d = Start(ConfigText("fake:100") + "[mounting]\nx = 0.4\ny = -0.2\nyaw = 0.5\n");
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  const auto hello = c.Read();
  ASSERT_TRUE(hello);
  EXPECT_EQ(Type(*hello), "hello");
  EXPECT_EQ(Num(*hello, "protocol"), 1.0);
  ASSERT_EQ(hello->Find("racks")->as_array().size(), 2u);
  EXPECT_EQ(hello->Find("racks")->as_array()[0].as_string(), "rack-a");
  double last_seq = 0;
  for (int n = 0; n < 20; ++n) {
    const auto m = c.ReadUntil(IsDetection);
    ASSERT_TRUE(m) << "detection " << n;
    const double seq = Num(*m, "seq");
    EXPECT_GT(seq, last_seq);
    last_seq = seq;
    // seq is 1-based over the scans received; FakeScan is 0-based.
    ExpectMatchesReference(*m, testing::FakeScan(static_cast<std::uint64_t>(seq) - 1), Pose2(0.4, -0.2, 0.5));
    EXPECT_GE(Num(*m, "latency_ms"), 0.0);
  }
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTest, ReplayInputStreamsEveryScanOfTheLog) {
  // A small scan log written with ScanLogWriter, replayed fast; the daemon exits at its end.
  const std::string log_path = dir_ / "small.scanlog";
  SensorSpec spec;
  spec.name = "fake-181";
  const Scan first = testing::FakeScan(0);
  spec.angle_min = first.angle_min;
  spec.angle_increment = first.angle_increment;
  spec.beam_count = static_cast<int>(first.ranges.size());
  spec.range_min = first.range_min;
  spec.range_max = first.range_max;
  spec.scan_period = 0.025;
  {
    ScanLogWriter writer(log_path, spec);
    for (std::uint64_t k = 0; k < 12; ++k) writer.Write(testing::FakeScan(k));
    writer.Close();
  }
  // The reference: the same log read back in-process, through the same fake detector.
  std::vector<Scan> scans;
  auto source = OpenScanLog(log_path);
  while (auto r = source->Next()) scans.push_back(r->scan);
  ASSERT_EQ(scans.size(), 12u);

  // Looping replay: sequence number seq is scan (seq - 1) mod 12 of the log, whenever the
  // client joins.
  auto d = Start(ConfigText("replay:" + log_path + "?rate=2&loop=1"));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  int compared = 0;
  double last_seq = 0;
  while (compared < 30) {
    const auto m = c.ReadUntil(IsDetection);
    ASSERT_TRUE(m) << "after " << compared << " detections";
    const double seq = Num(*m, "seq");
    EXPECT_GT(seq, last_seq);
    last_seq = seq;
    ExpectMatchesReference(*m, scans[static_cast<std::size_t>(seq - 1) % scans.size()], Pose2());
    ++compared;
  }
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTest, RealDetectorPosesEqualTheLibrarysWithin1e9) {
  // The real rackdetd on a simulated docking approach, against LoadDetector + Detect run
  // in-process on the same log (the scans as read back from it).
  // RACKDET_TEST_MODELS_DIR points at trained models elsewhere (the repository's by default).
  const char* models_env = std::getenv("RACKDET_TEST_MODELS_DIR");
  const std::string models = models_env ? models_env : std::string(RACKDET_SOURCE_DIR) + "/models";
  const std::vector<std::string> racks = AvailableRacks(models);
  if (racks.empty()) GTEST_SKIP() << "no trained models (.rack + .cascade + .refs) in " << models;
  ScenarioConfig scenario;
  scenario.sensor = *SensorPreset("tim571");
  for (const auto& r : racks) scenario.racks.push_back(LoadRackModel(models + "/" + r + ".rack"));
  scenario.target_rack = racks.front();
  scenario.seed = 7;
  scenario.scans = 8;
  const std::string log_path = dir_ / "dock.scanlog";
  {
    ScanLogWriter writer(log_path, scenario.sensor);
    for (const SimFrame& f : SimulateScenario(scenario)) writer.Write(f.scan, f.truth);
    writer.Close();
  }
  std::vector<Scan> scans;
  auto source = OpenScanLog(log_path);
  while (auto r = source->Next()) scans.push_back(r->scan);
  ASSERT_EQ(scans.size(), 8u);
  const auto detector = LoadDetector(models, {}, DetectorConfig{});
  ThreadPool pool(1);
  std::vector<DetectionResult> expected;
  for (const Scan& scan : scans) expected.push_back(detector->Detect(scan, pool));

  WriteFile(config_, ConfigText("replay:" + log_path + "?loop=1") + "[detector]\nmodels_dir = \"" + models +
                         "\"\nthreads = 2\n");
  DaemonProcess d(RACKDET_DAEMON_BINARY, {"--config", config_}, log_);
  Client c(socket_, 60.0);  // loading models takes a while under qemu
  ASSERT_TRUE(c.connected());
  int compared = 0, with_racks = 0;
  while (compared < 16) {
    const auto m = c.ReadUntil(IsDetection, 60.0);
    ASSERT_TRUE(m) << "after " << compared << " detections";
    const auto k = static_cast<std::size_t>(Num(*m, "seq") - 1) % scans.size();
    const auto& got = m->Find("detections")->as_array();
    const auto& want = expected[k].detections;
    ASSERT_EQ(got.size(), want.size()) << "scan " << k;
    for (std::size_t i = 0; i < got.size(); ++i) {
      EXPECT_EQ(got[i].Find("rack")->as_string(), want[i].rack);
      EXPECT_NEAR(Num(got[i], "x"), want[i].T_sensor_rack.x, 1e-9) << "scan " << k;
      EXPECT_NEAR(Num(got[i], "y"), want[i].T_sensor_rack.y, 1e-9) << "scan " << k;
      EXPECT_NEAR(Num(got[i], "yaw"), want[i].T_sensor_rack.yaw, 1e-9) << "scan " << k;
      EXPECT_NEAR(Num(got[i], "score"), want[i].score, 1e-9) << "scan " << k;
      EXPECT_NEAR(Num(got[i], "fit_error"), want[i].fit_error, 1e-9) << "scan " << k;
    }
    with_racks += got.empty() ? 0 : 1;
    ++compared;
  }
  EXPECT_GT(with_racks, 0) << "a docking approach with no detection compares nothing";
  d.Signal(SIGTERM);
  EXPECT_EQ(d.WaitExit(), std::optional<int>(0));
}

// The real rackdetd against loopback emulators of both sensors: detections out, then the
// sensor dropped mid-frame is reported lost, reconnected, and detections resume.
void RunSensorEmulatorTest(SensorProtocol protocol, const std::string& scheme,
                           const std::string& socket, const std::string& config, const std::string& log) {
  const std::string models = std::string(RACKDET_SOURCE_DIR) + "/models";
  if (AvailableRacks(models).empty()) GTEST_SKIP() << "no trained models in " << models;
  ScenarioConfig scenario;
  scenario.sensor = *SensorPreset("ust10lx");
  scenario.racks = LoadRackModelsDir(models);
  scenario.scenario = "under-rack";
  scenario.seed = 3;
  scenario.scans = 20;
  std::vector<Scan> scans;
  for (SimFrame& f : SimulateScenario(scenario)) scans.push_back(std::move(f.scan));
  EmulatorOptions options;
  options.protocol = protocol;
  options.rate_hz = 40;
  SensorEmulator emulator(options, scenario.sensor, CyclingFeed(scans));
  WriteFile(config, "[input]\nuri = \"" + scheme + "://127.0.0.1:" + std::to_string(emulator.port()) +
                        "\"\nreconnect_min_s = 0.05\n[output]\nsocket = \"" + socket +
                        "\"\nstatus_interval_s = 0\n[detector]\nmodels_dir = \"" + models + "\"\n");
  DaemonProcess d(RACKDET_DAEMON_BINARY, {"--config", config}, log);
  Client c(socket, 60.0);
  ASSERT_TRUE(c.connected());
  const auto with_rack = [](const JsonValue& m) {
    return IsDetection(m) && !m.Find("detections")->as_array().empty() &&
           m.Find("detections")->as_array()[0].Find("rack")->as_string() == "rack-a";
  };
  ASSERT_TRUE(c.ReadUntil(with_rack, 60.0)) << "no rack-a detection from the " << scheme << " sensor";
  emulator.InjectFault(EmulatorFault::kDropMidFrame);
  ASSERT_TRUE(c.ReadUntil([](const JsonValue& m) {
    return IsStatus(m, "sensor") && m.Find("connected") && !m.Find("connected")->as_bool();
  }, 30.0)) << "the dropped sensor was not reported lost";
  ASSERT_TRUE(c.ReadUntil([](const JsonValue& m) {
    return IsStatus(m, "sensor") && m.Find("connected") && m.Find("connected")->as_bool();
  }, 30.0)) << "the sensor was not reconnected";
  EXPECT_TRUE(c.ReadUntil(with_rack, 30.0)) << "detections did not resume after the reconnect";
  d.Signal(SIGTERM);
  EXPECT_EQ(d.WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTest, Scip2SensorInDetectionsOutAndReconnectAfterADrop) {
  RunSensorEmulatorTest(SensorProtocol::kScip2, "scip2", socket_, config_, log_);
}

TEST_F(DaemonTest, ColaASensorInDetectionsOutAndReconnectAfterADrop) {
  RunSensorEmulatorTest(SensorProtocol::kColaA, "cola-a", socket_, config_, log_);
}

TEST_F(DaemonTest, RealDetectorKeepsDetectingAfterTheSensorReturnsWithAnotherBeamCount) {
  // The same scene seen by a UST-10LX (1081 beams), then, after a reconnect, by a sensor of
  // 271 beams (TiM571 geometry) on the same port: the real detector must take both.
  const std::string models = std::string(RACKDET_SOURCE_DIR) + "/models";
  if (AvailableRacks(models).empty()) GTEST_SKIP() << "no trained models in " << models;
  const auto simulate = [&](const char* sensor) {
    ScenarioConfig scenario;
    scenario.sensor = *SensorPreset(sensor);
    scenario.racks = LoadRackModelsDir(models);
    scenario.scenario = "under-rack";
    scenario.seed = 3;
    scenario.scans = 20;
    std::vector<Scan> scans;
    for (SimFrame& f : SimulateScenario(scenario)) scans.push_back(std::move(f.scan));
    return std::make_pair(scenario.sensor, scans);
  };
  const auto [ust, ust_scans] = simulate("ust10lx");
  const auto [tim, tim_scans] = simulate("tim571");
  EmulatorOptions options;
  options.rate_hz = 20;
  SensorEmulator emulator(options, ust, CyclingFeed(ust_scans));
  WriteFile(config_, "[input]\nuri = \"scip2://127.0.0.1:" + std::to_string(emulator.port()) +
                         "\"\nreconnect_min_s = 0.05\nstale_timeout_s = 5.0\n[output]\nsocket = \"" + socket_ +
                         "\"\nstatus_interval_s = 0\n[detector]\nmodels_dir = \"" + models + "\"\n");
  DaemonProcess d(RACKDET_DAEMON_BINARY, {"--config", config_}, log_);
  Client c(socket_, 60.0);
  ASSERT_TRUE(c.connected());
  const auto with_rack = [](const JsonValue& m) {
    return IsDetection(m) && !m.Find("detections")->as_array().empty() &&
           m.Find("detections")->as_array()[0].Find("rack")->as_string() == "rack-a";
  };
  ASSERT_TRUE(c.ReadUntil(with_rack, 60.0)) << "no rack-a detection at " << ust.beam_count << " beams";
  emulator.ReplaceOnReconnect(tim, CyclingFeed(tim_scans));
  emulator.InjectFault(EmulatorFault::kDisconnect);
  const std::string beams = std::to_string(tim.beam_count) + " beams";
  ASSERT_TRUE(c.ReadUntil(
      [&](const JsonValue& m) {
        return IsStatus(m, "sensor") && m.Find("connected")->as_bool() &&
               m.Find("input")->as_string().find(beams) != std::string::npos;
      },
      60.0))
      << "the sensor did not come back with " << beams;
  EXPECT_TRUE(c.ReadUntil(with_rack, 60.0)) << "no rack-a detection at " << beams;
  d.Signal(SIGTERM);
  EXPECT_EQ(d.WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTest, ExitOnEndPublishesTheLastScanThenStops) {
  // Slow detection, so the client is connected before the last scans are published.
  auto d = Start("[input]\nuri = \"fake:50:50\"\nexit_on_end = true\n[output]\nsocket = \"" + socket_ +
                     "\"\nstatus_interval_s = 0\n",
                 {"RACKDET_FAKE_DELAY_MS=5"});
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  std::vector<JsonValue> seen;
  const auto shutdown = c.ReadUntil([](const JsonValue& m) { return IsStatus(m, "shutdown"); }, kWaitS, &seen);
  ASSERT_TRUE(shutdown);
  EXPECT_EQ(shutdown->Find("reason")->as_string(), "input ended");
  double last = 0;
  bool end_reported = false;
  for (const auto& m : seen) {
    if (IsDetection(m)) last = Num(m, "seq");
    end_reported = end_reported || IsStatus(m, "input_end");
  }
  EXPECT_TRUE(end_reported) << "an input_end status before the shutdown";
  EXPECT_EQ(last, 50.0) << "the last scan is published before the shutdown";
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
  EXPECT_FALSE(fs::exists(socket_));
}

TEST_F(DaemonTest, ReplayAtRateMaxProcessesEveryScanOfTheLog) {
  // 300 scans, detection slower than reading them (5 ms each): the replay waits for it.
  constexpr int kScans = 300;
  const std::string log_path = dir_ / "300.scanlog";
  SensorSpec spec;
  spec.name = "fake-181";
  const Scan first = testing::FakeScan(0);
  spec.angle_min = first.angle_min;
  spec.angle_increment = first.angle_increment;
  spec.beam_count = static_cast<int>(first.ranges.size());
  spec.range_min = first.range_min;
  spec.range_max = first.range_max;
  spec.scan_period = 0.025;
  {
    ScanLogWriter writer(log_path, spec);
    for (std::uint64_t k = 0; k < kScans; ++k) writer.Write(testing::FakeScan(k));
    writer.Close();
  }
  auto d = Start("[input]\nuri = \"replay:" + log_path +
                     "?rate=max\"\nexit_on_end = true\n[output]\nsocket = \"" + socket_ +
                     "\"\nstatus_interval_s = 0\nclient_queue = 1000\n",
                 {"RACKDET_FAKE_DELAY_MS=5"});
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  std::vector<JsonValue> seen;
  ASSERT_TRUE(
      c.ReadUntil([](const JsonValue& m) { return IsStatus(m, "shutdown"); }, kWaitS, &seen));
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
  // The client may have joined late; from then on no scan is missing, up to the last.
  std::vector<double> seqs;
  for (const auto& m : seen) {
    if (IsDetection(m)) seqs.push_back(Num(m, "seq"));
  }
  ASSERT_FALSE(seqs.empty());
  EXPECT_EQ(seqs.back(), static_cast<double>(kScans));
  for (std::size_t i = 1; i < seqs.size(); ++i)
    EXPECT_EQ(seqs[i], seqs[i - 1] + 1) << "a gap at " << i;
  const std::string log = ReadFile(log_);
  EXPECT_NE(log.find("stopped (input ended): scans 300, processed 300, dropped 0;"),
            std::string::npos)
      << log;
}

TEST_F(DaemonTest, ClientThatNeverReadsDoesNotStallOthers) {
  // Big messages (20 detections each) at 200 Hz fill a non-reading client's socket quickly.
  auto d = Start(ConfigText("fake:200", "client_queue = 8\n"), {"RACKDET_FAKE_COPIES=20"});
  Client sleeper(socket_);
  ASSERT_TRUE(sleeper.connected());
  int small = 4096;
  ::setsockopt(sleeper.fd(), SOL_SOCKET, SO_RCVBUF, &small, sizeof small);
  Client reader(socket_);
  ASSERT_TRUE(reader.connected());
  ASSERT_TRUE(reader.Read());  // hello
  double last_seq = 0;
  int received = 0;
  std::uint64_t sleeper_dropped = 0;
  for (int round = 0; round < 200 && sleeper_dropped == 0; ++round) {
    for (int i = 0; i < 20; ++i) {
      const auto m = reader.ReadUntil(IsDetection);
      ASSERT_TRUE(m) << "the reading client stalled after " << received << " messages";
      EXPECT_GT(Num(*m, "seq"), last_seq);
      last_seq = Num(*m, "seq");
      ++received;
    }
    reader.Send(R"({"request":"stats","id":"s"})");
    const auto stats = reader.Reply("s");
    ASSERT_TRUE(stats);
    EXPECT_EQ(Num(*stats->Find("you"), "dropped"), 0.0) << "the reading client lost messages";
    for (const JsonValue& pc : stats->Find("per_client")->as_array()) {
      if (Num(pc, "client") != Num(*stats->Find("you"), "client")) sleeper_dropped = static_cast<std::uint64_t>(Num(pc, "dropped"));
    }
  }
  EXPECT_GT(sleeper_dropped, 0u) << "the sleeping client's drops are counted";
  EXPECT_GE(received, 20);
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTest, MalformedRequestsGetErrorsAndTheConnectionStaysUsable) {
  auto d = Start(ConfigText("fake:20", "max_request_bytes = 1024\n"));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  const auto is_reply = [](const JsonValue& m) { return Type(m) == "reply"; };
  c.Send("{not json");
  auto r = c.ReadUntil(is_reply);
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->Find("ok")->as_bool());
  EXPECT_NE(r->Find("error")->as_string().find("malformed JSON"), std::string::npos);

  c.Send(R"({"request":"teleport","id":"t1"})");
  r = c.Reply("t1");
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->Find("ok")->as_bool());
  EXPECT_NE(r->Find("error")->as_string().find("unknown request"), std::string::npos);

  c.Send(std::string(5000, 'x'));  // longer than max_request_bytes
  r = c.ReadUntil(is_reply);
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->Find("ok")->as_bool());
  EXPECT_NE(r->Find("error")->as_string().find("longer than 1024"), std::string::npos);

  c.Send(R"({"request":"set_target","rack":"rack-z","id":"t2"})");
  r = c.Reply("t2");
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->Find("ok")->as_bool());
  EXPECT_NE(r->Find("error")->as_string().find("unknown rack type 'rack-z'"), std::string::npos);

  c.Send(R"({"request":"stats","id":"ok"})");
  r = c.Reply("ok");
  ASSERT_TRUE(r);
  EXPECT_TRUE(r->Find("ok")->as_bool());
  EXPECT_GT(Num(*r, "scans_received"), -1.0);
  // Where the cost caps bit: the fake detector's results fill no cap.
  const JsonValue* caps = r->Find("caps");
  ASSERT_NE(caps, nullptr);
  EXPECT_EQ(Num(*caps, "candidate_scans"), 0.0);
  EXPECT_EQ(Num(*caps, "roi_scans"), 0.0);
  EXPECT_EQ(Num(*caps, "rois_left_out"), 0.0);
  ASSERT_TRUE(c.ReadUntil(IsDetection)) << "still streaming";
}

TEST_F(DaemonTest, SubscribeTargetEnableDisable) {
  auto d = Start(ConfigText("fake:100"));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  c.Send(R"({"request":"subscribe","types":["detection"],"id":"sub"})");
  auto r = c.Reply("sub");
  ASSERT_TRUE(r);
  ASSERT_TRUE(r->Find("ok")->as_bool());

  c.Send(R"({"request":"set_target","rack":"rack-b","prior":{"x":1.5,"y":0.25,"yaw":0.1},"id":"tg"})");
  r = c.Reply("tg");
  ASSERT_TRUE(r);
  ASSERT_TRUE(r->Find("ok")->as_bool());
  // Detections after the reply follow the hint: only rack-b, at the prior + 0.01 (the fake).
  // The scan that was in hand when the request came (at most one) used the old hint.
  auto first = c.ReadUntil(IsDetection);
  ASSERT_TRUE(first);
  bool saw_target = false;
  for (int i = 0; i < 5; ++i) {
    const auto m = i == 0 && first->Find("detections")->as_array().size() == 1 ? first : c.ReadUntil(IsDetection);
    ASSERT_TRUE(m);
    const auto& dets = m->Find("detections")->as_array();
    ASSERT_EQ(dets.size(), 1u) << "only the target rack type";
    EXPECT_EQ(dets[0].Find("rack")->as_string(), "rack-b");
    EXPECT_NEAR(Num(dets[0], "x"), 1.51, 1e-12);
    saw_target = true;
  }
  EXPECT_TRUE(saw_target);

  c.Send(R"({"request":"disable","id":"off"})");
  r = c.Reply("off");
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->Find("detection")->as_bool());
  c.Send(R"({"request":"stats","id":"a"})");
  const auto s1 = c.Reply("a");
  ASSERT_TRUE(s1);
  std::this_thread::sleep_for(std::chrono::milliseconds(150));
  c.Send(R"({"request":"stats","id":"b"})");
  std::vector<JsonValue> between;
  const auto s2 = c.ReadUntil(
      [](const JsonValue& m) { return Type(m) == "reply" && m.Find("id")->as_string() == "b"; }, kWaitS, &between);
  ASSERT_TRUE(s2);
  for (const auto& m : between) EXPECT_FALSE(IsDetection(m)) << "no detections while disabled";
  EXPECT_EQ(Num(*s2, "scans_processed"), Num(*s1, "scans_processed")) << "no detection work while disabled";
  EXPECT_GT(Num(*s2, "scans_skipped"), Num(*s1, "scans_skipped")) << "scans still arrive";
  EXPECT_GT(Num(*s2, "scans_received"), Num(*s1, "scans_received"));

  c.Send(R"({"request":"enable","id":"on"})");
  ASSERT_TRUE(c.Reply("on"));
  ASSERT_TRUE(c.ReadUntil(IsDetection)) << "detections again after enable";
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTest, SetTargetIsLimitedToTheSensorsRangeAndPi) {
  // A replay whose sensor reaches 10 m: the limit is its range_max, once a scan came.
  const std::string log_path = dir_ / "ten-metres.scanlog";
  SensorSpec spec;
  spec.name = "fake-181-10m";
  Scan first = testing::FakeScan(0);
  spec.angle_min = first.angle_min;
  spec.angle_increment = first.angle_increment;
  spec.beam_count = static_cast<int>(first.ranges.size());
  spec.range_min = first.range_min;
  spec.range_max = 10.0;
  spec.scan_period = 0.025;
  {
    ScanLogWriter writer(log_path, spec);
    for (std::uint64_t k = 0; k < 40; ++k) {
      Scan s = testing::FakeScan(k);
      s.range_max = 10.0;
      writer.Write(s);
    }
    writer.Close();
  }
  auto d = Start(ConfigText("replay:" + log_path + "?loop=1"));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  ASSERT_TRUE(c.ReadUntil(IsDetection));
  struct Case {
    std::string fields;  ///< of the set_target request
    std::string reason;  ///< in the error reply
  };
  const std::vector<Case> refused = {
      {R"("radius":1e8)", "\"radius\" 1e+08 m must be within the sensor's range_max 10 m"},
      {R"("radius":10.5)", "\"radius\" 10.5 m must be within the sensor's range_max 10 m"},
      {R"("yaw_window":1e6)", "\"yaw_window\" 1e+06 rad must be within (0, pi]"},
      {R"("yaw_window":3.2)", "\"yaw_window\" 3.2 rad must be within (0, pi]"},
      {R"("prior":{"x":1e308,"y":0,"yaw":0})",
       "\"prior\" is 1e+308 m from the sensor, beyond the sensor's range_max 10 m"},
      {R"("prior":{"x":8,"y":8,"yaw":0})", "\"prior\" is 11.3137 m from the sensor"},
      {R"("prior":{"x":0,"y":-12,"yaw":0},"frame":"base")", "\"prior\" is 12 m from the sensor"},
  };
  for (std::size_t i = 0; i < refused.size(); ++i) {
    const std::string id = "bad" + std::to_string(i);
    c.Send(R"({"request":"set_target","rack":"rack-a",)" + refused[i].fields + R"(,"id":")" + id +
           "\"}");
    const auto r = c.Reply(id);
    ASSERT_TRUE(r) << refused[i].fields;
    EXPECT_FALSE(r->Find("ok")->as_bool()) << refused[i].fields;
    const JsonValue* error = r->Find("error");
    ASSERT_TRUE(error) << refused[i].fields;
    EXPECT_NE(error->as_string().find(refused[i].reason), std::string::npos) << error->as_string();
  }
  c.Send(R"({"request":"stats","id":"s"})");
  auto s = c.Reply("s");
  ASSERT_TRUE(s);
  EXPECT_TRUE(s->Find("target")->is_null()) << "a refused target changes nothing";
  EXPECT_EQ(Num(*s, "request_errors"), static_cast<double>(refused.size()));
  // At the limits: accepted.
  c.Send(R"({"request":"set_target","rack":"rack-a","prior":{"x":6,"y":-8,"yaw":3.1},"radius":10,)"
         R"("yaw_window":3.141592653589793,"id":"ok"})");
  const auto ok = c.Reply("ok");
  ASSERT_TRUE(ok);
  EXPECT_TRUE(ok->Find("ok")->as_bool())
      << (ok->Find("error") ? ok->Find("error")->as_string() : "");
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTest, SetTargetBeforeTheFirstScanIsLimitedTo30m) {
  auto d = Start(ConfigText("scip2://127.0.0.1:1"));  // nothing listens: no scan ever comes
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  c.Send(R"({"request":"set_target","prior":{"x":31,"y":0,"yaw":0},"id":"far"})");
  auto r = c.Reply("far");
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->Find("ok")->as_bool());
  EXPECT_NE(r->Find("error")->as_string().find("beyond 30 m (the limit until the first scan"),
            std::string::npos)
      << r->Find("error")->as_string();
  c.Send(R"({"request":"set_target","prior":{"x":29,"y":0,"yaw":0},"radius":30,"id":"near"})");
  ASSERT_TRUE(r = c.Reply("near"));
  EXPECT_TRUE(r->Find("ok")->as_bool());
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTest, TheTargetIsALeaseThatEndsWithTheClientThatSetIt) {
  auto d = Start(ConfigText("fake:100"));
  Client watcher(socket_);
  ASSERT_TRUE(watcher.connected());
  const auto hello = watcher.Read();
  ASSERT_TRUE(hello);
  const double watcher_id = Num(*hello, "client");
  const auto is_target = [](const JsonValue& m) { return IsStatus(m, "target"); };
  double setter_id = 0;
  {
    Client setter(socket_);
    ASSERT_TRUE(setter.connected());
    const auto h = setter.Read();
    ASSERT_TRUE(h);
    setter_id = Num(*h, "client");
    setter.Send(R"({"request":"set_target","rack":"rack-b","id":"t"})");
    const auto r = setter.Reply("t");
    ASSERT_TRUE(r);
    ASSERT_TRUE(r->Find("ok")->as_bool());
    EXPECT_EQ(Num(*r->Find("target"), "client"), setter_id) << "the reply names the lease's holder";
    const auto set = watcher.ReadUntil(is_target);
    ASSERT_TRUE(set);
    EXPECT_EQ(set->Find("target")->Find("rack")->as_string(), "rack-b");
  }  // the setter disconnects: its target ends
  const auto cleared = watcher.ReadUntil(is_target);
  ASSERT_TRUE(cleared);
  EXPECT_TRUE(cleared->Find("target")->is_null());
  EXPECT_NE(cleared->Find("reason")->as_string().find("client " +
                                                      std::to_string(static_cast<int>(setter_id))),
            std::string::npos)
      << cleared->Find("reason")->as_string();
  // Every rack type again, in the detections after the status.
  const auto both = watcher.ReadUntil([](const JsonValue& m) {
    return IsDetection(m) && m.Find("detections")->as_array().size() == 2;
  });
  ASSERT_TRUE(both);
  // A client's target outlives the others' departures.
  watcher.Send(R"({"request":"set_target","rack":"rack-a","id":"w"})");
  ASSERT_TRUE(watcher.Reply("w"));
  {
    Client passer(socket_);
    ASSERT_TRUE(passer.connected());
    ASSERT_TRUE(passer.Read());
  }
  std::optional<JsonValue> s;
  for (int i = 0; i < 500; ++i) {  // until the daemon has seen the passer go
    const std::string id = "s" + std::to_string(i);
    watcher.Send(R"({"request":"stats","id":")" + id + "\"}");
    ASSERT_TRUE(s = watcher.Reply(id));
    if (Num(*s, "clients") == 1.0) break;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  ASSERT_EQ(Num(*s, "clients"), 1.0);
  ASSERT_FALSE(s->Find("target")->is_null());
  EXPECT_EQ(s->Find("target")->Find("rack")->as_string(), "rack-a");
  EXPECT_EQ(Num(*s->Find("target"), "client"), watcher_id);
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTest, SubscribeNeedsItsTypesAndEveryClientStartsWithBoth) {
  auto d = Start("[input]\nuri = \"fake:100\"\n[output]\nsocket = \"" + socket_ +
                 "\"\nstatus_interval_s = 0.05\n");
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  // Before any subscribe: detections and status messages (the periodic counters).
  ASSERT_TRUE(c.ReadUntil(IsDetection));
  ASSERT_TRUE(c.ReadUntil([](const JsonValue& m) { return IsStatus(m, "counters"); }));
  c.Send(R"({"request":"subscribe","id":"none"})");
  const auto r = c.Reply("none");
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->Find("ok")->as_bool()) << "types is required (docs/protocol.md)";
  EXPECT_NE(r->Find("error")->as_string().find("\"types\""), std::string::npos);
  // The subscription is unchanged: both types still come.
  ASSERT_TRUE(c.ReadUntil(IsDetection));
  ASSERT_TRUE(c.ReadUntil([](const JsonValue& m) { return IsStatus(m, "counters"); }));
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTest, LateClientGetsHelloThenTheStream) {
  auto d = Start(ConfigText("fake:100"));
  Client first(socket_);
  ASSERT_TRUE(first.connected());
  auto m = first.ReadUntil(IsDetection);
  ASSERT_TRUE(m);
  for (int i = 0; i < 10; ++i) ASSERT_TRUE(m = first.ReadUntil(IsDetection));
  const double seq_before = Num(*m, "seq");
  Client late(socket_);
  ASSERT_TRUE(late.connected());
  const auto hello = late.Read();
  ASSERT_TRUE(hello);
  EXPECT_EQ(Type(*hello), "hello") << "the first message is the hello";
  EXPECT_TRUE(hello->Find("sensor")->Find("connected")->as_bool());
  const auto next = late.ReadUntil(IsDetection);
  ASSERT_TRUE(next);
  EXPECT_GT(Num(*next, "seq"), seq_before);
  ASSERT_TRUE(first.ReadUntil(IsDetection)) << "the first client still streams";
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTest, SigtermTellsClientsRemovesSocketExitsZero) {
  // Slow detection: SIGTERM arrives while a scan is in hand, which is still published.
  auto d = Start(ConfigText("fake:100"), {"RACKDET_FAKE_DELAY_MS=30"});
  Client a(socket_), b(socket_);
  ASSERT_TRUE(a.connected());
  ASSERT_TRUE(b.connected());
  ASSERT_TRUE(a.ReadUntil(IsDetection));
  ASSERT_TRUE(b.ReadUntil(IsDetection));
  d->Signal(SIGTERM);
  for (Client* c : {&a, &b}) {
    const auto s = c->ReadUntil([](const JsonValue& m) { return IsStatus(m, "shutdown"); });
    ASSERT_TRUE(s) << "clients are told";
    EXPECT_EQ(s->Find("reason")->as_string(), "SIGTERM");
  }
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
  EXPECT_FALSE(fs::exists(socket_)) << "socket removed";
  EXPECT_NE(ReadFile(log_).find("shutting down (SIGTERM)"), std::string::npos);
}

TEST_F(DaemonTest, SighupAppliesAValidConfigAndKeepsTheOldOnInvalid) {
  auto d = Start(ConfigText("fake:100") + "[mounting]\nx = 0.0\n");
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  auto base_offset = [&](const JsonValue& m) {
    const JsonValue& det = m.Find("detections")->as_array().at(0);
    return Num(*det.Find("base"), "x") - Num(det, "x");  // yaw 0: base.x = x + mounting.x
  };
  auto m = c.ReadUntil(IsDetection);
  ASSERT_TRUE(m);
  EXPECT_NEAR(base_offset(*m), 0.0, 1e-9);

  WriteFile(config_, ConfigText("fake:100") + "[mounting]\nx = 1.5\n");
  d->Signal(SIGHUP);
  auto reload = c.ReadUntil([](const JsonValue& x) { return IsStatus(x, "reload"); });
  ASSERT_TRUE(reload);
  EXPECT_TRUE(reload->Find("ok")->as_bool());
  ASSERT_TRUE(m = c.ReadUntil(IsDetection));
  EXPECT_NEAR(base_offset(*m), 1.5, 1e-9) << "new mounting applied";

  WriteFile(config_, ConfigText("fake:100") + "[mounting]\nx = 2.0\nwheel = 3\n");
  d->Signal(SIGHUP);
  reload = c.ReadUntil([](const JsonValue& x) { return IsStatus(x, "reload"); });
  ASSERT_TRUE(reload);
  EXPECT_FALSE(reload->Find("ok")->as_bool());
  EXPECT_NE(reload->Find("error")->as_string().find(":8:1: unknown key 'mounting.wheel'"), std::string::npos)
      << reload->Find("error")->as_string();
  ASSERT_TRUE(m = c.ReadUntil(IsDetection));
  EXPECT_NEAR(base_offset(*m), 1.5, 1e-9) << "old configuration kept";
  EXPECT_NE(ReadFile(log_).find("keeping the running one"), std::string::npos) << "a clear log line";
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTest, LiveDaemonOnTheSocketRefusesSecondStaleSocketIsReplaced) {
  // A stale socket file: bound, never listening, closed.
  {
    const int fd = ::socket(AF_UNIX, SOCK_STREAM, 0);
    sockaddr_un addr{};
    addr.sun_family = AF_UNIX;
    std::strncpy(addr.sun_path, socket_.c_str(), sizeof addr.sun_path - 1);
    ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
    ::close(fd);
  }
  ASSERT_TRUE(fs::exists(socket_));
  auto d = Start(ConfigText("fake:20", "mode = \"0600\"\n"));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  ASSERT_TRUE(c.Read());
  struct stat st {};
  ASSERT_EQ(::stat(socket_.c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0600u);

  const std::string log2 = dir_ / "second.log";
  DaemonProcess second(RACKDET_FAKE_DAEMON_BINARY, {"--config", config_}, log2);
  EXPECT_EQ(second.WaitExit(), std::optional<int>(1));
  EXPECT_NE(ReadFile(log2).find("already listening on " + socket_), std::string::npos) << ReadFile(log2);
  ASSERT_TRUE(c.ReadUntil(IsDetection)) << "the first daemon is untouched";
  Client again(socket_);
  ASSERT_TRUE(again.connected()) << "the refused daemon left the socket file alone";
  const auto hello = again.Read();
  ASSERT_TRUE(hello);
  EXPECT_EQ(Type(*hello), "hello");
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTest, RackdetListenPrintsPosesAsTheyArrive) {
  auto d = Start(ConfigText("fake:100"));
  Client probe(socket_);  // waits until the daemon listens
  ASSERT_TRUE(probe.connected());
  const std::string out = dir_ / "listen.out";
  DaemonProcess listen(RACKDET_CLI_BINARY, {"listen", "--socket", socket_, "--count", "3", "--timeout", "20"}, out);
  EXPECT_EQ(listen.WaitExit(), std::optional<int>(0));
  const std::string text = ReadFile(out);
  EXPECT_EQ(text.rfind("connected to rackdetd test (protocol 1), racks: rack-a rack-b\n", 0), 0u) << text;
  std::size_t lines = 0;
  for (std::size_t at = 0; (at = text.find("\nseq ", at)) != std::string::npos; ++at) ++lines;
  EXPECT_EQ(lines, 3u) << text;
  EXPECT_NE(text.find("rack-b x "), std::string::npos) << text;
  EXPECT_NE(text.find("| robot in rack x "), std::string::npos) << text;

  const std::string raw = dir_ / "listen.json";
  DaemonProcess json(RACKDET_CLI_BINARY, {"listen", "--socket", socket_, "--count", "1", "--json"}, raw);
  EXPECT_EQ(json.WaitExit(), std::optional<int>(0));
  std::istringstream in(ReadFile(raw));
  std::string line;
  int parsed = 0;
  while (std::getline(in, line)) {
    EXPECT_TRUE(daemon::ParseJson(line).value) << line;
    ++parsed;
  }
  EXPECT_GE(parsed, 2) << "hello and one detection, raw";
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTest, NotifiesSystemdReadyStatusAndWatchdog) {
  // A stand-in for systemd's notify socket: a datagram socket in the temp dir.
  const std::string notify_path = dir_ / "notify";
  const int nfd = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  sockaddr_un addr{};
  addr.sun_family = AF_UNIX;
  std::strncpy(addr.sun_path, notify_path.c_str(), sizeof addr.sun_path - 1);
  ASSERT_EQ(::bind(nfd, reinterpret_cast<sockaddr*>(&addr), sizeof addr), 0);
  auto d = Start(ConfigText("fake:50"), {"NOTIFY_SOCKET=" + notify_path, "WATCHDOG_USEC=200000"});
  bool ready = false, status = false, watchdog = false, stopping = false;
  const double end = Now() + kWaitS;
  bool sent_term = false;
  while (Now() < end && !stopping) {
    pollfd p{nfd, POLLIN, 0};
    if (::poll(&p, 1, 100) <= 0) continue;
    char buf[4096];
    const ssize_t n = ::recv(nfd, buf, sizeof buf, 0);
    if (n <= 0) continue;
    const std::string msg(buf, static_cast<std::size_t>(n));
    ready = ready || msg.find("READY=1") != std::string::npos;
    status = status || msg.find("STATUS=scans ") != std::string::npos;
    watchdog = watchdog || msg.find("WATCHDOG=1") != std::string::npos;
    stopping = msg.find("STOPPING=1") != std::string::npos;
    if (ready && status && watchdog && !sent_term) {
      d->Signal(SIGTERM);
      sent_term = true;
    }
  }
  ::close(nfd);
  EXPECT_TRUE(ready);
  EXPECT_TRUE(status);
  EXPECT_TRUE(watchdog);
  EXPECT_TRUE(stopping);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

// Usage errors exit 2 (the unit restarts on them, unlike on 78, a bad configuration).
TEST_F(DaemonTest, CommandLineUsageErrorsExit2HelpAndVersionExit0) {
  const std::vector<std::vector<std::string>> bad = {
      {"--bogus"}, {"stray"}, {"--config"}, {"--log-level", "loud"}, {"--socket"}};
  for (std::size_t i = 0; i < bad.size(); ++i) {
    const std::string log = dir_ / ("usage" + std::to_string(i) + ".log");
    DaemonProcess p(RACKDET_DAEMON_BINARY, bad[i], log);
    EXPECT_EQ(p.WaitExit(), std::optional<int>(2)) << bad[i][0] << "\n" << ReadFile(log);
    EXPECT_NE(ReadFile(log).find("rackdetd: "), std::string::npos) << ReadFile(log);
  }
  DaemonProcess help(RACKDET_DAEMON_BINARY, {"--help"}, dir_ / "help.log");
  EXPECT_EQ(help.WaitExit(), std::optional<int>(0));
  const std::string text = ReadFile(dir_ / "help.log");
  for (const char* option : {"--config FILE", "--input URI", "--socket PATH", "--log-level LEVEL",
                             "--check-config FILE", "--version", "{error,warning,info,debug}"}) {
    EXPECT_NE(text.find(option), std::string::npos) << option << " missing from\n" << text;
  }
  DaemonProcess version(RACKDET_DAEMON_BINARY, {"--version"}, dir_ / "version.log");
  EXPECT_EQ(version.WaitExit(), std::optional<int>(0));
  const std::string v = ReadFile(dir_ / "version.log");
  EXPECT_EQ(v.rfind("rackdetd ", 0), 0u) << v;
  EXPECT_NE(v.find(" (git "), std::string::npos) << v;
  EXPECT_NE(v.find(", protocol 1)\n"), std::string::npos) << v;
}

TEST_F(DaemonTest, CheckConfigAcceptsTheShippedExample) {
  const std::string shipped = std::string(RACKDET_SOURCE_DIR) + "/config/rackdetd.toml";
  DaemonProcess p(RACKDET_DAEMON_BINARY, {"--check-config", shipped}, log_);
  EXPECT_EQ(p.WaitExit(), std::optional<int>(0));
  EXPECT_NE(ReadFile(log_).find("valid"), std::string::npos);
}

TEST_F(DaemonTest, CheckConfigNamesFileLineAndColumn) {
  const std::string bad = dir_ / "bad.toml";
  WriteFile(bad, "[output]\nclient_queue = 8\nclient_quue = 9\n");
  DaemonProcess p(RACKDET_DAEMON_BINARY, {"--check-config", bad}, log_);
  EXPECT_EQ(p.WaitExit(), std::optional<int>(78));
  EXPECT_NE(ReadFile(log_).find(bad + ":3:1: unknown key 'output.client_quue'"), std::string::npos) << ReadFile(log_);

  WriteFile(bad, "[detector]\nthreads = 0\n");
  DaemonProcess q(RACKDET_DAEMON_BINARY, {"--check-config", bad}, dir_ / "q.log");
  EXPECT_EQ(q.WaitExit(), std::optional<int>(78));
  EXPECT_NE(ReadFile(dir_ / "q.log").find(bad + ":2:11: detector.threads: must be in [1, 64]"), std::string::npos)
      << ReadFile(dir_ / "q.log");
}

/// A configuration of the real daemon with `input` and `detector`, the lines of those tables.
std::string RealConfig(const std::string& socket, const std::string& input,
                       const std::string& detector) {
  return "[input]\n" + input + "\n[output]\nsocket = \"" + socket + "\"\n[detector]\n" + detector +
         "\n";
}

TEST_F(DaemonTest, CheckConfigRefusesWhatStartUpRefusesAtTheValue) {
  const std::string source = RACKDET_SOURCE_DIR;
  const std::string models = "models_dir = \"" + source + "/models\"";
  const std::string log = source + "/data/scans/aisle-tim571.log.gz";
  const std::string replay = "uri = \"replay:" + log + "\"";
  fs::create_directory(dir_ / "empty");
  // A models directory whose rack-a model is cut short.
  fs::create_directory(dir_ / "broken");
  for (const char* ext : {".rack", ".cascade", ".refs"}) {
    fs::copy_file(source + "/models/rack-a" + ext, dir_ / (std::string("broken/rack-a") + ext));
  }
  fs::resize_file(dir_ / "broken/rack-a.cascade", 40);
  struct Case {
    std::string input, detector;
    std::string where;  ///< ":line:column: key" expected after the file name
    std::string reason;
  };
  const std::vector<Case> cases = {
      {replay, "models_dir = \"" + dir_ / "none" + "\"", ":6:14: detector.models_dir",
       "No such file"},
      {replay, "models_dir = \"empty\"", ":6:14: detector.models_dir", "holds no rack type"},
      {replay, "models_dir = \"broken\"", ":6:14: detector.models_dir", "cannot load the detector"},
      {replay, models + "\nracks = [\"rack-a\", \"rack-z\"]", ":7:20: detector.racks",
       "no rack type 'rack-z'"},
      {"uri = \"http://127.0.0.1/\"", models, ":2:7: input.uri", "unknown scheme"},
      {"uri = \"scip2://127.0.0.1:99999\"", models, ":2:7: input.uri", "out of range"},
      {"uri = \"scip2://127.0.0.1:\"", models, ":2:7: input.uri", "no port after ':'"},
      {"uri = \"cola-a://not a host:2112\"", models, ":2:7: input.uri", "not a host name"},
      {"uri = \"replay:none.log\"", models, ":2:7: input.uri", "none.log"},
      {"uri = \"replay:" + log + "?rate=fast\"", models, ":2:7: input.uri", "rate must be"},
      {"uri = \"replay:" + log + "?speed=2\"", models, ":2:7: input.uri",
       "unknown parameter 'speed'"},
      {"", models, ":1:1: input.uri (not set: the default)", "no input"},
  };
  for (std::size_t i = 0; i < cases.size(); ++i) {
    const Case& k = cases[i];
    const std::string file = dir_ / ("c" + std::to_string(i) + ".toml");
    const std::string text = RealConfig(socket_, k.input, k.detector);
    WriteFile(file, text);
    const std::string check_log = dir_ / ("check" + std::to_string(i) + ".log");
    DaemonProcess check(RACKDET_DAEMON_BINARY, {"--check-config", file}, check_log);
    EXPECT_EQ(check.WaitExit(), std::optional<int>(78)) << text << ReadFile(check_log);
    const std::string checked = ReadFile(check_log);
    EXPECT_NE(checked.find(file + k.where), std::string::npos) << text << checked;
    EXPECT_NE(checked.find(k.reason), std::string::npos) << checked;
    // The daemon itself refuses the same file with the same message, before the socket.
    const std::string start_log = dir_ / ("start" + std::to_string(i) + ".log");
    DaemonProcess start(RACKDET_DAEMON_BINARY, {"--config", file}, start_log);
    EXPECT_EQ(start.WaitExit(), std::optional<int>(78)) << ReadFile(start_log);
    const std::string message = checked.substr(0, checked.find('\n'));
    EXPECT_NE(ReadFile(start_log).find(message), std::string::npos) << ReadFile(start_log);
    EXPECT_FALSE(fs::exists(socket_));
  }
  // The same file with a good input passes (the shipped example is checked below too).
  const std::string good = dir_ / "good.toml";
  WriteFile(good, RealConfig(socket_, replay, models));
  DaemonProcess ok(RACKDET_DAEMON_BINARY, {"--check-config", good}, dir_ / "ok.log");
  EXPECT_EQ(ok.WaitExit(), std::optional<int>(0)) << ReadFile(dir_ / "ok.log");
  EXPECT_NE(ReadFile(dir_ / "ok.log").find("valid (input replay:" + log), std::string::npos)
      << ReadFile(dir_ / "ok.log");
}

TEST_F(DaemonTest, ABadInputFlagIsAConfigurationErrorNamingTheFlag) {
  const std::string source = RACKDET_SOURCE_DIR;
  const std::string file = dir_ / "c.toml";
  WriteFile(file, RealConfig(socket_, "", "models_dir = \"" + source + "/models\""));
  for (const bool check : {true, false}) {
    const std::string log = dir_ / (check ? "check.log" : "start.log");
    DaemonProcess p(RACKDET_DAEMON_BINARY,
                    {check ? "--check-config" : "--config", file, "--input", "scip2://127.0.0.1:"},
                    log);
    EXPECT_EQ(p.WaitExit(), std::optional<int>(78)) << ReadFile(log);
    EXPECT_NE(ReadFile(log).find("--input 'scip2://127.0.0.1:': no port after ':'"),
              std::string::npos)
        << ReadFile(log);
  }
  DaemonProcess good(RACKDET_DAEMON_BINARY,
                     {"--check-config", file, "--input", "scip2://127.0.0.1:10940"},
                     dir_ / "good.log");
  EXPECT_EQ(good.WaitExit(), std::optional<int>(0)) << ReadFile(dir_ / "good.log");
}

TEST_F(DaemonTest, AnUnknownGroupStopsStartUpAtTheKey) {
  // With the fake detector: the group is checked before anything is opened.
  auto d = Start(ConfigText("fake:50", "group = \"nosuchgroup-rackdet\"\n"));
  EXPECT_EQ(d->WaitExit(), std::optional<int>(78));
  EXPECT_NE(ReadFile(log_).find(config_ + ":6:9: output.group: no group 'nosuchgroup-rackdet'"),
            std::string::npos)
      << ReadFile(log_);
  EXPECT_FALSE(fs::exists(socket_));
}

TEST_F(DaemonTest, BadStartupConfigExitsWithConfigCode) {
  auto d = Start("[output]\nsocket = 5\n");
  EXPECT_EQ(d->WaitExit(), std::optional<int>(78));
  EXPECT_NE(ReadFile(log_).find(":2:10: output.socket: expected a string"), std::string::npos) << ReadFile(log_);
}

TEST(DetectionWorkerTest, AFinishedScansBuffersComeBackForTheNextOne) {
  // The loop fills a spare job (TakeSpareJob) for each scan and the input gets the buffers
  // it held in exchange, so that a scan allocates nothing on its way to the detector.
  daemon::DetectionWorker worker(std::make_shared<testing::FakeProcessor>(
      std::vector<std::string>{"rack-a"}, /*delay_ms=*/0, /*copies=*/1));
  daemon::ScanJob none;
  worker.TakeSpareJob(&none);
  EXPECT_TRUE(none.scan.ranges.empty()) << "no scan has finished yet";
  daemon::ScanJob job;
  job.seq = 1;
  job.scan = testing::FakeScan(0);
  job.odometry.push_back(OdomSample{});
  const float* ranges = job.scan.ranges.data();
  worker.Submit(std::move(job));
  std::vector<daemon::ScanDone> done;
  for (int i = 0; i < 500 && done.empty(); ++i) {
    worker.TakeResults(&done);
    if (done.empty()) std::this_thread::sleep_for(std::chrono::milliseconds(2));
  }
  ASSERT_EQ(done.size(), 1u);
  EXPECT_EQ(done[0].seq, 1u);
  ASSERT_EQ(done[0].result.detections.size(), 1u);
  daemon::ScanJob spare;
  worker.TakeSpareJob(&spare);
  EXPECT_EQ(spare.scan.ranges.data(), ranges) << "the finished scan's own buffer";
  EXPECT_TRUE(spare.odometry.empty()) << "its odometry was the tracker's, once";
  daemon::ScanJob again;
  worker.TakeSpareJob(&again);
  EXPECT_TRUE(again.scan.ranges.empty()) << "a spare is handed out once";
}

}  // namespace
}  // namespace rackdet
