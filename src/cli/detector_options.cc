#include "cli/detector_options.h"

#include <sstream>

#include "cli/paths.h"
#include "rackdet/config/config.h"
#include "rackdet/formats/detector_io.h"

namespace rackdet::cli {

void AddDetectorOptions(CLI::App& app, DetectorFlags* flags) {
  const std::string group = "Detector (over the [detector] section of --config, if given)";
  const DetectorConfig defaults;
  const auto with_default = [](const std::string& help, const std::string& value) {
    return help + " (default " + value + ")";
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
      ->check(InRange(1, 64))
      ->group(group);
  app.add_option("--method", flags->method,
                 with_default("the detection method", MethodName(defaults.method)))
      ->type_name("M")
      ->check(CLI::IsMember(methods))
      ->group(group);
  AddNumber(app, "--resolution", &flags->resolution,
            with_default("raster cell size [m]", FormatNumber(defaults.raster.resolution)))
      ->type_name("M")
      ->check(Between(0.005, 0.5, false, false))
      ->group(group);
  AddNumber(app, "--heading-step-deg", &flags->heading_step_deg,
            with_default("the 1st classifier's heading step [deg]",
                         FormatNumber(RadToDeg(defaults.matcher.heading_step))))
      ->type_name("D")
      ->check(Between(0.1, 30, false, true))
      ->group(group);
}

DetectorSetup ReadDetectorSetup(const DetectorFlags& flags) {
  DetectorSetup setup;
  setup.models_dir = DefaultModelsDir();
  if (const auto& path = flags.config) {
    const DaemonConfig daemon = LoadDaemonConfig(*path);
    setup.models_dir = daemon.detector.models_dir;
    setup.racks = daemon.detector.racks;
    setup.threads = daemon.detector.threads;
    setup.config = MakeDetectorConfig(daemon.detector.stages);
  }
  setup.models_dir = flags.models.value_or(setup.models_dir);
  if (const auto& racks = flags.racks) {
    setup.racks.clear();
    std::stringstream ss(*racks);
    for (std::string r; std::getline(ss, r, ',');) {
      if (!r.empty()) setup.racks.push_back(r);
    }
  }
  // The ranges and the method's name are checked by the options' validators.
  if (flags.threads) setup.threads = static_cast<int>(*flags.threads);
  if (flags.method) ParseMethod(*flags.method, &setup.config.method);
  if (flags.resolution) setup.config.raster.resolution = *flags.resolution;
  if (flags.heading_step_deg) setup.config.matcher.heading_step = DegToRad(*flags.heading_step_deg);
  return setup;
}

std::unique_ptr<Detector> MakeDetector(const DetectorSetup& setup) {
  return LoadDetector(setup.models_dir, setup.racks, setup.config);
}

}  // namespace rackdet::cli
