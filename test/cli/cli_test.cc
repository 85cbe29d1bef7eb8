// End-to-end tests of the `rackdet` tool: run the built binary with arguments and check
// its exit code, stdout, stderr and the files it writes.
//
// To add a case: build inputs in TestDir(), call RunCli({"command", args...}) and assert on
// the CliResult (test/cli/cli_runner.h).
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <fcntl.h>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <random>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include <gtest/gtest.h>

#include "cli/cli_runner.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/sim/raycast.h"
#include "rackdet/sim/simulator.h"

namespace {

namespace fs = std::filesystem;

using rackdet::testing::CliResult;
using rackdet::testing::Contains;
using rackdet::testing::RunCli;
using rackdet::testing::Slurp;
using rackdet::testing::TestDir;

constexpr float kInf = std::numeric_limits<float>::infinity();
constexpr float kNan = std::numeric_limits<float>::quiet_NaN();

/// Three scans of five beams (1 m, inf, nan, 2 m, 40 m beyond range_max), truth: rack-a in
/// the first two scans, rack-b in the second, `other` in the third if given.
std::string WriteSmallLog(const fs::path& dir, const std::string& name, const std::string& other = "") {
  rackdet::SensorSpec s;
  s.name = "tiny";
  s.angle_min = -1.0;
  s.angle_increment = 0.5;
  s.beam_count = 5;
  s.range_min = 0.05;
  s.range_max = 30.0;
  s.scan_period = 0.1;
  const std::string path = (dir / name).string();
  rackdet::ScanLogWriter w(path, s);
  for (int k = 0; k < 3; ++k) {
    rackdet::Scan scan;
    scan.stamp = 10.0 + 0.1 * k;
    scan.ranges = {1.0f, kInf, kNan, 2.0f, 40.0f};
    std::vector<rackdet::TruthRack> truth;
    if (k < 2) truth.push_back({"rack-a", rackdet::Pose2(2.0, 0.5, 0.1)});
    if (k == 1) truth.push_back({"rack-b", rackdet::Pose2(1.0, -1.0, 1.5)});
    if (k == 2 && !other.empty()) truth.push_back({other, rackdet::Pose2(1.5, 0.0, 0.0)});
    w.Write(scan, truth);
  }
  w.Close();
  return path;
}

const std::string kModels = std::string(RACKDET_SOURCE_DIR) + "/models";

// --- general -----------------------------------------------------------------------------

TEST(CliTest, UnknownCommandIsAUsageError) {
  const CliResult r = RunCli({"no-such-command"});
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_TRUE(Contains(r.err, "unknown command 'no-such-command'")) << r;
}

TEST(CliTest, VersionAndHelp) {
  const CliResult v = RunCli({"--version"});
  EXPECT_EQ(v.exit_code, 0) << v;
  EXPECT_TRUE(Contains(v.out, "rackdet ")) << v;
  const CliResult h = RunCli({"--help"});
  EXPECT_EQ(h.exit_code, 0) << h;
  EXPECT_TRUE(Contains(h.out, "info")) << h;
  EXPECT_TRUE(Contains(h.out, "render")) << h;
}

TEST(CliTest, NoCommandOrAnUnknownOneListsTheCommandsAndExits2) {
  const CliResult r = RunCli({});
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_TRUE(Contains(r.err, "replay")) << r;
  EXPECT_EQ(r.out, "");
  const CliResult o = RunCli({"--bogus"});
  EXPECT_EQ(o.exit_code, 2) << o;
  EXPECT_TRUE(Contains(o.err, "unknown command '--bogus'")) << o;
  // --version belongs to rackdet, not to its commands.
  const CliResult v = RunCli({"info", "--version"});
  EXPECT_EQ(v.exit_code, 2) << v;
}

// Every command's --help (or -h) exits 0 and lists each of its options and arguments.
TEST(CliTest, EveryCommandsHelpListsAllItsOptions) {
  const std::vector<std::string> detector = {"--config", "--models", "--racks", "--threads",
                                             "--method", "--resolution", "--heading-step-deg"};
  std::map<std::string, std::vector<std::string>> options = {
      {"simulate",
       {"--scenario", "--out", "--sensor", "--seed", "--scans", "--mounting", "--rack", "--models", "--no-noise",
        "--noise-sigma", "--noise-prop", "--dropout", "--spurious", "--mixed-pixels", "--angle-jitter-deg",
        "--range-resolution"}},
      {"info", {"LOG...", "--topic", "--odom-topic"}},
      {"render", {"LOG", "--scan", "--out", "--all-dir", "--every", "--extent", "--size", "--topic", "--odom-topic", "--detect"}},
      {"replay", {"LOG...", "--topic", "--odom-topic"}},
      {"regress", {"LOG...", "--golden", "--update", "--tol-xy-mm", "--tol-yaw-deg", "--replayed", "--topic", "--odom-topic"}},
      {"eval", {"LOG...", "--json", "--plots", "--misses", "--no-oracle", "--max-scans", "--topic", "--odom-topic"}},
      {"bench", {"LOG...", "--methods", "--max-scans", "--haar-scans", "--repeat"}},
      {"train",
       {"--rack", "--models", "--out", "--seed", "--positives", "--negatives-per-stage", "--stages", "--hit-rate",
        "--false-alarm", "--target-false-alarm", "--max-weak", "--features-per-round", "--max-draws", "--held-out",
        "--sensors", "--threads"}},
      {"reference", {"--rack", "--out", "--views", "--spacing", "--distance", "--occlusion", "--no-outline"}},
      {"convert", {"IN", "OUT", "--topic", "--odom-topic"}},
      {"emulate", {"--protocol", "--log", "--port", "--rate", "--loop", "--topic", "--odom-topic"}},
      {"listen", {"--socket", "--count", "--json", "--timeout"}},
  };
  for (const char* command : {"render", "replay", "regress", "eval", "bench"}) {
    options[command].insert(options[command].end(), detector.begin(), detector.end());
  }
  for (const auto& [command, names] : options) {
    for (const char* help : {"--help", "-h"}) {
      const CliResult r = RunCli({command, help});
      EXPECT_EQ(r.exit_code, 0) << r;
      EXPECT_TRUE(Contains(r.out, "Usage: rackdet " + command)) << r;
      for (const std::string& name : names) {
        EXPECT_TRUE(Contains(r.out, "\n  " + name + " ")) << name << " missing from\n" << r;
      }
    }
  }
}

TEST(CliTest, HelpShowsEachOptionsDefaultAndRange) {
  const CliResult s = RunCli({"simulate", "--help"});
  ASSERT_EQ(s.exit_code, 0) << s;
  for (const char* line : {"--scans K [1, 1000000]", "number of scans (default 300;", "--seed UINT",
                           "random seed (default 1)", "--noise-sigma M [0, 10]", "(default 0.01)",
                           "--scenario NAME {dock-approach,under-rack,aisle,clutter-negative,docking-run,look-alike,forest}",
                           "--mounting X,Y,YAW"}) {
    EXPECT_TRUE(Contains(s.out, line)) << line << " missing from\n" << s;
  }
  const CliResult r = RunCli({"replay", "--help"});
  ASSERT_EQ(r.exit_code, 0) << r;
  for (const char* line : {"--threads N [1, 64]", "detector threads (default 1)", "--resolution M [0.005, 0.5]",
                           "--heading-step-deg D [0.1, 30]", "--method M {proposed,f-haar-icp,f-haar,haar}"}) {
    EXPECT_TRUE(Contains(r.out, line)) << line << " missing from\n" << r;
  }
}

// --- info --------------------------------------------------------------------------------

TEST(CliInfoTest, PrintsSensorCountsTruthAndInvalidBeams) {
  const fs::path dir = TestDir();
  const std::string log = WriteSmallLog(dir, "small.log");
  const CliResult r = RunCli({"info", log});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_TRUE(Contains(r.out, log + "  (rackdet-scanlog)")) << r;
  // 5 beams of 0.5 rad: a field of view of 2 rad = 114.6 deg, -57.3 .. 57.3.
  EXPECT_TRUE(Contains(r.out, "sensor      tiny  FOV 114.6 deg (-57.3 .. 57.3)  5 beams  step 28.648 deg  "
                              "range 0.050 .. 30.000 m  rate 10.00 Hz"))
      << r;
  EXPECT_TRUE(Contains(r.out, "scans       3  duration 0.200 s  stamps 10.000000 .. 10.200000")) << r;
  EXPECT_TRUE(Contains(r.out, "truth       3 lines: rack-a 2, rack-b 1")) << r;
  // Per scan: inf and 40 m are no echo, nan is an error: 9 of 15 beams invalid.
  EXPECT_TRUE(Contains(r.out, "beams       15  invalid 60.00% (no echo 40.00%, error 20.00%)")) << r;
  EXPECT_EQ(r.err, "");
}

TEST(CliInfoTest, SeveralFilesGzipAndNoTruth) {
  const fs::path dir = TestDir();
  const std::string a = WriteSmallLog(dir, "a.log.gz");
  rackdet::SensorSpec s{"empty-sensor", 0.0, 0.01, 10, 0.1, 10.0, 0.0};
  const std::string b = (dir / "b.log").string();
  rackdet::ScanLogWriter(b, s).Close();
  const CliResult r = RunCli({"info", a, b});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_TRUE(Contains(r.out, a + "  (rackdet-scanlog)")) << r;
  EXPECT_TRUE(Contains(r.out, "truth       3 lines: rack-a 2, rack-b 1")) << r;
  const std::string second = r.out.substr(r.out.find(b));
  EXPECT_TRUE(Contains(second, "sensor      empty-sensor")) << r;
  EXPECT_TRUE(Contains(second, "rate unknown")) << r;
  EXPECT_TRUE(Contains(second, "scans       0")) << r;
  EXPECT_TRUE(Contains(second, "truth       none")) << r;
}

TEST(CliInfoTest, NoArgumentsIsAUsageError) {
  const CliResult r = RunCli({"info"});
  EXPECT_EQ(r.exit_code, 2) << r;
  EXPECT_TRUE(Contains(r.err, "LOG is required")) << r;
  const CliResult o = RunCli({"info", "x.log", "--bogus"});
  EXPECT_EQ(o.exit_code, 2) << o;
  EXPECT_TRUE(Contains(o.err, "not expected: --bogus")) << o;
}

TEST(CliInfoTest, BadFilesFailWithFileAndLineButOthersAreStillShown) {
  const fs::path dir = TestDir();
  const std::string good = WriteSmallLog(dir, "good.log");
  const std::string bad = (dir / "bad.log").string();
  std::ofstream(bad) << "rackdet-scanlog 1\nsensor s 0 0.1 3 0.05 20 0.1\nscan 0 1 2\n";
  const std::string missing = (dir / "missing.log").string();
  const CliResult r = RunCli({"info", bad, missing, good});
  EXPECT_EQ(r.exit_code, 1) << r;
  EXPECT_TRUE(Contains(r.err, bad + ":3: expected 3 ranges after the stamp, got 2")) << r;
  EXPECT_TRUE(Contains(r.err, missing)) << r;
  EXPECT_TRUE(Contains(r.out, "truth       3 lines: rack-a 2, rack-b 1")) << r;
}

// --- render ------------------------------------------------------------------------------

TEST(CliRenderTest, WritesOneScanWithItsTruthRacks) {
  const fs::path dir = TestDir();
  const std::string log = WriteSmallLog(dir, "small.log");
  const std::string svg = (dir / "scan1.svg").string();
  const CliResult r = RunCli({"render", log, "--scan", "1", "--out", svg, "--models", kModels, "--extent", "4"});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_TRUE(Contains(r.out, "wrote " + svg)) << r;
  const std::string text = Slurp(svg);
  ASSERT_FALSE(text.empty()) << "no SVG at " << svg;
  EXPECT_EQ(text.rfind("<?xml", 0), 0u);
  EXPECT_TRUE(Contains(text, "</svg>"));
  EXPECT_TRUE(Contains(text, "small.log  scan 1  t=10.100 s  tiny")) << "title";
  // Scan 1 holds rack-a (square legs) and rack-b (round legs), both with their models.
  std::size_t racks = 0;
  for (std::size_t p = text.find("class=\"rack truth\""); p != std::string::npos;
       p = text.find("class=\"rack truth\"", p + 1)) {
    ++racks;
  }
  EXPECT_EQ(racks, 2u);
  EXPECT_TRUE(Contains(text, "<polygon class=\"leg\"")) << "rack-a's square legs";
  EXPECT_TRUE(Contains(text, "<circle class=\"leg\"")) << "rack-b's round legs";
  // The two valid beams (1 m and 2 m) are the scan's points.
  EXPECT_TRUE(Contains(text, "2 scan points")) << "legend";
  EXPECT_TRUE(Contains(text, "view 8 m wide")) << "--extent 4";
}

TEST(CliRenderTest, ScanPastTheEndFails) {
  const fs::path dir = TestDir();
  const std::string log = WriteSmallLog(dir, "small.log");
  const CliResult r = RunCli({"render", log, "--scan", "3", "--out", (dir / "x.svg").string(), "--models", kModels});
  EXPECT_EQ(r.exit_code, 1) << r;
  EXPECT_TRUE(Contains(r.err, "has 3 scans; there is no scan 3")) << r;
  EXPECT_FALSE(fs::exists(dir / "x.svg"));
}

TEST(CliRenderTest, AllDirWritesEveryNthScan) {
  const fs::path dir = TestDir();
  const std::string log = WriteSmallLog(dir, "small.log");
  const fs::path pics = dir / "pics";
  const CliResult r = RunCli({"render", log, "--all-dir", pics.string(), "--every", "2", "--models", kModels});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_TRUE(Contains(r.out, "wrote 2 pictures")) << r;
  EXPECT_TRUE(fs::exists(pics / "scan_000000.svg"));
  EXPECT_FALSE(fs::exists(pics / "scan_000001.svg"));
  EXPECT_TRUE(fs::exists(pics / "scan_000002.svg"));
}

TEST(CliRenderTest, UnknownRackTypeIsDrawnAsAFrameWithAWarning) {
  const fs::path dir = TestDir();
  const std::string log = WriteSmallLog(dir, "small.log", "rack-q");
  const std::string svg = (dir / "q.svg").string();
  const CliResult r = RunCli({"render", log, "--scan", "2", "--out", svg, "--models", kModels});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_TRUE(Contains(r.err, "no model for rack type 'rack-q'")) << r;
  EXPECT_TRUE(Contains(Slurp(svg), ">rack-q</text>"));
}

TEST(CliRenderTest, ModelsDirFromTheEnvironment) {
  const fs::path dir = TestDir();
  const std::string log = WriteSmallLog(dir, "small.log");
  const fs::path empty = dir / "no-models";
  fs::create_directories(empty);
  const std::string svg = (dir / "e.svg").string();
  // An empty models directory: the racks have no model.
  const CliResult r = RunCli({"render", log, "--scan", "0", "--out", svg}, {{"RACKDET_MODELS_DIR", empty.string()}});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_TRUE(Contains(r.err, "no model for rack type 'rack-a'")) << r;
  // A missing one: a warning, still a picture.
  const CliResult m = RunCli({"render", log, "--scan", "0", "--out", svg},
                             {{"RACKDET_MODELS_DIR", (dir / "nowhere").string()}});
  ASSERT_EQ(m.exit_code, 0) << m;
  EXPECT_TRUE(Contains(m.err, "no rack models at " + (dir / "nowhere").string())) << m;
  // Unset: the source tree's models, which know rack-a.
  const CliResult d = RunCli({"render", log, "--scan", "0", "--out", svg}, {{"RACKDET_MODELS_DIR", ""}});
  ASSERT_EQ(d.exit_code, 0) << d;
  EXPECT_FALSE(Contains(d.err, "no model")) << d;
}

TEST(CliRenderTest, BadArgumentsExit2WithAMessage) {
  const fs::path dir = TestDir();
  const std::string log = WriteSmallLog(dir, "small.log");
  const std::string svg = (dir / "x.svg").string();
  struct Case {
    std::vector<std::string> args;
    std::string message;
  };
  const std::vector<Case> cases = {
      {{"render"}, "LOG is required"},
      {{"render", log, log, "--scan", "0", "--out", svg}, "not expected: " + log},
      {{"render", log}, "give either --scan I"},
      {{"render", log, "--scan", "0"}, "--scan requires --out"},
      {{"render", log, "--scan", "0", "--out", svg, "--all-dir", dir.string()}, "excludes --all-dir"},
      {{"render", log, "--all-dir", dir.string(), "--out", svg}, "--out excludes --all-dir"},
      {{"render", log, "--scan", "0", "--out", svg, "--every", "2"}, "excludes --every"},
      {{"render", log, "--scan", "one", "--out", svg}, "--scan: expects an integer, got 'one'"},
      {{"render", log, "--scan", "1.5", "--out", svg}, "--scan: expects an integer, got '1.5'"},
      {{"render", log, "--scan", "-1", "--out", svg}, "--scan: must be >= 0, got -1"},
      {{"render", log, "--all-dir", dir.string(), "--every", "0"}, "--every: must be >= 1"},
      {{"render", log, "--scan", "0", "--out", svg, "--extent", "-2"}, "--extent: must be >= 0"},
      {{"render", log, "--scan", "0", "--out", svg, "--extent", "inf"}, "--extent: must be >= 0"},
      {{"render", log, "--scan", "0", "--out", svg, "--size", "10"}, "--size: must be in [200, 10000]"},
      {{"render", log, "--scan", "0", "--out", svg, "--colour", "red"}, "--colour"},
      {{"render", log, "--scan"}, "--scan: 1 required"},
      // The detector's options are checked even without --detect.
      {{"render", log, "--scan", "0", "--out", svg, "--threads", "0"}, "--threads: must be in [1, 64]"},
  };
  for (const Case& c : cases) {
    const CliResult r = RunCli(c.args);
    EXPECT_EQ(r.exit_code, 2) << r;
    EXPECT_TRUE(Contains(r.err, c.message)) << "expected '" << c.message << "' in\n" << r;
  }
  EXPECT_FALSE(fs::exists(svg)) << "a usage error must not write a picture";
}

TEST(CliRenderTest, NumbersAreDecimalAndTheLastOfARepeatedOptionWins) {
  const fs::path dir = TestDir();
  const std::string log = WriteSmallLog(dir, "small.log");
  const std::string svg = (dir / "x.svg").string();
  // 010 is ten, not octal eight.
  const CliResult r = RunCli({"render", log, "--scan", "010", "--out", svg, "--models", kModels});
  EXPECT_EQ(r.exit_code, 1) << r;
  EXPECT_TRUE(Contains(r.err, "there is no scan 10 (0-based)")) << r;
  const CliResult last = RunCli({"render", log, "--scan", "7", "--scan", "1", "--out", svg, "--models", kModels});
  ASSERT_EQ(last.exit_code, 0) << last;
  EXPECT_TRUE(Contains(Slurp(svg), "small.log  scan 1  t=10.100 s")) << "the last --scan";
}

TEST(CliRenderTest, HelpListsTheOptions) {
  const CliResult r = RunCli({"render", "--help"});
  EXPECT_EQ(r.exit_code, 0) << r;
  for (const char* opt : {"--scan", "--out", "--all-dir", "--every", "--models", "--extent"}) {
    EXPECT_TRUE(Contains(r.out, opt)) << opt << " missing from\n" << r;
  }
}

}  // namespace

