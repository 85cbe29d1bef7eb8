// rackdet regress --golden FILE LOG... : replays the logs and compares the detections with a
// stored replay (cli/regression.h says how scans and detections are matched). Exit 0: the
// same within the tolerances; 1: differences (or a failure running the detector); 2: a usage
// error, or a golden or replay file that cannot be read or is not a replay.
#include <unistd.h>

#include <cerrno>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <ostream>
#include <sstream>

#include "cli/commands.h"
#include "cli/detector_options.h"
#include "cli/options.h"
#include "cli/regression.h"
#include "cli/replay_jsonl.h"

namespace rackdet::cli {

namespace {

struct RegressOptions {
  std::string golden;
  std::optional<std::string> replayed;  ///< compare this replay output instead of running
  bool update = false;
  RegressTolerance tolerance;
  std::vector<std::string> logs;
  std::string topic;  ///< empty: every sensor
  std::string odom_topic = "/odom";  ///< a bag's nav_msgs/Odometry topic; empty: none
  DetectorFlags detector;
};

void AddOptions(CLI::App& app, RegressOptions* o) {
  app.footer(
      "Runs the detector over the logs as `rackdet replay` does and compares each scan's\n"
      "detections with the golden file (an earlier replay of the same logs): scans are matched\n"
      "by the log's file name and the scan index, detections by rack type and nearest pose.\n"
      "Prints a summary; exits 0 if they agree within the tolerances, 1 if they differ, 2 for a\n"
      "usage error or an unreadable golden file. --update writes the golden file instead.");
  app.add_option("LOG", o->logs, "the recordings, as given when the golden file was made");
  app.add_option("--golden", o->golden, "the stored replay output (JSON Lines)")
      ->type_name("FILE")
      ->required();
  app.add_flag("--update", o->update,
               "write the replay to the golden file (after showing what changed, if it exists)");
  AddNumber(app, "--tol-xy-mm", &o->tolerance.xy_mm, "position difference allowed [mm]")
      ->type_name("MM")
      ->check(AtLeast(0));
  AddNumber(app, "--tol-yaw-deg", &o->tolerance.yaw_deg, "yaw difference allowed [deg]")
      ->type_name("DEG")
      ->check(AtLeast(0));
  CLI::Option* replayed =
      app.add_option("--replayed", o->replayed,
                     "compare this replay output (e.g. another machine's `rackdet replay`) "
                     "instead of running the detector")
          ->type_name("FILE");
  CLI::Option* topic = app.add_option(
      "--topic", o->topic, "a ROS bag's LaserScan topic / CARMEN laser type (default: all)");
  topic->type_name("T");
  replayed->excludes(topic);
  replayed->excludes(AddOdomTopicOption(app, &o->odom_topic));
  AddDetectorOptions(app, &o->detector);
}

bool AnyDetectorFlag(const DetectorFlags& f) {
  return f.config || f.models || f.racks || f.threads || f.method || f.resolution ||
         f.heading_step_deg;
}

/// The file's replay lines; a missing or malformed file is a UsageError (exit 2).
std::vector<ReplayScan> ReadReplayFile(const std::string& path, const std::string& what) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw UsageError("cannot read " + what + " " + path + ": " + std::strerror(errno));
  try {
    return ReadReplay(in, path);
  } catch (const ReplayFormatError& e) {
    throw UsageError(e.what());
  }
}

/// Writes beside `path` and renames over it, so that an interrupted update leaves the old
/// golden file whole.
void WriteFileAtomically(const std::string& path, const std::string& text) {
  const std::string temp = path + ".tmp." + std::to_string(::getpid());
  {
    std::ofstream f(temp, std::ios::binary | std::ios::trunc);
    f << text;
    f.close();
    if (!f) {
      std::remove(temp.c_str());
      throw std::runtime_error("cannot write " + temp);
    }
  }
  if (std::rename(temp.c_str(), path.c_str()) != 0) {
    const std::string why = std::strerror(errno);
    std::remove(temp.c_str());
    throw std::runtime_error("cannot rename " + temp + " to " + path + ": " + why);
  }
}

/// The new replay's text: the --replayed file as it is, or the detector's output.
std::string NewReplay(const RegressOptions& o, std::ostream& err) {
  if (o.replayed) {
    std::ifstream in(*o.replayed, std::ios::binary);
    if (!in) {
      throw UsageError("cannot read --replayed " + *o.replayed + ": " + std::strerror(errno));
    }
    std::ostringstream text;
    text << in.rdbuf();
    return text.str();
  }
  std::ostringstream text;
  const std::uint64_t skipped = WriteReplay(o.logs, o.topic, o.odom_topic, o.detector, text);
  if (skipped > 0) err << "rackdet regress: " << skipped << " malformed record(s) skipped\n";
  return text.str();
}

void CheckArguments(const RegressOptions& o) {
  if (o.replayed && !o.logs.empty()) {
    throw UsageError("--replayed compares two files: give no LOG");
  }
  if (o.replayed && AnyDetectorFlag(o.detector)) {
    throw UsageError("--replayed compares two files: the detector options have no effect");
  }
  if (!o.replayed && o.logs.empty()) {
    throw UsageError("give the LOGs to replay, or --replayed FILE");
  }
}

/// The golden file's scans. With --update, a missing file is nullopt and a malformed one is
/// reported and then replaced; without, both are a UsageError.
std::optional<std::vector<ReplayScan>> LoadGolden(const RegressOptions& o, std::ostream& err) {
  if (o.update && !std::filesystem::exists(o.golden)) return std::nullopt;
  try {
    return ReadReplayFile(o.golden, "--golden");
  } catch (const UsageError& e) {
    if (!o.update) throw;
    err << "rackdet regress: " << e.what() << "; --update replaces it\n";
    return std::nullopt;
  }
}

int Regress(const RegressOptions& o, std::ostream& out, std::ostream& err) {
  CheckArguments(o);
  const std::string text = NewReplay(o, err);
  std::istringstream lines(text);
  std::vector<ReplayScan> replayed;
  try {
    replayed = ReadReplay(lines, o.replayed ? *o.replayed : "the replay");
  } catch (const ReplayFormatError& e) {
    throw UsageError(e.what());
  }
  const std::optional<std::vector<ReplayScan>> golden = LoadGolden(o, err);
  bool differs = false;
  if (golden) {
    out << "golden " << o.golden << ": " << golden->size() << " scans; replay"
        << (o.replayed ? " " + *o.replayed : " of " + std::to_string(o.logs.size()) + " log(s)")
        << ": " << replayed.size() << " scans\n";
    const RegressReport report = CompareReplays(*golden, replayed, o.tolerance);
    PrintRegressReport(report, o.tolerance, out);
    differs = report.Differs();
  }
  if (!o.update) return differs ? 1 : 0;
  WriteFileAtomically(o.golden, text);
  out << (golden ? "updated " : "wrote ") << o.golden << ": " << replayed.size() << " scans\n";
  return 0;
}

}  // namespace

Run AddRegress(CLI::App& app) {
  auto o = std::make_shared<RegressOptions>();
  AddOptions(app, o.get());
  return [o](const Args&, std::ostream& out, std::ostream& err) { return Regress(*o, out, err); };
}

}  // namespace rackdet::cli
