// rackdet replay LOG... : the detector over recorded scans, one JSON object per scan in
// input order (the contract other tools are written against):
//   {"stamp": s, "detections": [{"rack": "rack-a", "x": m, "y": m, "yaw": rad, "score": n, ...}]}
// Poses are T_sensor_rack, in the sensor frame (the frame of the logs' truth lines).
#include <iostream>
#include <memory>
#include <ostream>

#include "cli/commands.h"
#include "cli/detector_options.h"
#include "rackdet/core/thread_pool.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/protocol/json.h"
#include "rackdet/protocol/protocol.h"

namespace rackdet::cli {

namespace {

struct ReplayOptions {
  std::vector<std::string> logs;
  std::string topic;  ///< empty: every sensor
  DetectorFlags detector;
};

void AddOptions(CLI::App& app, ReplayOptions* o) {
  app.footer(
      "Runs the detector over each scan of each log (native scan log, ROS bag, CARMEN log)\n"
      "and prints one JSON object per scan, in input order, to standard output.");
  app.add_option("LOG", o->logs, "the recordings")->required();
  app.add_option("--topic", o->topic,
                 "a ROS bag's LaserScan topic / CARMEN laser type (default: all)")
      ->type_name("T");
  AddDetectorOptions(app, &o->detector);
}

void WriteScanJson(daemon::JsonWriter& w, const std::string& source, std::size_t index,
                   const LogRecord& rec, const DetectionResult& result) {
  w.BeginObject();
  w.Key("stamp").Number(rec.scan.stamp);
  w.Key("source").String(source);
  w.Key("scan").Uint(index);
  w.Key("detections").BeginArray();
  for (const Detection& d : result.detections) {
    w.BeginObject();
    daemon::WriteSensorFrameFields(w, d);
    w.EndObject();
  }
  w.EndArray();
  w.EndObject();
}

int Replay(const ReplayOptions& o, std::ostream& out, std::ostream& err) {
  const DetectorSetup setup = MakeDetectorSetup(o.detector);
  const auto detector = MakeDetector(setup);
  ThreadPool pool(setup.threads);
  const std::string& topic = o.topic;
  std::uint64_t skipped = 0;
  DetectionResult result;  // reused: Detect allocates nothing once it has grown
  for (const std::string& path : o.logs) {
    const auto source = OpenAnyScanSource(path, topic);
    std::size_t index = 0;
    while (auto rec = source->Next()) {
      detector->Detect(rec->scan, pool, {}, &result);
      daemon::JsonWriter w;
      WriteScanJson(w, path, index++, *rec, result);
      out << w.str() << '\n';
    }
    skipped += source->skipped();
  }
  out.flush();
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
