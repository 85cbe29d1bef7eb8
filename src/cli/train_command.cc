// Placeholder: owned by the train work package.
#include <ostream>

#include "cli/commands.h"

namespace rackdet::cli {

int RunTrain(const Args&, std::ostream&, std::ostream& err) {
  err << "rackdet train: not built yet\n";
  return 1;
}

}  // namespace rackdet::cli
