// Reference view files (models/*.refs): the ICP references of one rack type, written by
// `rackdet reference` and loaded at start-up. Parse errors throw FormatError (scan_log.h)
// naming the file, the line and what was expected.
//
// Format (text, one record per line; '#' comments and blank lines ignored):
//   rackdet-refs 1                                   (first non-comment line)
//   rack <rack-name>                                 (the rack type, once, before any view)
//   view <name> <x_m> <y_m> <yaw_rad> <point_count>  (viewpoint: T_rack_viewpoint)
//   p <x_m> <y_m> [<nx> <ny>]                        (point_count lines right after its view)
// Points are in the rack frame; the optional unit outward normal must be given for all points
// of a view or for none. A view named "outline" is the full-outline single reference.
#pragma once

#include <iosfwd>
#include <string>
#include <vector>

#include "rackdet/detect/reference_view.h"
#include "rackdet/formats/scan_log.h"

namespace rackdet {

struct ReferenceSet {
  std::string rack;  ///< rack type name
  std::vector<ReferenceView> views;
};

/// Writes the format above; `comment` (may span lines) goes first as '#' lines.
void WriteReferences(std::ostream& out, const ReferenceSet& set, const std::string& comment = "");
/// Throws std::runtime_error if the file cannot be written.
void SaveReferences(const std::string& path, const ReferenceSet& set,
                    const std::string& comment = "");

/// Throws FormatError (source:line: what) on any malformed input.
ReferenceSet ParseReferences(std::istream& in, const std::string& source);
/// Throws std::runtime_error if the file cannot be opened, FormatError if malformed.
ReferenceSet LoadReferences(const std::string& path);

}  // namespace rackdet
