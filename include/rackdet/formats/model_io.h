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
//
// Rules: '#' comment lines and blank lines are ignored; `name` (one word) is required and
// given once; `symmetry` is optional (default 1), at most once, one of 1, 2, 4, and the legs
// and panels must really be symmetric under that rotation (within 1 mm); at least one leg;
// sizes > 0; all numbers finite; an unknown keyword or an extra field is an error.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/formats/scan_log.h"

namespace rackdet {

RackModel ParseRackModel(std::istream& in, const std::string& source);
/// Throws std::runtime_error if the file cannot be opened, FormatError if malformed.
RackModel LoadRackModel(const std::string& path);

/// Every `*.rack` file of a directory, sorted by rack name. Throws std::runtime_error if the
/// directory cannot be read or two files define the same name, FormatError if one is
/// malformed. An existing directory without models gives an empty vector.
std::vector<RackModel> LoadRackModelsDir(const std::string& dir);

/// The model called `name`, or nullptr.
const RackModel* FindRackModel(const std::vector<RackModel>& models, const std::string& name);

}  // namespace rackdet
