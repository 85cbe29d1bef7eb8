// rackdet convert IN OUT.scanlog [--topic T] [--odom-topic TOPIC]: any recording to the
// native scan log, with its odometry (`odom` lines) and its mounting line when it has one.
#include <cstdio>
#include <memory>
#include <ostream>
#include <string>

#include "cli/commands.h"
#include "cli/options.h"
#include "rackdet/formats/scan_log.h"

namespace rackdet::cli {
namespace {

struct ConvertOptions {
  std::string in_path, out_path;
  std::string topic;  ///< empty: IN must have one sensor
  std::string odom_topic = "/odom";  ///< a bag's nav_msgs/Odometry topic; empty: none
};

void AddOptions(CLI::App& app, ConvertOptions* o) {
  app.add_option("IN", o->in_path,
                 "a rackdet scan log, a ROS 1 bag or a CARMEN log (told by content, plain or gzip)")
      ->required();
  app.add_option("OUT", o->out_path,
                 "the native scan log to write, gzip-compressed when it ends in .gz")
      ->required()
      ->type_name("OUT.scanlog");
  app.add_option("--topic", o->topic,
                 "the LaserScan topic of a bag (or the CARMEN record type, e.g. FLASER); required "
                 "when IN has several sensors")
      ->type_name("T");
  AddOdomTopicOption(app, &o->odom_topic);
}

std::string Names(const std::vector<SensorSpec>& sensors) {
  std::string s;
  for (const auto& spec : sensors) s += (s.empty() ? "" : ", ") + spec.name;
  return s;
}

bool SameGeometry(const Scan& scan, const SensorSpec& spec) {
  return static_cast<int>(scan.ranges.size()) == spec.beam_count &&
         scan.angle_min == spec.angle_min && scan.angle_increment == spec.angle_increment &&
         scan.range_min == spec.range_min && scan.range_max == spec.range_max;
}

int Convert(const ConvertOptions& o, std::ostream& out, std::ostream& err) {
  const std::string& in_path = o.in_path;
  const std::string& out_path = o.out_path;
  const std::string& topic = o.topic;

  auto source = OpenAnyScanSource(in_path, topic, o.odom_topic);
  const std::optional<Pose2> mounting = source->mounting();  // known before the first scan
  if (topic.empty() && source->sensors().size() > 1) {
    throw UsageError(in_path + " has " + std::to_string(source->sensors().size()) +
                     " sensors (" + Names(source->sensors()) + "); choose one with --topic");
  }
  std::optional<LogRecord> rec = source->Next();
  if (!rec) {
    err << "rackdet convert: " << in_path << " holds no scans (" << source->skipped()
        << " records skipped)\n";
    return 1;
  }
  // The native format has one sensor: the first scan's sensor, with its geometry.
  SensorSpec spec;
  for (const auto& s : source->sensors()) {
    if (s.name == rec->sensor) spec = s;
  }
  spec.name = rec->sensor.empty() ? spec.name : rec->sensor;
  spec.angle_min = rec->scan.angle_min;
  spec.angle_increment = rec->scan.angle_increment;
  spec.beam_count = static_cast<int>(rec->scan.ranges.size());
  spec.range_min = rec->scan.range_min;
  spec.range_max = rec->scan.range_max;
  // Native sensor names are one word.
  std::string name = spec.name;
  for (char& c : name) {
    if (c == ' ' || c == '\t') c = '_';
  }
  spec.name = name.empty() ? "sensor" : name;

  std::uint64_t written = 0, dropped = 0, odometry = 0;
  {
    const auto made = mounting ? std::make_unique<ScanLogWriter>(out_path, spec, *mounting)
                               : std::make_unique<ScanLogWriter>(out_path, spec);
    ScanLogWriter& writer = *made;
    writer.WriteComment("converted by rackdet convert from " + in_path +
                        (rec->sensor.empty() ? "" : " (" + rec->sensor + ")"));
    const std::string sensor = rec->sensor;
    for (; rec; rec = source->Next()) {
      // The odometry before a scan is written whether the scan is kept or not: it is the
      // robot's motion, whichever sensor's scan it came with.
      for (const OdomSample& odom : rec->odom) writer.WriteOdometry(odom);
      odometry += rec->odom.size();
      if (rec->sensor != sensor) {
        if (!topic.empty()) continue;
        writer.Close();
        std::remove(out_path.c_str());
        throw UsageError(in_path + " has several sensors (" + Names(source->sensors()) +
                         "); choose one with --topic");
      }
      if (!SameGeometry(rec->scan, spec)) {
        ++dropped;  // the native format fixes the geometry in its sensor line
        continue;
      }
      writer.Write(rec->scan, rec->truth);
      ++written;
    }
    writer.Close();
  }
  out << "converted " << written << " scans of " << spec.name << " from " << in_path
      << " to " << out_path;
  if (odometry > 0) out << " with " << odometry << " odometry samples";
  if (mounting) out << (odometry > 0 ? " and" : " with") << " its mounting line";
  if (source->skipped() > 0) out << "; " << source->skipped() << " malformed records skipped";
  if (dropped > 0) out << "; " << dropped << " scans with another geometry dropped";
  out << "\n";
  return 0;
}

}  // namespace

Run AddConvert(CLI::App& app) {
  auto o = std::make_shared<ConvertOptions>();
  AddOptions(app, o.get());
  return [o](const Args&, std::ostream& out, std::ostream& err) { return Convert(*o, out, err); };
}

}  // namespace rackdet::cli
