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
  std::optional<long> threads;             ///< [1, 64]
  std::optional<std::string> method;       ///< a ParseMethod name
  std::optional<double> resolution;        ///< [m] raster cell, (0.005, 0.5)
  std::optional<double> heading_step_deg;  ///< [deg] (0.1, 30]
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

/// From --config FILE (a rackdetd.toml), then --models, --racks a,b, --threads, --method,
/// --resolution, --heading-step-deg on top. Throws ConfigError with the reason.
DetectorSetup ReadDetectorSetup(const DetectorFlags& flags);

std::unique_ptr<Detector> MakeDetector(const DetectorSetup& setup);

}  // namespace rackdet::cli
