// rackdetd: the rack-detection daemon. Only wires the real detector and inputs into the loop.
#include "daemon/daemon.h"
#include "daemon/detector_processor.h"
#include "rackdet/sensor_input.h"

#ifndef RACKDET_VERSION
#define RACKDET_VERSION "unknown"
#endif

int main(int argc, char** argv) {
  return rackdet::daemon::DaemonMain(argc, argv, rackdet::daemon::MakeDetectorProcessor, rackdet::MakeSensorInput,
                                     RACKDET_VERSION);
}
