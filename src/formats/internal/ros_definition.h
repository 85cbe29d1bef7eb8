// ROS 1 message definitions as a bag's connection records carry them (message_definition):
// the parsing that the LaserScan and Odometry checks of the bag reader share. Private to
// rackdet_formats.
#pragma once

#include <string>
#include <vector>

namespace rackdet::internal {

/// The "type name" declarations of each section of a message definition, whitespace
/// normalized: the message's own first, then one per embedded dependency (after a "==="
/// line; its first entry is its "MSG: package/Type" line). Comments, blank lines and
/// constants are left out; a line that is no declaration is kept whole, so that it matches
/// no expected field.
std::vector<std::vector<std::string>> DefinitionSections(const std::string& text);

}  // namespace rackdet::internal
