#include "formats/internal/ros_definition.h"

#include <sstream>

namespace rackdet::internal {
namespace {

std::string Trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r");
  return s.substr(b, e - b + 1);
}

}  // namespace

std::vector<std::vector<std::string>> DefinitionSections(const std::string& text) {
  std::vector<std::vector<std::string>> sections(1);
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind("===", 0) == 0) {
      sections.emplace_back();
      continue;
    }
    const auto hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    line = Trim(line);
    if (line.empty() || line.find('=') != std::string::npos) continue;  // constants
    std::istringstream words(line);
    std::string type, name, extra;
    words >> type >> name;
    if (words >> extra) {
      sections.back().push_back(line);  // not a declaration: keep it so it cannot match
      continue;
    }
    sections.back().push_back(type + " " + name);
  }
  return sections;
}

}  // namespace rackdet::internal
