// Loading a Detector from a models directory: for each rack type <name>, the files
// <name>.rack (model), <name>.cascade (the trained 2nd classifier) and <name>.refs (the ICP
// reference views). Errors name the file and what is wrong.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "rackdet/detect/detector.h"

namespace rackdet {

/// Loads one rack type's pipeline from `models_dir`. Throws std::runtime_error (or
/// FormatError) naming the file on a missing or malformed file, and if the three files do
/// not describe the same rack.
RackPipeline LoadRackPipeline(const std::string& models_dir, const std::string& rack);

/// Rack types in `models_dir` that have all three files, sorted by name.
std::vector<std::string> AvailableRacks(const std::string& models_dir);

/// Loads `racks` (empty: every available rack type) and builds the detector.
std::unique_ptr<Detector> LoadDetector(const std::string& models_dir,
                                       const std::vector<std::string>& racks,
                                       const DetectorConfig& config);

}  // namespace rackdet
