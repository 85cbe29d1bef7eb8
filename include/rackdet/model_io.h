// Loading rack model files (models/*.rack). Parse errors name the file, the line and what
// was expected (FormatError from scan_log.h).
//
// Format (see models/rack-a.rack):
//   rackdet-rack 1                 (first non-comment line)
//   name <rack-name>
//   symmetry <1|2|4>
//   leg square <side_m> <x_m> <y_m>
//   leg round <diameter_m> <x_m> <y_m>
//   panel <x1> <y1> <x2> <y2>
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include "rackdet/scan_log.h"
#include "rackdet/types.h"

namespace rackdet {

RackModel ParseRackModel(std::istream& in, const std::string& source);
/// Throws std::runtime_error if the file cannot be opened, FormatError if malformed.
RackModel LoadRackModel(const std::string& path);

}  // namespace rackdet
