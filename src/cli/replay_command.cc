// rackdet replay LOG... : the detector over recorded scans, one JSON object per scan in
// input order (the format is described in cli/replay_jsonl.h).
#include <cstdint>
#include <memory>
#include <ostream>

#include "cli/commands.h"
#include "cli/detector_options.h"
#include "cli/options.h"
#include "cli/replay_jsonl.h"

namespace rackdet::cli {

namespace {

struct ReplayOptions {
  std::vector<std::string> logs;
  std::string topic;  ///< empty: every sensor
  std::string odom_topic = "/odom";  ///< a bag's nav_msgs/Odometry topic; empty: none
  DetectorFlags detector;
  ReplayTracking tracking;
  std::string mounting;  ///< "X,Y,YAW"; empty: the log's
  std::string prior;     ///< "X,Y,YAW"; empty: none
};

void AddOptions(CLI::App& app, ReplayOptions* o) {
  app.footer(
      "Runs the detector over each scan of each log (native scan log, ROS bag, CARMEN log)\n"
      "and prints one JSON object per scan, in input order, to standard output.");
  app.add_option("LOG", o->logs, "the recordings")->required();
  app.add_option("--topic", o->topic,
                 "a ROS bag's LaserScan topic / CARMEN laser type (default: all)")
      ->type_name("T");
  AddOdomTopicOption(app, &o->odom_topic);
  app.add_flag("--track", o->tracking.enabled,
               "track the racks through the log (with its odometry) and print a \"tracks\" "
               "array on each scan");
  app.add_option("--target", o->tracking.target,
                 "with --track: track this rack type alone, as the daemon's set_target does")
      ->type_name("RACK");
  app.add_option("--prior", o->prior,
                 "with --target: the rack's pose T_sensor_rack at each log's first scan, as "
                 "set_target's prior (radius 0.5 m, yaw window 0.35 rad)")
      ->type_name("X,Y,YAW");
  app.add_option("--mounting", o->mounting,
                 "T_base_sensor as X,Y,YAW [m, m, rad] for --track (default: the log's "
                 "mounting line, else 0,0,0)")
      ->type_name("X,Y,YAW");
  AddDetectorOptions(app, &o->detector);
}

int Replay(const ReplayOptions& o, std::ostream& out, std::ostream& err) {
  ReplayTracking tracking = o.tracking;
  if (!o.mounting.empty()) tracking.mounting = ParseMounting(o.mounting, "--mounting");
  if (!o.prior.empty()) {
    if (!tracking.enabled || tracking.target.empty())
      throw UsageError("--prior: needs --track and --target");
    tracking.prior = ParseMounting(o.prior, "--prior");
  }
  const std::uint64_t skipped = WriteReplay(o.logs, o.topic, o.odom_topic, o.detector, tracking, out);
  if (skipped > 0) err << "rackdet replay: " << skipped << " malformed record(s) skipped\n";
  return 0;
}

}  // namespace

Run AddReplay(CLI::App& app) {
  auto o = std::make_shared<ReplayOptions>();
  AddOptions(app, o.get());
  return [o](const Args&, std::ostream& out, std::ostream& err) { return Replay(*o, out, err); };
}

}  // namespace rackdet::cli
