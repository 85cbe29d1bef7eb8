// The real detector behind the daemon's ScanProcessor interface.
#pragma once

#include <memory>

#include "daemon/worker.h"
#include "rackdet/config/config.h"

namespace rackdet::daemon {

/// Loads the models of `config.detector` (models_dir, racks, stage parameters) and owns the
/// ThreadPool of `config.detector.threads`. Throws std::exception with the reason.
std::unique_ptr<ScanProcessor> MakeDetectorProcessor(const DaemonConfig& config);

}  // namespace rackdet::daemon
