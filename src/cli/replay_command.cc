// Placeholder: owned by the replay work package.
#include <ostream>

#include "cli/commands.h"

namespace rackdet::cli {

int RunReplay(const Args&, std::ostream&, std::ostream& err) {
  err << "rackdet replay: not built yet\n";
  return 1;
}

}  // namespace rackdet::cli
