// Placeholder: owned by the bench work package.
#include <ostream>

#include "cli/commands.h"

namespace rackdet::cli {

int RunBench(const Args&, std::ostream&, std::ostream& err) {
  err << "rackdet bench: not built yet\n";
  return 1;
}

}  // namespace rackdet::cli
