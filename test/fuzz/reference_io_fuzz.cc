// libFuzzer target: the reference view loader (ParseReferences, models/*.refs), through its
// istream overload. A set that parses must also survive WriteReferences and read back with
// the same views and point counts (the writer's promise to `rackdet reference`).
#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <exception>
#include <sstream>
#include <string>

#include "fuzz_util.h"
#include "rackdet/formats/reference_io.h"

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size) {
  std::istringstream in{std::string(rackdet::fuzz::AsText(data, size))};
  rackdet::ReferenceSet set;
  try {
    set = rackdet::ParseReferences(in, "fuzz.refs");
  } catch (const std::exception&) {
    return 0;  // FormatError naming the line: the expected outcome for a bad file.
  }
  std::ostringstream out;
  rackdet::WriteReferences(out, set, "round trip");
  std::istringstream back_in(out.str());
  rackdet::ReferenceSet back;
  try {
    back = rackdet::ParseReferences(back_in, "written.refs");
  } catch (const std::exception& e) {
    std::fprintf(stderr, "%s\n", e.what());
    rackdet::fuzz::Finding("refs: a written set does not read back");
  }
  if (back.rack != set.rack || back.views.size() != set.views.size()) {
    rackdet::fuzz::Finding("refs: the written set reads back different");
  }
  for (std::size_t i = 0; i < set.views.size(); ++i) {
    if (back.views[i].name != set.views[i].name ||
        back.views[i].points_rack.size() != set.views[i].points_rack.size() ||
        back.views[i].normals_rack.size() != set.views[i].normals_rack.size()) {
      rackdet::fuzz::Finding("refs: a written view reads back different");
    }
  }
  return 0;
}
