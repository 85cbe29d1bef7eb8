// Placeholder: owned by the info work package.
#include <ostream>

#include "cli/commands.h"

namespace rackdet::cli {

int RunInfo(const Args&, std::ostream&, std::ostream& err) {
  err << "rackdet info: not built yet\n";
  return 1;
}

}  // namespace rackdet::cli
