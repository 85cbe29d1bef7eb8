#include "cli/detector_options.h"

#include <algorithm>
#include <iterator>
#include <sstream>
#include <utility>
#include <variant>

#include "cli/paths.h"
#include "rackdet/config/config.h"
#include "rackdet/config/detector_params.h"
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

DetectorSetup MakeDetectorSetup(const DetectorFlags& flags) {
  DetectorSetup setup;
  setup.models_dir = DefaultModelsDir();
  if (flags.config) {
    std::set<std::string> keys;
    const DaemonConfig file = LoadDaemonConfig(*flags.config, &keys);
    if (keys.count("detector.models_dir")) setup.models_dir = file.detector.models_dir;
    if (keys.count("detector.racks")) setup.racks = file.detector.racks;
    if (keys.count("detector.threads")) setup.threads = file.detector.threads;
    setup.config = file.detector.config;
  }
  if (flags.models) setup.models_dir = *flags.models;
  if (flags.racks) {
    setup.racks.clear();
    std::stringstream ss(*flags.racks);
    for (std::string r; std::getline(ss, r, ',');) {
      if (!r.empty()) setup.racks.push_back(r);
    }
    if (const std::string why = CheckRackNames(setup.racks); !why.empty()) {
      throw UsageError("--racks: " + why);
    }
  }
  if (flags.threads) {
    if (const std::string why = CheckDetectorThreads(*flags.threads); !why.empty()) {
      throw UsageError("--threads: " + why);
    }
    setup.threads = static_cast<int>(*flags.threads);
  }
  // The flags that set a [detector] parameter, through the same checks as the file's keys.
  const std::pair<const char*, const char*> params[] = {
      {"--method", "detector.method"},
      {"--resolution", "detector.raster.resolution"},
      {"--heading-step-deg", "detector.matcher.heading_step_deg"}};
  const ParamValue values[] = {
      flags.method ? ParamValue(*flags.method) : ParamValue(),
      flags.resolution ? ParamValue(*flags.resolution) : ParamValue(),
      flags.heading_step_deg ? ParamValue(*flags.heading_step_deg) : ParamValue()};
  std::vector<std::pair<const char*, const DetectorParam*>> given;
  for (std::size_t i = 0; i < std::size(params); ++i) {
    if (std::holds_alternative<std::monostate>(values[i])) continue;
    const DetectorParam* p = FindDetectorParam(params[i].second);
    if (const std::string why = SetDetectorParam(*p, values[i], &setup.config); !why.empty()) {
      throw UsageError(std::string(params[i].first) + ": " + why);
    }
    given.emplace_back(params[i].first, p);
  }
  if (const auto conflict = CheckDetectorConfig(setup.config)) {
    // The file's values agree with each other, so a flag is involved.
    std::string flag = "the detector options";
    for (const auto& [name, p] : given) {
      if (std::find(conflict->params.begin(), conflict->params.end(), p) !=
          conflict->params.end()) {
        flag = name;
        break;
      }
    }
    throw UsageError(flag + ": " + conflict->reason);
  }
  return setup;
}

DetectorSetup ReadDetectorSetup(const ArgParser& args) {
  DetectorFlags flags;
  flags.config = args.Get("config");
  flags.models = args.Get("models");
  flags.racks = args.Get("racks");
  if (args.Get("threads")) flags.threads = args.GetInt("threads", 0);
  flags.method = args.Get("method");
  if (args.Get("resolution")) flags.resolution = args.GetDouble("resolution", 0);
  if (args.Get("heading-step-deg")) flags.heading_step_deg = args.GetDouble("heading-step-deg", 0);
  return MakeDetectorSetup(flags);
}

std::unique_ptr<Detector> MakeDetector(const DetectorSetup& setup) {
  return LoadDetector(setup.models_dir, setup.racks, setup.config);
}

}  // namespace rackdet::cli
