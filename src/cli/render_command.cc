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

#include "cli/args.h"
#include "cli/commands.h"
#include "cli/detector_options.h"
#include "cli/paths.h"
#include "rackdet/core/thread_pool.h"
#include "rackdet/eval/svg.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/formats/scan_log.h"

namespace rackdet::cli {
namespace {

constexpr const char* kUsage =
    "usage: rackdet render LOG --scan I --out FILE.svg [options]\n"
    "       rackdet render LOG --all-dir DIR [--every N] [options]\n"
    "\n"
    "Draws a scan (0-based index I in the recording) with its truth racks as SVG: sensor\n"
    "frame, x forward drawn up, y left drawn left. --all-dir writes every N-th scan's\n"
    "picture into DIR as scan_000000.svg, scan_000001.svg, ... (the index in the log).\n"
    "\n"
    "  --scan I       the scan to draw\n"
    "  --out FILE     the SVG file to write (with --scan)\n"
    "  --all-dir DIR  draw a sequence into DIR (created if missing)\n"
    "  --every N      with --all-dir: every N-th scan (default 1)\n"
    "  --models DIR   rack models (*.rack; default: $RACKDET_MODELS_DIR, the source tree's\n"
    "                 models/, or the installed ones)\n"
    "  --extent M     half-width of the view [m] (default: fit the scan and racks)\n"
    "  --size PX      side of the picture [px] (default 800)\n"
    "  --topic T      a ROS bag's LaserScan topic / CARMEN laser type (default: all)\n"
    "  --detect       run the detector and draw its detections (red) and the ROIs the\n"
    "                 cascade judged; with --config/--racks/--method as for replay\n";

struct RenderOptions {
  double half_extent = 0.0;  ///< [m] 0: fit
  int size_px = 800;
};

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
  picture.size_px = options.size_px;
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

std::vector<RackModel> LoadModels(const ArgParser& parser, std::ostream& err) {
  if (const auto dir = parser.Get("models")) return LoadRackModelsDir(*dir);
  const std::string dir = DefaultModelsDir();
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) {
    err << "rackdet render: no rack models at " << dir << " (--models DIR); racks are drawn as frames only\n";
    return {};
  }
  return LoadRackModelsDir(dir);
}

}  // namespace

int RunRender(const Args& args, std::ostream& out, std::ostream& err) {
  std::set<std::string> option_names = {"scan", "out", "all-dir", "every", "models", "extent", "size", "topic"};
  for (const std::string& o : DetectorOptionNames()) option_names.insert(o);
  ArgParser parser(option_names, {"help", "detect"});
  parser.Parse(args);
  if (parser.Has("help")) {
    out << kUsage;
    return 0;
  }
  if (parser.positional().size() != 1) {
    throw UsageError("expected exactly one LOG, got " + std::to_string(parser.positional().size()) + "\n" +
                     kUsage);
  }
  const bool one = parser.Has("scan"), all = parser.Has("all-dir");
  if (one == all) throw UsageError("give either --scan I (with --out FILE) or --all-dir DIR\n" + std::string(kUsage));
  if (one && !parser.Has("out")) throw UsageError("--scan needs --out FILE.svg");
  if (all && parser.Has("out")) throw UsageError("--out goes with --scan; --all-dir names its own files");
  if (one && parser.Has("every")) throw UsageError("--every goes with --all-dir");
  const long wanted = parser.GetInt("scan", 0);
  if (wanted < 0) throw UsageError("--scan must be >= 0");
  const long every = parser.GetInt("every", 1);
  if (every < 1) throw UsageError("--every must be >= 1");
  RenderOptions options;
  options.half_extent = parser.GetDouble("extent", 0.0);
  if (!(options.half_extent >= 0.0) || !std::isfinite(options.half_extent)) {
    throw UsageError("--extent must be a distance >= 0 (0: fit)");
  }
  const long size = parser.GetInt("size", 800);
  if (size < 200 || size > 10000) throw UsageError("--size must be 200 .. 10000 px");
  options.size_px = static_cast<int>(size);

  const std::string log = parser.positional()[0];
  const std::vector<RackModel> models = LoadModels(parser, err);
  auto source = OpenAnyScanSource(log, parser.Get("topic", ""));
  MissingModels missing;
  std::unique_ptr<Detector> detector;
  std::unique_ptr<ThreadPool> pool;
  if (parser.Has("detect")) {
    const DetectorSetup setup = ReadDetectorSetup(parser);
    detector = MakeDetector(setup);
    pool = std::make_unique<ThreadPool>(setup.threads);
  }

  std::string dir;
  if (all) {
    dir = *parser.Get("all-dir");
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
    const ScanPicture picture = BuildScanPicture(*rec, i, log, models, options, &missing, result ? &*result : nullptr);
    if (one) {
      WriteSvgFile(*parser.Get("out"), RenderScanSvg(picture));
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
    out << "wrote " << *parser.Get("out") << "\n";
  } else {
    out << "wrote " << written << " pictures to " << dir << "\n";
  }
  return 0;
}

}  // namespace rackdet::cli
