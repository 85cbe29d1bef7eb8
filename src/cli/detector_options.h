// The detector options every subcommand that runs the detector shares (replay, eval, bench,
// render): where the models are, which racks, threads, method, and an optional rackdetd
// config file whose [detector] section is used exactly as the daemon uses it.
#pragma once

#include <memory>
#include <optional>
#include <ostream>
#include <string>

#include "cli/commands.h"
#include "cli/options.h"
#include "rackdet/detect/detector.h"

namespace rackdet::cli {

/// The detector options as given; an absent one leaves the --config file's value (or the
/// default) in place.
struct DetectorFlags {
  std::optional<std::string> config;       ///< a rackdetd.toml
  std::optional<std::string> models;       ///< the models directory
  std::optional<std::string> racks;        ///< comma-separated rack types
  std::optional<long> threads;             ///< detector threads
  std::optional<std::string> method;       ///< a ParseMethod name
  std::optional<double> resolution;        ///< [m] raster cell
  std::optional<double> heading_step_deg;  ///< [deg] the matcher's heading step
};

/// Adds --config, --models, --racks, --threads, --method, --resolution, --heading-step-deg
/// to `app` (in their own help group), read into *flags.
void AddDetectorOptions(CLI::App& app, DetectorFlags* flags);

struct DetectorSetup {
  std::string models_dir;
  std::vector<std::string> racks;  ///< empty: every rack type in models_dir
  int threads = 1;
  DetectorConfig config;
};

/// The defaults, then the file's [detector] table (models_dir, racks and threads where it
/// sets them), then the flags, each checked with the limits the file's keys have
/// (rackdet/config/detector_params.h), so that a value is refused with the same reason from
/// the file and from the command line. Throws ConfigError for the file, UsageError naming
/// the flag for a flag.
DetectorSetup MakeDetectorSetup(const DetectorFlags& flags);

std::unique_ptr<Detector> MakeDetector(const DetectorSetup& setup);

}  // namespace rackdet::cli
