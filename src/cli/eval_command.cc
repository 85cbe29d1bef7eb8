// Placeholder: owned by the eval work package.
#include <ostream>

#include "cli/commands.h"

namespace rackdet::cli {

int RunEval(const Args&, std::ostream&, std::ostream& err) {
  err << "rackdet eval: not built yet\n";
  return 1;
}

}  // namespace rackdet::cli
