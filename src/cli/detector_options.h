// The detector options every subcommand that runs the detector shares (replay, eval, bench,
// render): where the models are, which racks, threads, method, and an optional rackdetd
// config file whose [detector] section is used exactly as the daemon uses it.
#pragma once

#include <memory>
#include <ostream>
#include <set>
#include <string>

#include "cli/args.h"
#include "cli/commands.h"
#include "rackdet/detect/detector.h"

namespace rackdet::cli {

/// Option names (without "--") that DetectorOptions reads; add them to a parser's set.
std::set<std::string> DetectorOptionNames();

struct DetectorSetup {
  std::string models_dir;
  std::vector<std::string> racks;  ///< empty: every rack type in models_dir
  int threads = 1;
  DetectorConfig config;
};

/// Parses a detector command's arguments into `args` (built with DetectorOptionNames() plus
/// the command's own). Returns false when --help was given (the usage is then printed to
/// `out`); throws UsageError when no log is given.
bool ParseLogCommand(ArgParser& args, const Args& argv, const char* usage, std::ostream& out);

/// From --config FILE (a rackdetd.toml), then --models, --racks a,b, --threads, --method,
/// --resolution, --heading-step-deg on top. Throws UsageError / ConfigError with the reason.
DetectorSetup ReadDetectorSetup(const ArgParser& args);

std::unique_ptr<Detector> MakeDetector(const DetectorSetup& setup);

}  // namespace rackdet::cli
