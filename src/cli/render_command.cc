// rackdet render: one scan (or every N-th) of a recording as an SVG picture with its truth.
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <ostream>
#include <set>
#include <string>
#include <system_error>
#include <vector>

#include "cli/commands.h"
#include "cli/detector_options.h"
#include "cli/options.h"
#include "cli/paths.h"
#include "rackdet/core/thread_pool.h"
#include "rackdet/eval/svg.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/formats/scan_log.h"

namespace rackdet::cli {
namespace {

struct RenderOptions {
  std::string log;
  std::optional<long> scan;  ///< the one scan to draw (with out_path)
  std::optional<std::string> out_path;
  std::optional<std::string> all_dir;  ///< or every `every`-th scan into this directory
  long every = 1;
  double half_extent = 0.0;  ///< [m] 0: fit
  long size_px = 800;
  std::string topic;  ///< empty: every sensor
  std::string odom_topic = "/odom";  ///< a bag's nav_msgs/Odometry topic; empty: none
  bool detect = false;
  DetectorFlags detector;  ///< --models also names the models drawn
};

void AddOptions(CLI::App& app, RenderOptions* o) {
  app.footer(
      "rackdet render LOG --scan I --out FILE.svg [OPTIONS]\n"
      "rackdet render LOG --all-dir DIR [--every N] [OPTIONS]\n"
      "Draws a scan (0-based index I in the recording) with its truth racks as SVG: sensor\n"
      "frame, x forward drawn up, y left drawn left. --all-dir writes every N-th scan's\n"
      "picture into DIR as scan_000000.svg, scan_000001.svg, ... (the index in the log).");
  app.add_option("LOG", o->log, "the recording")->required();
  CLI::Option* scan =
      AddNumber(app, "--scan", &o->scan, "the scan to draw")->type_name("I")->check(AtLeast(0));
  CLI::Option* out = app.add_option("--out", o->out_path, "the SVG file to write (with --scan)")
                         ->type_name("FILE");
  CLI::Option* all_dir =
      app.add_option("--all-dir", o->all_dir, "draw a sequence into DIR (created if missing)")
          ->type_name("DIR");
  CLI::Option* every = AddNumber(app, "--every", &o->every, "with --all-dir: every N-th scan")
                           ->type_name("N")
                           ->check(AtLeast(1));
  scan->needs(out)->excludes(all_dir);
  out->excludes(all_dir);
  every->excludes(scan);
  AddNumber(app, "--extent", &o->half_extent,
            "half-width of the view [m], 0: fit the scan and racks")
      ->type_name("M")
      ->check(AtLeast(0));
  AddNumber(app, "--size", &o->size_px, "side of the picture [px]")
      ->type_name("PX")
      ->check(InRange(200, 10000));
  app.add_option("--topic", o->topic,
                 "a ROS bag's LaserScan topic / CARMEN laser type (default: all)")
      ->type_name("T");
  AddOdomTopicOption(app, &o->odom_topic);
  app.add_flag("--detect", o->detect,
               "run the detector and draw its detections (red) and the ROIs the cascade judged");
  AddDetectorOptions(app, &o->detector);
}

/// Truth rack types without a model, reported once at the end.
using MissingModels = std::set<std::string>;

/// The picture of one record, with the detector's output when `result` is given.
ScanPicture BuildScanPicture(const LogRecord& rec, std::uint64_t index, const std::string& log_name,
                             const std::vector<RackModel>& models, const RenderOptions& options,
                             MissingModels* missing, const DetectionResult* result = nullptr) {
  ScanPicture picture;
  char stamp[48];
  std::snprintf(stamp, sizeof(stamp), "%.3f", rec.scan.stamp);
  picture.title = std::filesystem::path(log_name).filename().string() + "  scan " + std::to_string(index) +
                  "  t=" + stamp + " s  " + rec.sensor;
  picture.points = ScanToPoints(rec.scan);
  picture.half_extent_m = options.half_extent;
  picture.size_px = static_cast<int>(options.size_px);
  if (!rec.scan.ranges.empty()) {
    const double a0 = rec.scan.angle_min;
    const double a1 = rec.scan.Angle(rec.scan.ranges.size() - 1);
    picture.fov_min = std::min(a0, a1);
    picture.fov_max = std::max(a0, a1);
  }
  for (const TruthRack& t : rec.truth) {
    const RackModel* model = FindRackModel(models, t.rack);
    if (model == nullptr) missing->insert(t.rack);
    picture.truth.push_back({model, t.T_sensor_rack, t.rack});
  }
  if (result) {
    for (const Detection& d : result->detections) {
      char label[96];
      std::snprintf(label, sizeof label, "%s score %.2f fit %.1f mm", d.rack.c_str(), d.score, 1000 * d.fit_error);
      picture.detections.push_back({FindRackModel(models, d.rack), d.T_sensor_rack, label});
    }
    // The ROIs the cascade rejected, as their origins: where the 1st classifier looked.
    for (const RoiOutcome& roi : result->rois) {
      if (!roi.accepted) picture.extra_points.push_back({roi.T_sensor_rack.x, roi.T_sensor_rack.y});
    }
    picture.extra_points_label = "ROIs rejected by the cascade";
  }
  return picture;
}

std::vector<RackModel> LoadModels(const std::optional<std::string>& models_dir, std::ostream& err) {
  if (models_dir) return LoadRackModelsDir(*models_dir);
  const std::string dir = DefaultModelsDir();
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    err << "rackdet render: no rack models at " << dir << " (--models DIR); racks are drawn as frames only\n";
    return {};
  }
  return LoadRackModelsDir(dir);
}

int Render(const RenderOptions& o, std::ostream& out, std::ostream& err) {
  // --scan needs --out and excludes --all-dir (the options say so); one of them is needed.
  const bool one = o.scan.has_value(), all = o.all_dir.has_value();
  if (!one && !all) throw UsageError("give either --scan I (with --out FILE) or --all-dir DIR");
  const long wanted = o.scan.value_or(0);
  const long every = o.every;

  const std::string& log = o.log;
  const std::vector<RackModel> models = LoadModels(o.detector.models, err);
  auto source = OpenAnyScanSource(log, o.topic, o.odom_topic);
  MissingModels missing;
  std::unique_ptr<Detector> detector;
  std::unique_ptr<ThreadPool> pool;
  if (o.detect) {
    const DetectorSetup setup = MakeDetectorSetup(o.detector);
    detector = MakeDetector(setup);
    pool = std::make_unique<ThreadPool>(setup.threads);
  }

  std::string dir;
  if (all) {
    dir = *o.all_dir;
    std::error_code ec;
    std::filesystem::create_directories(dir, ec);
    if (ec) throw std::runtime_error(dir + ": cannot create: " + ec.message());
  }
  std::uint64_t index = 0, written = 0;
  bool found = false;
  while (auto rec = source->Next()) {
    const std::uint64_t i = index++;
    if (one && i != static_cast<std::uint64_t>(wanted)) continue;
    if (all && i % static_cast<std::uint64_t>(every) != 0) continue;
    std::optional<DetectionResult> result;
    if (detector) result = detector->Detect(rec->scan, *pool);
    const ScanPicture picture =
        BuildScanPicture(*rec, i, log, models, o, &missing, result ? &*result : nullptr);
    if (one) {
      WriteSvgFile(*o.out_path, RenderScanSvg(picture));
      found = true;
      break;  // the rest of the log is not read
    }
    char name[32];
    std::snprintf(name, sizeof(name), "scan_%06llu.svg", static_cast<unsigned long long>(i));
    WriteSvgFile((std::filesystem::path(dir) / name).string(), RenderScanSvg(picture));
    ++written;
  }
  for (const std::string& rack : missing) {
    err << "rackdet render: no model for rack type '" << rack << "'; drawn as a frame only\n";
  }
  if (one) {
    if (!found) {
      err << "rackdet render: " << log << " has " << index << " scans; there is no scan " << wanted
          << " (0-based)\n";
      return 1;
    }
    out << "wrote " << *o.out_path << "\n";
  } else {
    out << "wrote " << written << " pictures to " << dir << "\n";
  }
  return 0;
}

}  // namespace

Run AddRender(CLI::App& app) {
  auto o = std::make_shared<RenderOptions>();
  AddOptions(app, o.get());
  return [o](const Args&, std::ostream& out, std::ostream& err) { return Render(*o, out, err); };
}

}  // namespace rackdet::cli
