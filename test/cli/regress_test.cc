// `rackdet regress`: the comparison of two replays (cli/regression.h) on hand-written replay
// lines, the reading of replay files, and the command end to end on a short simulated log.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "cli/cli_runner.h"
#include "cli/regression.h"
#include "cli/replay_jsonl.h"

namespace rackdet::cli {
namespace {

using rackdet::testing::CliResult;
using rackdet::testing::Contains;
using rackdet::testing::RunCli;
using rackdet::testing::Slurp;
using rackdet::testing::TestDir;
namespace fs = std::filesystem;

/// One line as `rackdet replay` writes it; `detections` is the array's inside.
std::string Line(const std::string& source, int scan, const std::string& detections = "") {
  char stamp[32];
  std::snprintf(stamp, sizeof stamp, "%g", 0.1 * scan);
  return std::string("{\"stamp\":") + stamp + ",\"source\":\"" + source +
         "\",\"scan\":" + std::to_string(scan) + ",\"detections\":[" + detections + "]}\n";
}

std::string Rack(const std::string& rack, double x, double y, double yaw) {
  char buf[200];
  std::snprintf(buf, sizeof buf,
                "{\"rack\":\"%s\",\"x\":%.17g,\"y\":%.17g,\"yaw\":%.17g,\"score\":0.9}",
                rack.c_str(), x, y, yaw);
  return buf;
}

std::vector<ReplayScan> Read(const std::string& text, const std::string& name = "golden.jsonl") {
  std::istringstream in(text);
  return ReadReplay(in, name);
}

/// Two logs of three scans: rack-a in a.log, rack-a and rack-b in b.log's middle scan.
std::string Golden(double b1_rack_a_x = 2.0) {
  return Line("data/a.log", 0, Rack("rack-a", 1.0, 0.5, 0.1)) +
         Line("data/a.log", 1, Rack("rack-a", 0.9, 0.5, 0.1)) + Line("data/a.log", 2) +
         Line("data/b.log", 0) +
         Line("data/b.log", 1,
              Rack("rack-a", b1_rack_a_x, 0.0, 3.0) + "," + Rack("rack-b", 1.0, -1.0, -0.5)) +
         Line("data/b.log", 2);
}

std::string Summary(const RegressReport& r, const RegressTolerance& t = {}) {
  std::ostringstream out;
  PrintRegressReport(r, t, out);
  return out.str();
}

TEST(RegressionTest, IdenticalReplaysPass) {
  const RegressReport r = CompareReplays(Read(Golden()), Read(Golden()), {});
  EXPECT_FALSE(r.Differs()) << Summary(r);
  EXPECT_EQ(r.golden_scans, 6u);
  EXPECT_EQ(r.scans_compared, 6u);
  EXPECT_EQ(r.matched, 4u);
  EXPECT_EQ(r.added + r.lost + r.out_of_tolerance + r.only_golden + r.only_replayed, 0u);
  EXPECT_EQ(r.largest_xy.value, 0.0);
  const std::string s = Summary(r);
  EXPECT_TRUE(Contains(s, "6 compared")) << s;
  EXPECT_TRUE(Contains(s, "4 matched, 0 added, 0 lost")) << s;
  EXPECT_TRUE(Contains(s, "first difference: none")) << s;
  EXPECT_TRUE(Contains(s, "same as golden within 0.1 mm / 0.01 deg")) << s;
}

TEST(RegressionTest, OneMillimetreInXFailsAndNamesTheScan) {
  const RegressReport r = CompareReplays(Read(Golden()), Read(Golden(2.001)), {});
  EXPECT_TRUE(r.Differs());
  EXPECT_EQ(r.scans_differing, 1u);
  EXPECT_EQ(r.matched, 4u);
  EXPECT_EQ(r.out_of_tolerance, 1u);
  EXPECT_EQ(r.added + r.lost, 0u);
  EXPECT_NEAR(r.largest_xy.value, 1.0, 1e-6);
  EXPECT_EQ(r.largest_xy.where, "b.log scan 1 rack-a");
  EXPECT_EQ(r.first_difference.rfind("b.log scan 1: rack-a moved 1.0000 mm, 0.00000 deg", 0), 0u)
      << r.first_difference;
  const std::string s = Summary(r);
  EXPECT_TRUE(Contains(s, "1 matched beyond 0.1 mm / 0.01 deg")) << s;
  EXPECT_TRUE(Contains(s, "1.0000 mm (b.log scan 1 rack-a)")) << s;
  EXPECT_TRUE(Contains(s, "DIFFERS from golden: 1 scan(s) differ")) << s;
}

TEST(RegressionTest, DifferencesWithinTheToleranceAndYawAcrossPiPass) {
  EXPECT_FALSE(CompareReplays(Read(Golden()), Read(Golden(2.00005)), {}).Differs());
  EXPECT_FALSE(CompareReplays(Read(Golden()), Read(Golden(2.001)), {2.0, 0.01}).Differs());
  // -pi + 1e-7 and pi - 1e-7 are 2e-7 rad apart, not 2 pi.
  const std::string a = Line("x.log", 0, Rack("rack-a", 1.0, 0.0, -M_PI + 1e-7));
  const std::string b = Line("x.log", 0, Rack("rack-a", 1.0, 0.0, M_PI - 1e-7));
  const RegressReport r = CompareReplays(Read(a), Read(b), {});
  EXPECT_FALSE(r.Differs()) << Summary(r);
  EXPECT_NEAR(r.largest_yaw.value, 2e-7 * 180.0 / M_PI, 1e-9);
  // Too small for the summary's decimals, so in two significant figures.
  EXPECT_TRUE(Contains(Summary(r), "0.0000 mm (x.log scan 0 rack-a), 1.1e-05 deg")) << Summary(r);
  const RegressReport yaw =
      CompareReplays(Read(a), Read(Line("x.log", 0, Rack("rack-a", 1.0, 0.0, -M_PI + 1e-3))), {});
  EXPECT_EQ(yaw.out_of_tolerance, 1u) << Summary(yaw);
}

TEST(RegressionTest, LostAndAddedDetections) {
  const std::string golden = Line("x.log", 0, Rack("rack-a", 1.0, 0.0, 0.0)) +
                             Line("x.log", 1, Rack("rack-a", 1.0, 0.0, 0.0));
  // Scan 0: rack-b where rack-a was; scan 1: rack-a 1 m away (beyond the pairing radius).
  const std::string now = Line("x.log", 0, Rack("rack-b", 1.0, 0.0, 0.0)) +
                          Line("x.log", 1, Rack("rack-a", 2.0, 0.0, 0.0));
  const RegressReport r = CompareReplays(Read(golden), Read(now), {});
  EXPECT_EQ(r.lost, 2u);
  EXPECT_EQ(r.added, 2u);
  EXPECT_EQ(r.matched, 0u);
  EXPECT_EQ(r.scans_differing, 2u);
  EXPECT_EQ(r.first_difference,
            "x.log scan 0: lost rack-a at (1.0000, 0.0000) m, 0.000 deg; added rack-b at "
            "(1.0000, 0.0000) m, 0.000 deg");
  EXPECT_TRUE(Contains(Summary(r), "largest:     none (no detections matched)"));
  // Only a rack gone: lost, nothing added.
  const RegressReport gone = CompareReplays(
      Read(golden), Read(Line("x.log", 0) + Line("x.log", 1, Rack("rack-a", 1.0, 0.0, 0.0))), {});
  EXPECT_EQ(gone.lost, 1u);
  EXPECT_EQ(gone.added, 0u);
  EXPECT_EQ(gone.matched, 1u);
}

TEST(RegressionTest, SameTypeDetectionsArePairedNearestFirstInAnyOrder) {
  const std::string two_a = Rack("rack-a", 1.0, 1.0, 0.0) + "," + Rack("rack-a", 1.0, -1.0, 0.0);
  const std::string swapped = Rack("rack-a", 1.0, -1.0, 0.0) + "," + Rack("rack-a", 1.0, 1.0, 0.0);
  const RegressReport r =
      CompareReplays(Read(Line("x.log", 0, two_a)), Read(Line("x.log", 0, swapped)), {});
  EXPECT_FALSE(r.Differs()) << Summary(r);
  EXPECT_EQ(r.matched, 2u);
}

TEST(RegressionTest, ScanCountMismatchIsADifference) {
  const std::string golden = Line("x.log", 0) + Line("x.log", 1) + Line("x.log", 2);
  const RegressReport shorter =
      CompareReplays(Read(golden), Read(Line("x.log", 0) + Line("x.log", 1)), {});
  EXPECT_TRUE(shorter.Differs());
  EXPECT_EQ(shorter.scans_compared, 2u);
  EXPECT_EQ(shorter.only_golden, 1u);
  EXPECT_EQ(
      shorter.first_difference,
      "x.log scan 2: in golden, not in the replay (golden has 3 scans of x.log, the replay 2)");
  const RegressReport longer = CompareReplays(Read(golden), Read(golden + Line("x.log", 3)), {});
  EXPECT_EQ(longer.only_replayed, 1u);
  EXPECT_TRUE(Contains(longer.first_difference, "x.log scan 3: in the replay, not in golden"))
      << longer.first_difference;
  // A log the golden file does not have, and one the replay lacks.
  const RegressReport other = CompareReplays(Read(golden), Read(Line("y.log", 0)), {});
  EXPECT_EQ(other.only_golden, 3u);
  EXPECT_EQ(other.only_replayed, 1u);
  EXPECT_EQ(other.scans_differing, 4u);
}

TEST(RegressionTest, LogsAreMatchedByFileNameNotPathAndARepeatedLogByOrder) {
  const std::string golden = Line("build/host/data/x.log", 0, Rack("rack-a", 1.0, 0.0, 0.0)) +
                             Line("build/host/data/x.log", 0, Rack("rack-b", 1.0, 0.0, 0.0));
  const std::string now = Line("/home/robot/x.log", 0, Rack("rack-a", 1.0, 0.0, 0.0)) +
                          Line("/home/robot/x.log", 0, Rack("rack-b", 1.0, 0.0, 0.0));
  const RegressReport r = CompareReplays(Read(golden), Read(now), {});
  EXPECT_FALSE(r.Differs()) << Summary(r);
  EXPECT_EQ(r.matched, 2u);
  // The second run of x.log is x.log#2: swapping the runs is a difference there.
  const std::string swapped = Line("x.log", 0, Rack("rack-b", 1.0, 0.0, 0.0)) +
                              Line("x.log", 0, Rack("rack-a", 1.0, 0.0, 0.0));
  const RegressReport s = CompareReplays(Read(golden), Read(swapped), {});
  EXPECT_EQ(s.scans_differing, 2u);
  EXPECT_TRUE(Contains(s.first_difference, "x.log scan 0: lost rack-a")) << s.first_difference;
}

TEST(RegressionTest, ADifferentStampIsADifference) {
  const RegressReport r =
      CompareReplays(Read("{\"stamp\":1.5,\"source\":\"x.log\",\"scan\":0,\"detections\":[]}"),
                     Read("{\"stamp\":1.6,\"source\":\"x.log\",\"scan\":0,\"detections\":[]}"), {});
  EXPECT_TRUE(r.Differs());
  EXPECT_TRUE(Contains(r.first_difference, "stamp 1.6 s, golden 1.5 s")) << r.first_difference;
}

/// The message ReadReplay throws for `text`, or "" if it reads it.
std::string ReadError(const std::string& text) {
  try {
    Read(text);
  } catch (const ReplayFormatError& e) {
    return e.what();
  }
  return "";
}

TEST(ReplayJsonlTest, ReadsTheFieldsAndSkipsBlankLines) {
  const std::vector<ReplayScan> scans =
      Read("\n" + Line("dir/x.log", 4, Rack("rack-b", 1.5, -0.25, 0.5)));
  ASSERT_EQ(scans.size(), 1u);
  EXPECT_EQ(scans[0].source, "dir/x.log");
  EXPECT_EQ(scans[0].log, "x.log");
  EXPECT_EQ(scans[0].index, 4u);
  EXPECT_EQ(scans[0].line, 2u);
  EXPECT_DOUBLE_EQ(scans[0].stamp, 0.4);
  ASSERT_EQ(scans[0].detections.size(), 1u);
  EXPECT_EQ(scans[0].detections[0].rack, "rack-b");
  EXPECT_EQ(scans[0].detections[0].x, 1.5);
  EXPECT_EQ(scans[0].detections[0].y, -0.25);
  EXPECT_EQ(scans[0].detections[0].yaw, 0.5);
}

TEST(ReplayJsonlTest, MalformedLinesAreErrorsWithFileAndLine) {
  const std::string ok = Line("x.log", 0) + Line("x.log", 1);
  EXPECT_EQ(ReadError(ok), "");
  EXPECT_EQ(
      ReadError(ok + "{\"stamp\":0.2,\"source\":\"x.log\"\n").rfind("golden.jsonl:3: not JSON", 0),
      0u);
  EXPECT_EQ(ReadError(ok + "[1, 2]\n"),
            "golden.jsonl:3: not a JSON object; expected a line of rackdet replay's output");
  EXPECT_EQ(
      ReadError(ok + "{\"stamp\":0.2,\"source\":\"x.log\",\"scan\":2}\n"),
      "golden.jsonl:3: no \"detections\" (an array); expected a line of rackdet replay's output");
  EXPECT_TRUE(Contains(ReadError(Line("x.log", 0, "{\"rack\":\"rack-a\",\"x\":1,\"y\":2}")),
                       "golden.jsonl:1: no \"yaw\""));
  EXPECT_TRUE(
      Contains(ReadError("{\"stamp\":0,\"source\":\"x.log\",\"scan\":-1,\"detections\":[]}"),
               "golden.jsonl:1: \"scan\" is not an integer >= 0"));
  EXPECT_TRUE(
      Contains(ReadError("{\"stamp\":\"0\",\"source\":\"x.log\",\"scan\":0,\"detections\":[]}"),
               "golden.jsonl:1: \"stamp\" is not a number"));
}

// --- the command end to end ----------------------------------------------------------------

const std::string kModels = std::string(RACKDET_SOURCE_DIR) + "/models";

/// A short simulated log (6 scans under rack-a): quick under qemu too.
std::string SmallLog(const fs::path& dir) {
  const std::string log = (dir / "under.scanlog").string();
  const CliResult sim = RunCli({"simulate", "--scenario", "under-rack", "--sensor", "tim571",
                                "--seed", "5", "--scans", "6", "--out", log, "--models", kModels});
  EXPECT_EQ(sim.exit_code, 0) << sim;
  return log;
}

/// `text` with the first detection's x moved by `dx` [m].
std::string MoveFirstX(const std::string& text, double dx) {
  const std::size_t at = text.find("\"x\":");
  if (at == std::string::npos) return text;
  const std::size_t begin = at + 4, end = text.find(',', begin);
  char buf[40];
  std::snprintf(buf, sizeof buf, "%.17g", std::stod(text.substr(begin, end - begin)) + dx);
  return text.substr(0, begin) + buf + text.substr(end);
}

TEST(CliRegressTest, UpdateThenPassThenAMillimetreFails) {
  const fs::path dir = TestDir();
  const std::string log = SmallLog(dir);
  const std::string golden = (dir / "golden.jsonl").string();
  const CliResult update =
      RunCli({"regress", "--golden", golden, "--update", log, "--models", kModels});
  ASSERT_EQ(update.exit_code, 0) << update;
  EXPECT_TRUE(Contains(update.out, "wrote " + golden + ": 6 scans")) << update;
  // The golden file is exactly replay's output, and no temporary is left beside it.
  const CliResult replay = RunCli({"replay", log, "--models", kModels});
  ASSERT_EQ(replay.exit_code, 0) << replay;
  EXPECT_EQ(Slurp(golden), replay.out);
  EXPECT_EQ(std::distance(fs::directory_iterator(dir), fs::directory_iterator()), 2);

  // Detector options as replay's: more threads detect the same.
  const CliResult same =
      RunCli({"regress", "--golden", golden, log, "--models", kModels, "--threads", "2"});
  EXPECT_EQ(same.exit_code, 0) << same;
  EXPECT_TRUE(Contains(same.out, "6 compared, 0 only in golden, 0 only in the replay; 0 differ"))
      << same;
  EXPECT_TRUE(Contains(same.out, "same as golden within 0.1 mm / 0.01 deg")) << same;

  const std::string text = Slurp(golden);
  ASSERT_TRUE(Contains(text, "\"x\":")) << "no detection to move in\n" << text;
  std::ofstream(golden, std::ios::trunc) << MoveFirstX(text, 0.001);
  const CliResult moved = RunCli({"regress", "--golden", golden, log, "--models", kModels});
  EXPECT_EQ(moved.exit_code, 1) << moved;
  EXPECT_TRUE(Contains(moved.out, "1 matched beyond 0.1 mm")) << moved;
  EXPECT_TRUE(Contains(moved.out, "first difference: under.scanlog scan ")) << moved;
  EXPECT_TRUE(Contains(moved.out, "moved 1.0000 mm")) << moved;
  EXPECT_TRUE(Contains(moved.out, "DIFFERS from golden: 1 scan(s) differ")) << moved;
  // A looser tolerance accepts it; --update takes the new output back.
  EXPECT_EQ(RunCli({"regress", "--golden", golden, "--tol-xy-mm", "1.5", log, "--models", kModels})
                .exit_code,
            0);
  const CliResult again =
      RunCli({"regress", "--golden", golden, "--update", log, "--models", kModels});
  EXPECT_EQ(again.exit_code, 0) << again;
  EXPECT_TRUE(Contains(again.out, "DIFFERS from golden")) << again;  // shows what it replaces
  EXPECT_TRUE(Contains(again.out, "updated " + golden + ": 6 scans")) << again;
  EXPECT_EQ(Slurp(golden), replay.out);
}

TEST(CliRegressTest, ComparesTwoReplayFilesFromDifferentDirectories) {
  const fs::path dir = TestDir();
  const std::string log = SmallLog(dir);
  fs::create_directories(dir / "elsewhere");
  const std::string copy = (dir / "elsewhere" / "under.scanlog").string();
  fs::copy_file(log, copy);
  const CliResult a = RunCli({"replay", log, "--models", kModels});
  const CliResult b = RunCli({"replay", copy, "--models", kModels});
  ASSERT_EQ(a.exit_code, 0) << a;
  ASSERT_EQ(b.exit_code, 0) << b;
  std::ofstream(dir / "a.jsonl") << a.out;
  std::ofstream(dir / "b.jsonl") << MoveFirstX(b.out, 0.0);
  const CliResult r = RunCli({"regress", "--golden", (dir / "a.jsonl").string(), "--replayed",
                              (dir / "b.jsonl").string()});
  EXPECT_EQ(r.exit_code, 0) << r;
  EXPECT_TRUE(Contains(r.out, "6 compared")) << r;
  std::ofstream(dir / "b.jsonl", std::ios::trunc) << MoveFirstX(b.out, -0.001);
  EXPECT_EQ(RunCli({"regress", "--golden", (dir / "a.jsonl").string(), "--replayed",
                    (dir / "b.jsonl").string()})
                .exit_code,
            1);
}

TEST(CliRegressTest, BadGoldenFilesAndArgumentsExit2) {
  const fs::path dir = TestDir();
  const std::string golden = (dir / "golden.jsonl").string();
  const std::string replayed = (dir / "replayed.jsonl").string();
  std::ofstream(replayed) << Line("x.log", 0);
  const CliResult missing = RunCli({"regress", "--golden", golden, "--replayed", replayed});
  EXPECT_EQ(missing.exit_code, 2) << missing;
  EXPECT_TRUE(Contains(missing.err, "cannot read --golden " + golden)) << missing;
  std::ofstream(golden) << Line("x.log", 0) << "not json\n";
  const CliResult bad = RunCli({"regress", "--golden", golden, "--replayed", replayed});
  EXPECT_EQ(bad.exit_code, 2) << bad;
  EXPECT_TRUE(Contains(bad.err, "rackdet regress: " + golden + ":2: not JSON")) << bad;
  EXPECT_EQ(bad.out, "");
  const CliResult no_logs = RunCli({"regress", "--golden", golden});
  EXPECT_EQ(no_logs.exit_code, 2) << no_logs;
  EXPECT_TRUE(Contains(no_logs.err, "give the LOGs to replay, or --replayed FILE")) << no_logs;
  const CliResult both = RunCli({"regress", "--golden", golden, "--replayed", replayed, "x.log"});
  EXPECT_EQ(both.exit_code, 2) << both;
  const CliResult detector =
      RunCli({"regress", "--golden", golden, "--replayed", replayed, "--threads", "2"});
  EXPECT_EQ(detector.exit_code, 2) << detector;
  EXPECT_TRUE(Contains(detector.err, "the detector options have no effect")) << detector;
  EXPECT_EQ(RunCli({"regress", "--golden", golden, "--replayed", replayed, "--tol-xy-mm", "-1"})
                .exit_code,
            2);
  // --update replaces a malformed golden file, saying so.
  const CliResult update =
      RunCli({"regress", "--golden", golden, "--replayed", replayed, "--update"});
  EXPECT_EQ(update.exit_code, 0) << update;
  EXPECT_TRUE(Contains(update.err, ":2: not JSON")) << update;
  EXPECT_EQ(Slurp(golden), Line("x.log", 0));
}

}  // namespace
}  // namespace rackdet::cli
