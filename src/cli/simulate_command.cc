// Placeholder: owned by the simulate work package.
#include <ostream>

#include "cli/commands.h"

namespace rackdet::cli {

int RunSimulate(const Args&, std::ostream&, std::ostream& err) {
  err << "rackdet simulate: not built yet\n";
  return 1;
}

}  // namespace rackdet::cli
