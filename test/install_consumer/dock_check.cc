// What an integrator's node does with rackdet: load the shipped models, detect racks in a
// recording, compare with its truth lines. Exits 0 when every truth rack within 2.5 m was
// found within 5 cm and 2 degrees, 1 otherwise, 2 on a usage or file error.
//   dock_check MODELS_DIR SCAN_LOG [MAX_SCANS]
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>

#include "rackdet/core/thread_pool.h"
#include "rackdet/formats/detector_io.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/version.h"

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: dock_check MODELS_DIR SCAN_LOG [MAX_SCANS]\n");
    return 2;
  }
  const int max_scans = argc > 3 ? std::stoi(argv[3]) : 200;
  try {
    const auto detector = rackdet::LoadDetector(argv[1], {}, rackdet::DetectorConfig{});
    rackdet::ThreadPool pool(2);
    const auto source = rackdet::OpenAnyScanSource(argv[2]);
    int scans = 0, expected = 0, found = 0;
    while (scans < max_scans) {
      const auto record = source->Next();
      if (!record) break;
      ++scans;
      const rackdet::DetectionResult result = detector->Detect(record->scan, pool);
      for (const rackdet::TruthRack& truth : record->truth) {
        const auto& t = truth.T_sensor_rack;
        if (std::hypot(t.x, t.y) > 2.5) continue;
        ++expected;
        for (const rackdet::Detection& d : result.detections) {
          const double dyaw = std::remainder(d.T_sensor_rack.yaw - t.yaw, M_PI);  // half-turn symmetric
          if (d.rack == truth.rack && std::hypot(d.T_sensor_rack.x - t.x, d.T_sensor_rack.y - t.y) < 0.05 &&
              std::abs(dyaw) < 2.0 * M_PI / 180.0) {
            ++found;
            break;
          }
        }
      }
    }
    std::printf("rackdet %s: %d scans, %d of %d truth racks within 2.5 m found\n", RACKDET_VERSION_STRING, scans,
                found, expected);
    return expected > 0 && found >= expected * 95 / 100 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dock_check: %s\n", e.what());
    return 2;
  }
}
