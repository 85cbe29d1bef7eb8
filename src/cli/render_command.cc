// Placeholder: owned by the render work package.
#include <ostream>

#include "cli/commands.h"

namespace rackdet::cli {

int RunRender(const Args&, std::ostream&, std::ostream& err) {
  err << "rackdet render: not built yet\n";
  return 1;
}

}  // namespace rackdet::cli
