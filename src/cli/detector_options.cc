#include "cli/detector_options.h"

#include <algorithm>
#include <iterator>
#include <sstream>
#include <string>
#include <utility>
#include <variant>

#include "cli/paths.h"
#include "rackdet/config/config.h"
#include "rackdet/config/detector_params.h"
#include "rackdet/formats/detector_io.h"

namespace rackdet::cli {

void AddDetectorOptions(CLI::App& app, DetectorFlags* flags) {
  const std::string group = "Detector (over the [detector] section of --config, if given)";
  const DetectorConfig defaults;
  const auto with_default = [](const std::string& help, const std::string& value) {
    return help + " (default " + value + ")";
  };
  // The limits are the file keys' (detector_params.h), shown in the help and checked on
  // parsing; MakeDetectorSetup checks them again for callers that fill DetectorFlags.
  const auto limits = [](const char* key) {
    const DetectorParam& p = *FindDetectorParam(key);
    return Between(p.min, p.max, !p.min_open, true);
  };
  std::vector<std::string> methods;
  for (DetectionMethod m : {DetectionMethod::kProposed, DetectionMethod::kFHaarSingleIcp,
                            DetectionMethod::kFHaar, DetectionMethod::kTraditionalHaar}) {
    methods.push_back(MethodName(m));
  }
  app.add_option("--config", flags->config,
                 "a rackdetd configuration whose [detector] section is used")
      ->type_name("FILE")
      ->group(group);
  app.add_option("--models", flags->models, kModelsDirHelp)->type_name("DIR")->group(group);
  app.add_option("--racks", flags->racks,
                 "comma-separated rack types (default: every one in the models)")
      ->type_name("a,b")
      ->group(group);
  AddNumber(app, "--threads", &flags->threads,
            with_default("detector threads", std::to_string(DetectorSetup{}.threads)))
      ->type_name("N")
      ->check(InRange(1, kMaxDetectorThreads))
      ->group(group);
  app.add_option("--method", flags->method,
                 with_default("the detection method", MethodName(defaults.method)))
      ->type_name("M")
      ->check(CLI::IsMember(methods))
      ->group(group);
  AddNumber(app, "--resolution", &flags->resolution,
            with_default("raster cell size [m]", FormatNumber(defaults.raster.resolution)))
      ->type_name("M")
      ->check(limits("detector.raster.resolution"))
      ->group(group);
  AddNumber(app, "--heading-step-deg", &flags->heading_step_deg,
            with_default("the 1st classifier's heading step [deg]",
                         FormatNumber(RadToDeg(defaults.matcher.heading_step))))
      ->type_name("D")
      ->check(limits("detector.matcher.heading_step_deg"))
      ->group(group);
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

std::unique_ptr<Detector> MakeDetector(const DetectorSetup& setup) {
  return LoadDetector(setup.models_dir, setup.racks, setup.config);
}

}  // namespace rackdet::cli
