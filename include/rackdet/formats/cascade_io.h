// Cascade model files (models/*.cascade): a line-oriented text format. Parse errors throw
// FormatError (scan_log.h) naming the file, the line and what was expected.
//
//   rackdet-cascade 1                       (first non-comment line: magic and version)
//   rack <name>                             (the rack type it was trained for)
//   window 25 21                            (columns along rack x, rows along rack y)
//   resolution <m_per_cell>
//   stages <S>
//   then S times:
//     stage <index> <weak_count> <threshold>    (index 0..S-1 in order; pass if sum >= threshold)
//     weak_count times:
//       weak <type> <col> <row> <cell_w> <cell_h> <threshold> <left> <right>
//         type: edge_x edge_y line_x line_y checker center_surround (haar_cascade.h);
//         the stump outputs <left> if the feature value < <threshold> (an integer),
//         else <right>
//   end
//
// Lines starting with '#' and blank lines are ignored; tokens are separated by blanks.
// Doubles are written with 17 significant digits, so a save/load round trip is exact and
// decisions are identical.
#pragma once

#include <iosfwd>
#include <string>

#include "rackdet/detect/haar_cascade.h"
#include "rackdet/formats/scan_log.h"

namespace rackdet {

/// Parses a cascade; `source` names the input in errors. Throws FormatError.
HaarCascade ParseHaarCascade(std::istream& in, const std::string& source);
/// Throws std::runtime_error if the file cannot be opened, FormatError if malformed.
HaarCascade LoadHaarCascade(const std::string& path);

/// Writes the format above; `header_comment` lines (without '#') are written first, e.g.
/// how the model was trained.
void WriteHaarCascade(std::ostream& out, const HaarCascade& cascade, const std::string& header_comment = "");
/// Throws std::runtime_error on a write error.
void SaveHaarCascade(const std::string& path, const HaarCascade& cascade, const std::string& header_comment = "");

}  // namespace rackdet
