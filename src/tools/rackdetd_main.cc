// rackdetd: the rack-detection daemon. Only wires the real detector and inputs into the loop.
#include "daemon/daemon.h"
#include "daemon/detector_processor.h"
#include "rackdet/sensors/sensor_input.h"
#include "rackdet/version.h"
#include "tools/git_revision.h"

int main(int argc, char** argv) {
  // The hello message carries the bare version; --version adds the commit it was built from.
  return rackdet::daemon::DaemonMain(argc, argv, rackdet::daemon::MakeDetectorProcessor,
                                     rackdet::MakeSensorInput, RACKDET_VERSION_STRING,
                                     rackdet::GitRevision());
}
