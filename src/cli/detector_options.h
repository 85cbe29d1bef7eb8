// The detector options every subcommand that runs the detector shares (replay, eval, bench,
// render): where the models are, which racks, threads, method, and an optional rackdetd
// config file whose [detector] section is used exactly as the daemon uses it.
#pragma once

#include <memory>
#include <set>
#include <string>

#include "cli/args.h"
#include "rackdet/detector.h"

namespace rackdet::cli {

/// Option names (without "--") that DetectorOptions reads; add them to a parser's set.
std::set<std::string> DetectorOptionNames();

struct DetectorSetup {
  std::string models_dir;
  std::vector<std::string> racks;  ///< empty: every rack type in models_dir
  int threads = 1;
  DetectorConfig config;
};

/// From --config FILE (a rackdetd.toml), then --models, --racks a,b, --threads, --method,
/// --resolution, --heading-step-deg on top. Throws UsageError / ConfigError with the reason.
DetectorSetup ReadDetectorSetup(const ArgParser& args);

std::unique_ptr<Detector> MakeDetector(const DetectorSetup& setup);

}  // namespace rackdet::cli
