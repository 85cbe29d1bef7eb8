// The real detector behind the daemon's ScanProcessor interface, with the tracker when
// [tracking] is enabled.
#pragma once

#include <memory>

#include "daemon/worker.h"
#include "rackdet/config/config.h"

namespace rackdet::daemon {

/// Loads the models of `config.detector` (models_dir, racks, stage parameters) and owns the
/// ThreadPool of `config.detector.threads`. Throws ConfigValueError (startup_check.h) for a
/// models directory that is missing or empty and a rack type it lacks, std::exception with
/// the reason for a model file that does not load. With `config.tracking.enabled` it runs
/// the Tracker (config.tracking.config, the mounting's T_base_sensor) instead of the bare
/// detector.
std::unique_ptr<ScanProcessor> MakeDetectorProcessor(const DaemonConfig& config);

}  // namespace rackdet::daemon
