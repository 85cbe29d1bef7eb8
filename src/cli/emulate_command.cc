#include <ostream>

#include "cli/commands.h"

namespace rackdet::cli {

int RunEmulate(const Args&, std::ostream&, std::ostream& err) {
  err << "rackdet emulate: not built yet\n";
  return 1;
}

}  // namespace rackdet::cli
