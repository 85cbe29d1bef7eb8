#include "cli/detector_options.h"

#include <sstream>

#include "cli/paths.h"
#include "rackdet/config/config.h"
#include "rackdet/formats/detector_io.h"

namespace rackdet::cli {

std::set<std::string> DetectorOptionNames() {
  return {"config", "models", "racks", "threads", "method", "resolution", "heading-step-deg"};
}

bool ParseLogCommand(ArgParser& args, const Args& argv, const char* usage, std::ostream& out) {
  args.Parse(argv);
  if (args.Has("help")) {
    out << usage;
    return false;
  }
  if (args.positional().empty()) throw UsageError(std::string("no log given\n") + usage);
  return true;
}

DetectorSetup ReadDetectorSetup(const ArgParser& args) {
  DetectorSetup setup;
  setup.models_dir = DefaultModelsDir();
  if (const auto path = args.Get("config")) {
    const DaemonConfig daemon = LoadDaemonConfig(*path);
    setup.models_dir = daemon.detector.models_dir;
    setup.racks = daemon.detector.racks;
    setup.threads = daemon.detector.threads;
    setup.config = MakeDetectorConfig(daemon.detector.stages);
  }
  setup.models_dir = args.Get("models", setup.models_dir);
  if (const auto racks = args.Get("racks")) {
    setup.racks.clear();
    std::stringstream ss(*racks);
    for (std::string r; std::getline(ss, r, ',');) {
      if (!r.empty()) setup.racks.push_back(r);
    }
  }
  setup.threads = static_cast<int>(args.GetInt("threads", setup.threads));
  if (setup.threads < 1 || setup.threads > 64) throw UsageError("--threads must be in 1..64");
  if (const auto m = args.Get("method")) {
    if (!ParseMethod(*m, &setup.config.method)) {
      throw UsageError("--method must be one of haar, f-haar, f-haar-icp, proposed; got '" + *m + "'");
    }
  }
  if (args.Get("resolution")) {
    setup.config.raster.resolution = args.GetDouble("resolution", 0);
    if (!(setup.config.raster.resolution > 0.005 && setup.config.raster.resolution < 0.5)) {
      throw UsageError("--resolution must be in (0.005, 0.5) m");
    }
  }
  if (args.Get("heading-step-deg")) {
    const double deg = args.GetDouble("heading-step-deg", 0);
    if (!(deg > 0.1 && deg <= 30)) throw UsageError("--heading-step-deg must be in (0.1, 30]");
    setup.config.matcher.heading_step = DegToRad(deg);
  }
  return setup;
}

std::unique_ptr<Detector> MakeDetector(const DetectorSetup& setup) {
  return LoadDetector(setup.models_dir, setup.racks, setup.config);
}

}  // namespace rackdet::cli
