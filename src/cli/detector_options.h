// The detector options every subcommand that runs the detector shares (replay, eval, bench,
// render): where the models are, which racks, threads, method, and an optional rackdetd
// config file whose [detector] section is used exactly as the daemon uses it.
#pragma once

#include <memory>
#include <optional>
#include <ostream>
#include <set>
#include <string>
#include <vector>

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

/// The detector options as given on a command line; unset: not given.
struct DetectorFlags {
  std::optional<std::string> config;       ///< --config FILE (a rackdetd.toml)
  std::optional<std::string> models;       ///< --models DIR
  std::optional<std::string> racks;        ///< --racks a,b
  std::optional<long> threads;             ///< --threads N
  std::optional<std::string> method;       ///< --method NAME
  std::optional<double> resolution;        ///< --resolution M
  std::optional<double> heading_step_deg;  ///< --heading-step-deg DEG
};

/// The defaults, then the file's [detector] table (models_dir, racks and threads where it
/// sets them), then the flags, each checked with the limits the file's keys have
/// (rackdet/config/detector_params.h). Throws ConfigError for the file, UsageError naming
/// the flag for a flag.
DetectorSetup MakeDetectorSetup(const DetectorFlags& flags);

/// MakeDetectorSetup of the options in `args`. Throws UsageError / ConfigError.
DetectorSetup ReadDetectorSetup(const ArgParser& args);

std::unique_ptr<Detector> MakeDetector(const DetectorSetup& setup);

}  // namespace rackdet::cli
