// rackdetd with the tracker ([tracking], docs/protocol.md "Tracking"): started as a process
// and talked to over its socket, as daemon_test.cc does. Without tracking the odometry
// request is refused and the messages are unchanged; with it, the real detector and tracker
// on a simulated docking approach give "tracks", the odometry is acknowledged sample by
// sample, the stats count it, and a reload that turns tracking off takes the tracker away.
#include <gtest/gtest.h>
#include <signal.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include "daemon/daemon_fake_harness.h"
#include "rackdet/formats/detector_io.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/protocol/json.h"
#include "rackdet/sim/simulator.h"

namespace rackdet {
namespace {

using daemon::JsonValue;
using testing::Client;
using testing::DaemonProcess;
using testing::IsDetection;
using testing::IsStatus;
using testing::Num;
using testing::Type;
using testing::WriteFile;

class DaemonTrackTest : public testing::DaemonFixture {};

std::string OdometryRequest(double stamp, const Pose2& T_odom_base, const std::string& id) {
  char buf[256];
  std::snprintf(buf, sizeof buf,
                R"({"request":"odometry","stamp":%.17g,"x":%.17g,"y":%.17g,"yaw":%.17g,"id":"%s"})",
                stamp, T_odom_base.x, T_odom_base.y, T_odom_base.yaw, id.c_str());
  return buf;
}

bool IsReply(const JsonValue& m, const std::string& id) {
  const JsonValue* i = m.Find("id");
  return Type(m) == "reply" && i && i->is_string() && i->as_string() == id;
}

/// Reads until the reply `id`, keeping every message before it (and the reply) in *seen.
std::optional<JsonValue> ReplyKeeping(Client& c, const std::string& id,
                                      std::vector<JsonValue>* seen, double timeout_s = 30.0) {
  auto r = c.ReadUntil([&](const JsonValue& m) { return IsReply(m, id); }, timeout_s, seen);
  if (r) seen->push_back(*r);
  return r;
}

TEST_F(DaemonTrackTest, WithoutTrackingOdometryIsAnErrorAndMessagesAreUnchanged) {
  auto d = Start(ConfigText("fake:100"));
  Client c(socket_);
  ASSERT_TRUE(c.connected());
  c.Send(R"({"request":"odometry","stamp":1000.0,"x":1,"y":2,"yaw":0.5,"id":"o"})");
  auto r = c.Reply("o");
  ASSERT_TRUE(r);
  EXPECT_EQ(r->Find("request")->as_string(), "odometry");
  EXPECT_FALSE(r->Find("ok")->as_bool());
  EXPECT_NE(r->Find("error")->as_string().find("tracking is disabled"), std::string::npos);
  // A malformed one is refused for what it is, before tracking is asked about.
  c.Send(R"({"request":"odometry","stamp":1000.0,"x":1,"y":2,"id":"bad"})");
  r = c.Reply("bad");
  ASSERT_TRUE(r);
  EXPECT_FALSE(r->Find("ok")->as_bool());
  EXPECT_NE(r->Find("error")->as_string().find("\"yaw\" is missing"), std::string::npos);
  for (int n = 0; n < 5; ++n) {
    const auto m = c.ReadUntil(IsDetection);
    ASSERT_TRUE(m);
    EXPECT_EQ(m->Find("tracks"), nullptr) << "no tracks field without tracking";
  }
  c.Send(R"({"request":"stats","id":"s"})");
  const auto s = c.Reply("s");
  ASSERT_TRUE(s);
  EXPECT_EQ(s->Find("tracking"), nullptr);
  EXPECT_EQ(Num(*s, "request_errors"), 2.0);
  d->Signal(SIGTERM);
  EXPECT_EQ(d->WaitExit(), std::optional<int>(0));
}

TEST_F(DaemonTrackTest, TracksOdometryAndStatsWithTheRealDetectorThenAReloadTurnsItOff) {
  const std::string models = std::string(RACKDET_SOURCE_DIR) + "/models";
  const std::vector<std::string> racks = AvailableRacks(models);
  if (racks.empty()) GTEST_SKIP() << "no trained models in " << models;
  // A docking approach of 4 s (60 scans at 15 Hz), replayed at its recorded rate.
  ScenarioConfig scenario;
  scenario.sensor = *SensorPreset("tim571");
  for (const auto& r : racks) scenario.racks.push_back(LoadRackModel(models + "/" + r + ".rack"));
  scenario.target_rack = racks.front();
  scenario.seed = 11;
  scenario.scans = 60;
  const std::vector<SimFrame> frames = SimulateScenario(scenario);
  const std::string log_path = dir_ / "dock.scanlog";
  {
    ScanLogWriter writer(log_path, scenario.sensor);
    for (const SimFrame& f : frames) writer.Write(f.scan, f.truth);
    writer.Close();
  }
  const std::string detector = "[detector]\nmodels_dir = \"" + models + "\"\nthreads = 2\n";
  WriteFile(config_, ConfigText("replay:" + log_path) + detector + "[tracking]\nenabled = true\n");
  DaemonProcess d(RACKDET_DAEMON_BINARY, {"--config", config_}, log_);
  Client c(socket_, 60.0);  // loading models takes a while under qemu
  ASSERT_TRUE(c.connected());

  // The robot's odometry (the mounting is the identity: T_odom_base = T_world_sensor), at
  // every scan's stamp, sent at once; then a sample that goes back and a jump.
  std::vector<JsonValue> seen;
  for (std::size_t k = 0; k < frames.size(); ++k) {
    c.Send(
        OdometryRequest(frames[k].scan.stamp, frames[k].T_world_sensor, "o" + std::to_string(k)));
  }
  for (std::size_t k = 0; k < frames.size(); ++k) {
    const auto r = ReplyKeeping(c, "o" + std::to_string(k), &seen);
    ASSERT_TRUE(r) << "odometry " << k;
    ASSERT_TRUE(r->Find("ok")->as_bool()) << "odometry " << k;
    EXPECT_TRUE(r->Find("accepted")->as_bool()) << "odometry " << k;
    EXPECT_EQ(r->Find("reason"), nullptr);
  }
  const Pose2 last = frames.back().T_world_sensor;
  c.Send(OdometryRequest(frames.front().scan.stamp - 1.0, last, "back"));
  c.Send(OdometryRequest(frames.back().scan.stamp + 0.01, Pose2(last.x + 5.0, last.y, last.yaw),
                         "jump"));
  for (const auto& [id, reason] :
       {std::pair<std::string, std::string>{"back", "before the previous"},
        {"jump", "odom_max_speed"}}) {
    const auto r = ReplyKeeping(c, id, &seen);
    ASSERT_TRUE(r) << id;
    EXPECT_TRUE(r->Find("ok")->as_bool()) << id;
    EXPECT_FALSE(r->Find("accepted")->as_bool()) << id;
    ASSERT_NE(r->Find("reason"), nullptr) << id;
    EXPECT_NE(r->Find("reason")->as_string().find(reason), std::string::npos) << id;
  }
  ASSERT_TRUE(c.ReadUntil([](const JsonValue& m) { return IsStatus(m, "input_end"); }, 60.0, &seen))
      << "the replay did not end";

  // Every detection message carries "tracks"; the target rack is tracked where it is.
  int detections = 0, tracked = 0;
  std::set<std::string> states;
  for (const JsonValue& m : seen) {
    if (!IsDetection(m)) continue;
    ++detections;
    const JsonValue* tracks = m.Find("tracks");
    ASSERT_NE(tracks, nullptr) << "seq " << Num(m, "seq");
    ASSERT_TRUE(tracks->is_array());
    const SimFrame& frame = frames[static_cast<std::size_t>(Num(m, "seq")) - 1];
    for (const JsonValue& t : tracks->as_array()) {
      states.insert(t.Find("state")->as_string());
      EXPECT_GE(Num(t, "id"), 1.0);
      ASSERT_EQ(t.Find("cov")->as_array().size(), 6u);
      EXPECT_GE(Num(t, "age_s"), 0.0);
      EXPECT_GE(Num(t, "legs"), 0.0);
      // Mounting identity: the base pose is the sensor-frame pose.
      EXPECT_NEAR(Num(*t.Find("base"), "x"), Num(t, "x"), 1e-12);
      EXPECT_NEAR(Num(*t.Find("base"), "yaw"), Num(t, "yaw"), 1e-12);
      ASSERT_NE(t.Find("robot_in_rack"), nullptr);
      if (t.Find("state")->as_string() != "tracking" ||
          t.Find("rack")->as_string() != scenario.target_rack) {
        continue;
      }
      // The scene has more racks of the type: the track is the one nearest to it.
      double error = 1e9;
      for (const TruthRack& truth : frame.truth) {
        if (truth.rack != scenario.target_rack) continue;
        error = std::min(error, std::hypot(Num(t, "x") - truth.T_sensor_rack.x,
                                           Num(t, "y") - truth.T_sensor_rack.y));
      }
      EXPECT_LT(error, 0.05) << "seq " << Num(m, "seq");
      EXPECT_EQ(Num(t, "age_s"), 0.0);
      EXPECT_GE(Num(t, "legs"), 2.0);
      ++tracked;
    }
  }
  EXPECT_GT(detections, 10);
  EXPECT_GT(tracked, 5) << "the target rack was hardly tracked";
  for (const std::string& s : states) {
    EXPECT_TRUE(s == "tracking" || s == "coasting" || s == "lost") << s;
  }

  c.Send(R"({"request":"stats","id":"st"})");
  const auto st = c.Reply("st");
  ASSERT_TRUE(st);
  const JsonValue* tr = st->Find("tracking");
  ASSERT_NE(tr, nullptr);
  EXPECT_EQ(Num(*tr, "scans"), Num(*st, "scans_processed"));
  EXPECT_GE(Num(*tr, "started"), 1.0);
  EXPECT_GE(Num(*tr, "full_searches"), 1.0);
  EXPECT_EQ(Num(*tr, "odometry_requests"), static_cast<double>(frames.size() + 2));
  EXPECT_EQ(Num(*tr, "odometry_not_accepted"), 2.0);
  EXPECT_EQ(Num(*tr, "odometry_overflow"), 0.0);
  // The tracker took the samples with the scans after them and judged them as the reply did.
  EXPECT_EQ(Num(*tr, "odom_used"), static_cast<double>(frames.size()));
  EXPECT_EQ(Num(*tr, "odom_backwards"), 1.0);
  EXPECT_EQ(Num(*tr, "odom_jumps"), 1.0);
  EXPECT_EQ(Num(*tr, "odom_invalid"), 0.0);

  // SIGHUP with tracking off: the tracker goes, odometry is refused again.
  WriteFile(config_, ConfigText("replay:" + log_path) + detector);
  d.Signal(SIGHUP);
  const auto reload = c.ReadUntil([](const JsonValue& m) { return IsStatus(m, "reload"); }, 60.0);
  ASSERT_TRUE(reload);
  ASSERT_TRUE(reload->Find("ok")->as_bool()) << reload->Find("error")->as_string();
  std::set<std::string> changed;
  for (const JsonValue& v : reload->Find("changed")->as_array()) changed.insert(v.as_string());
  EXPECT_TRUE(changed.count("tracking"));
  EXPECT_FALSE(changed.count("detector"));
  c.Send(OdometryRequest(frames.back().scan.stamp + 0.1, last, "off"));
  const auto off = c.Reply("off");
  ASSERT_TRUE(off);
  EXPECT_FALSE(off->Find("ok")->as_bool());
  EXPECT_NE(off->Find("error")->as_string().find("tracking is disabled"), std::string::npos);
  c.Send(R"({"request":"stats","id":"st2"})");
  const auto st2 = c.Reply("st2");
  ASSERT_TRUE(st2);
  EXPECT_EQ(st2->Find("tracking"), nullptr);
  d.Signal(SIGTERM);
  EXPECT_EQ(d.WaitExit(), std::optional<int>(0));
}

}  // namespace
}  // namespace rackdet