namespace {

// `rackdet replay`: one JSON object per scan in input order with the contract's fields.
TEST(CliReplayTest, JsonLinesFollowTheContract) {
  const fs::path dir = TestDir();
  // A short log of our own keeps the test quick under qemu.
  const std::string small = (dir / "under.scanlog").string();
  const CliResult sim = RunCli({"simulate", "--scenario", "under-rack", "--sensor", "tim571", "--seed", "5",
                                "--scans", "6", "--out", small, "--models", kModels});
  ASSERT_EQ(sim.exit_code, 0) << sim;
  const CliResult r = RunCli({"replay", small, "--models", kModels});
  ASSERT_EQ(r.exit_code, 0) << r;
  std::istringstream lines(r.out);
  int n = 0, with_rack = 0;
  double last_stamp = -1;
  for (std::string line; std::getline(lines, line); ++n) {
    ASSERT_EQ(line.rfind("{\"stamp\":", 0), 0u) << line;
    EXPECT_TRUE(Contains(line, "\"detections\":[")) << line;
    const double stamp = std::stod(line.substr(9));
    EXPECT_GT(stamp, last_stamp) << "scans out of input order";
    last_stamp = stamp;
    if (Contains(line, "\"rack\":\"rack-a\"")) {
      ++with_rack;
      for (const char* field : {"\"x\":", "\"y\":", "\"yaw\":", "\"score\":"}) {
        EXPECT_TRUE(Contains(line, field)) << field << " missing in " << line;
      }
    }
  }
  EXPECT_EQ(n, 6);
  EXPECT_GE(with_rack, 5) << r.out;  // the sensor is under rack-a in every scan
}

TEST(CliReplayTest, SameSeedSameFileAndDeterministicReplay) {
  const fs::path dir = TestDir();
  const std::string a = (dir / "a.scanlog").string(), b = (dir / "b.scanlog").string();
  for (const std::string& out : {a, b}) {
    const CliResult r = RunCli({"simulate", "--scenario", "dock-approach", "--sensor", "ust10lx", "--seed", "9",
                                "--scans", "4", "--out", out, "--models", kModels});
    ASSERT_EQ(r.exit_code, 0) << r;
  }
  EXPECT_EQ(Slurp(a), Slurp(b));
  // The header records the command line as given, without --out.
  EXPECT_TRUE(Contains(Slurp(a), "\n# rackdet simulate --scenario dock-approach --sensor ust10lx --seed 9 --scans 4 "
                                 "--models " + kModels + "\n"))
      << Slurp(a).substr(0, 300);
  const CliResult one = RunCli({"replay", a, "--models", kModels, "--threads", "1"});
  const CliResult four = RunCli({"replay", a, "--models", kModels, "--threads", "4"});
  ASSERT_EQ(one.exit_code, 0) << one;
  EXPECT_EQ(one.out, four.out) << "one thread and four differ";
}

// docking-run: by default until 3 s after the arrival, the sensor at the base's front (in a
// comment until the log format carries the mounting), odometry counted.
TEST(CliSimulateTest, DockingRunDefaultsAndMounting) {
  const fs::path dir = TestDir();
  const std::string log = (dir / "docking.scanlog").string();
  const CliResult r = RunCli({"simulate", "--scenario", "docking-run", "--seed", "2", "--out", log,
                              "--models", kModels});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_TRUE(Contains(r.out, "odometry samples")) << r;
  EXPECT_FALSE(Contains(r.out, " 300 scans")) << r;
  EXPECT_TRUE(Contains(Slurp(log), "\n# mounting (T_base_sensor) 0.25 0 0\n"));
  const CliResult m = RunCli({"simulate", "--scenario", "docking-run", "--scans", "3", "--mounting",
                              "0.1,0,3.1", "--out", log, "--models", kModels});
  ASSERT_EQ(m.exit_code, 0) << m;
  EXPECT_TRUE(Contains(Slurp(log), "\n# mounting (T_base_sensor) 0.1 0 3.1\n"));
  for (const char* bad : {"1,2", "1,2,3,", "1,x,0", "0,0,90"}) {
    const CliResult b = RunCli({"simulate", "--scenario", "docking-run", "--scans", "3", "--mounting", bad,
                                "--out", log, "--models", kModels});
    EXPECT_EQ(b.exit_code, 2) << bad << b;
    EXPECT_TRUE(Contains(b.err, "--mounting")) << bad << b;
  }
  // Without a mounting no comment: the other scenarios' logs are as before.
  ASSERT_EQ(RunCli({"simulate", "--scenario", "under-rack", "--scans", "2", "--out", log, "--models", kModels})
                .exit_code,
            0);
  EXPECT_FALSE(Contains(Slurp(log), "mounting"));
}

TEST(CliReplayTest, BadMethodAndMissingModelsAreClearErrors) {
  const fs::path dir = TestDir();
  const std::string log = WriteSmallLog(dir, "small.scanlog");
  const CliResult bad = RunCli({"replay", log, "--method", "magic"});
  EXPECT_EQ(bad.exit_code, 2) << bad;
  EXPECT_TRUE(Contains(bad.err, "--method")) << bad;
  const CliResult missing = RunCli({"replay", log, "--models", (dir / "nowhere").string()});
  EXPECT_EQ(missing.exit_code, 1) << missing;
  EXPECT_TRUE(Contains(missing.err, "nowhere")) << missing;
}

TEST(CliEvalTest, ReportsRecallAndWritesJsonAndPlots) {
  const fs::path dir = TestDir();
  const std::string log = (dir / "approach.scanlog").string();
  ASSERT_EQ(RunCli({"simulate", "--scenario", "under-rack", "--sensor", "tim571", "--seed", "3", "--scans", "5",
                    "--out", log, "--models", kModels})
                .exit_code,
            0);
  const std::string json = (dir / "eval.json").string();
  const CliResult r = RunCli({"eval", log, "--models", kModels, "--json", json, "--plots", (dir / "plots").string()});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_TRUE(Contains(r.out, "recall")) << r;
  EXPECT_TRUE(Contains(r.out, "ROC AUC")) << r;
  const std::string j = Slurp(json);
  EXPECT_TRUE(Contains(j, "\"recall\":")) << j;
  EXPECT_TRUE(Contains(j, "\"roc_curve\":")) << j;
  EXPECT_TRUE(Contains(Slurp((dir / "plots" / "roc.svg").string()), "<svg"));
  EXPECT_TRUE(Contains(Slurp((dir / "plots" / "pr.svg").string()), "<svg"));
}

// The Cramér-Rao bound of a simulated log, with the simulator's noise from the log's header;
// the detector's RMSE over it is positive.
TEST(CliEvalTest, ReportsTheCramerRaoBoundWithTheSimulatorsNoise) {
  const fs::path dir = TestDir();
  const std::string log = (dir / "under.scanlog").string();
  ASSERT_EQ(RunCli({"simulate", "--scenario", "under-rack", "--sensor", "ust10lx", "--seed", "4",
                    "--scans", "6", "--noise-sigma", "0.005", "--out", log, "--models", kModels})
                .exit_code,
            0);
  const std::string json = (dir / "eval.json").string();
  const CliResult r = RunCli({"eval", log, "--models", kModels, "--json", json});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_TRUE(Contains(r.out, "crb_x  crb_y  crb_t  x/crb y/crb t/crb")) << r;
  EXPECT_TRUE(Contains(
      r.out, "sigma(r) = sqrt((5 mm)^2 + (0.2 % of r)^2) (the simulator's, in the log): 1 log"))
      << r;
  const std::string j = Slurp(json);
  const std::size_t under = j.find("\"under\":{");
  ASSERT_NE(under, std::string::npos) << j;
  const std::size_t crb = j.find("\"crb\":{\"racks\":6,\"unbounded\":0,", under);
  ASSERT_NE(crb, std::string::npos) << j;
  for (const char* key :
       {"\"crb_x_mm\":", "\"crb_yaw_deg\":", "\"ratio_x\":", "\"ratio_y\":", "\"ratio_yaw\":"}) {
    const std::size_t at = j.find(key, crb);
    ASSERT_NE(at, std::string::npos) << key << " in " << j;
    const double value = std::strtod(j.c_str() + at + std::strlen(key), nullptr);
    EXPECT_GT(value, 0.0) << key;
    EXPECT_LT(value, 10.0) << key;
  }
}

// --misses: one JSON line per missed rack with the stage that lost it, one per false
// detection. Scan 0 is a rack with its truth; scan 1 the same rack with a box inside its
// footprint (a dockable rack is empty at the LiDAR's height: the leg check refutes it);
// scan 2 the rack of scan 0 without a truth line (a false detection).
TEST(CliEvalTest, MissesFileSaysWhichStageLostEachRack) {
  const fs::path dir = TestDir();
  const rackdet::SensorSpec sensor = *rackdet::SensorPreset("tim571");
  const auto rack = rackdet::LoadRackModel(kModels + "/rack-a.rack");
  const rackdet::Pose2 T_sensor_rack(2.0, 0.3, 0.2);
  rackdet::RaycastScene scene;
  scene.AddRack(rack, T_sensor_rack, 0);
  scene.AddSegment({5.0, -5.0}, {5.0, 5.0});
  rackdet::RaycastScene boxed = scene;
  boxed.AddSegment(T_sensor_rack * rackdet::Point2(-0.1, -0.06), T_sensor_rack * rackdet::Point2(-0.1, 0.06));
  std::mt19937_64 rng(5);
  const std::string log = (dir / "misses.scanlog").string();
  rackdet::ScanLogWriter w(log, sensor);
  const std::vector<rackdet::TruthRack> truth = {{"rack-a", T_sensor_rack}};
  rackdet::Scan scan = rackdet::SimulateScan(sensor, scene, rackdet::Pose2(), rackdet::NoiseModel{}, rng, 0.0);
  w.Write(scan, truth);
  rackdet::Scan box = rackdet::SimulateScan(sensor, boxed, rackdet::Pose2(), rackdet::NoiseModel{}, rng, 0.1);
  w.Write(box, truth);
  scan.stamp = 0.2;
  w.Write(scan, {});
  w.Close();
  const std::string misses = (dir / "misses.jsonl").string();
  const CliResult r = RunCli({"eval", log, "--models", kModels, "--racks", "rack-a", "--misses", misses});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_TRUE(Contains(r.out, "Missed racks by the stage that lost them (1): interior 1")) << r;
  std::ifstream in(misses);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  ASSERT_EQ(lines.size(), 2u) << Slurp(misses);
  EXPECT_TRUE(Contains(lines[0], "{\"kind\":\"missed\",\"scene\":\"misses\",\"scan\":1,")) << lines[0];
  EXPECT_TRUE(Contains(lines[0], "\"rack\":\"rack-a\",\"truth\":{\"x\":2,\"y\":0.3")) << lines[0];
  EXPECT_TRUE(Contains(lines[0], "\"stage\":\"interior\"")) << lines[0];
  EXPECT_TRUE(Contains(lines[1], "{\"kind\":\"false\",\"scene\":\"misses\",\"scan\":2,")) << lines[1];
  EXPECT_TRUE(Contains(lines[1], "\"detected\":\"rack-a\"")) << lines[1];
}

TEST(CliReferenceTest, OutOfRangeValuesAreUsageErrors) {
  const fs::path dir = TestDir();
  const std::string out = (dir / "r.refs").string();
  const std::string rack = kModels + "/rack-a.rack";
  for (const auto& [option, value, message] :
       std::vector<std::tuple<std::string, std::string, std::string>>{
           {"--spacing", "0", "--spacing: must be in (0, 0.05], got 0"},
           {"--spacing", "0.06", "--spacing: must be in (0, 0.05], got 0.06"},
           {"--distance", "0", "--distance: must be > 0, got 0"},
           {"--distance", "inf", "--distance: must be > 0, got inf"}}) {
    const CliResult r = RunCli({"reference", "--rack", rack, "--out", out, option, value});
    EXPECT_EQ(r.exit_code, 2) << r;
    EXPECT_TRUE(Contains(r.err, message)) << "expected '" << message << "' in\n" << r;
  }
  EXPECT_FALSE(fs::exists(out));
  const CliResult missing = RunCli({"reference", "--rack", rack});
  EXPECT_EQ(missing.exit_code, 2) << missing;
  EXPECT_TRUE(Contains(missing.err, "--out is required")) << missing;
}

TEST(CliConvertTest, ConvertsARealBagTopicToTheNativeFormat) {
  const std::string bag = std::string(RACKDET_SOURCE_DIR) + "/data/scans/real/hokuyo-urg04lx-lab.bag";
  if (!fs::exists(bag)) GTEST_SKIP() << bag << " is not in this checkout";
  const fs::path dir = TestDir();
  const std::string out = (dir / "lab.scanlog").string();
  const CliResult r = RunCli({"convert", bag, out});
  ASSERT_EQ(r.exit_code, 0) << r;
  const CliResult info = RunCli({"info", out});
  ASSERT_EQ(info.exit_code, 0) << info;
  EXPECT_TRUE(Contains(info.out, "360")) << info;
}

TEST(CliConvertTest, CarriesOdometryAndTheMountingLine) {
  const fs::path dir = TestDir();
  rackdet::SensorSpec s;
  s.name = "tiny";
  s.angle_increment = 0.5;
  s.beam_count = 2;
  s.range_max = 30.0;
  const std::string in = (dir / "odom.scanlog").string();
  {
    rackdet::ScanLogWriter w(in, s, rackdet::Pose2(0.3, -0.1, 3.14));
    for (int k = 0; k < 3; ++k) {
      w.WriteOdometry({9.95 + 0.1 * k, rackdet::Pose2(0.1 * k, 0.0, kNan)});
      rackdet::Scan scan;
      scan.stamp = 10.0 + 0.1 * k;
      scan.ranges = {1.0f, 2.0f};
      w.Write(scan);
    }
    w.Close();
  }
  const std::string out = (dir / "odom_converted.scanlog.gz").string();
  const CliResult r = RunCli({"convert", in, out});
  ASSERT_EQ(r.exit_code, 0) << r;
  EXPECT_TRUE(Contains(r.out, "with 3 odometry samples and its mounting line")) << r;
  auto source = rackdet::OpenScanLog(out);
  ASSERT_TRUE(source->mounting().has_value());
  EXPECT_EQ(source->mounting()->yaw, 3.14);
  int k = 0;
  while (auto rec = source->Next()) {
    ASSERT_EQ(rec->odom.size(), 1u);
    EXPECT_EQ(rec->odom[0].T_odom_base.x, 0.1 * k);
    EXPECT_TRUE(std::isnan(rec->odom[0].T_odom_base.yaw));
    ++k;
  }
  EXPECT_EQ(k, 3);
  const CliResult info = RunCli({"info", out});
  EXPECT_TRUE(Contains(info.out, "odometry    3 samples")) << info;
  EXPECT_TRUE(Contains(info.out, "mounting    x 0.300 m")) << info;
}

}  // namespace
