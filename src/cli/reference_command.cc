// Placeholder: owned by the reference work package.
#include <ostream>

#include "cli/commands.h"

namespace rackdet::cli {

int RunReference(const Args&, std::ostream&, std::ostream& err) {
  err << "rackdet reference: not built yet\n";
  return 1;
}

}  // namespace rackdet::cli
