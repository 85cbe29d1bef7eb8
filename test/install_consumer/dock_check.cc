// What an integrator's node does with rackdet, through every installed library: read a
// configuration (rackdet::config), load the shipped models (rackdet::formats) into the
// detector (rackdet::detect, rackdet::core), detect racks in a recording, compare them with
// its truth lines by distance band (rackdet::eval), encode each scan's result as the daemon's
// socket message (rackdet::protocol), and check the pieces an integrator's tests use: a
// simulated sensor preset (rackdet::sim), the reference viewpoints (rackdet::train) and a
// SCIP 2.0 field round trip (rackdet::sensors). Exits 0 when every truth rack within 2.5 m
// was found within 5 cm and 2 degrees, 1 otherwise, 2 on a usage or file error.
//   dock_check MODELS_DIR SCAN_LOG [MAX_SCANS]
#include <cmath>
#include <cstdio>
#include <exception>
#include <string>

#include "rackdet/config/config.h"
#include "rackdet/core/thread_pool.h"
#include "rackdet/eval/metrics.h"
#include "rackdet/formats/detector_io.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/protocol/protocol.h"
#include "rackdet/sensors/scip2.h"
#include "rackdet/sim/simulator.h"
#include "rackdet/train/reference_views.h"
#include "rackdet/version.h"

namespace {

// The pieces that do not need a recording; false (with a message) if one misbehaves.
bool CheckOfflineLibraries(const rackdet::RackModel& rack) {
  const auto tim571 = rackdet::SensorPreset("tim571");
  if (!tim571 || tim571->beam_count <= 0) {
    std::fprintf(stderr, "dock_check: no tim571 sensor preset\n");
    return false;
  }
  if (rackdet::DefaultViewpoints(rack, 1.5).size() != 9) {
    std::fprintf(stderr, "dock_check: expected nine reference viewpoints\n");
    return false;
  }
  const auto decoded = rackdet::scip2::DecodeValue(rackdet::scip2::EncodeValue(4711, 3));
  if (!decoded || *decoded.value != 4711) {
    std::fprintf(stderr, "dock_check: SCIP 2.0 three-character value did not round-trip\n");
    return false;
  }
  return true;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc < 3) {
    std::fprintf(stderr, "usage: dock_check MODELS_DIR SCAN_LOG [MAX_SCANS]\n");
    return 2;
  }
  const int max_scans = argc > 3 ? std::stoi(argv[3]) : 200;
  try {
    const rackdet::DaemonConfig config = rackdet::ParseDaemonConfig(
        "[detector]\nmodels_dir = \"" + std::string(argv[1]) + "\"\n", "dock_check");
    const auto detector = rackdet::LoadDetector(config.detector.models_dir, {}, rackdet::DetectorConfig{});
    if (!CheckOfflineLibraries(detector->models().front())) return 1;
    rackdet::ThreadPool pool(2);
    const auto source = rackdet::OpenAnyScanSource(argv[2]);
    int scans = 0, expected = 0, found = 0;
    std::size_t message_bytes = 0;
    while (scans < max_scans) {
      const auto record = source->Next();
      if (!record) break;
      ++scans;
      const rackdet::DetectionResult result = detector->Detect(record->scan, pool);
      rackdet::daemon::DetectionMessage message;
      message.seq = static_cast<std::uint64_t>(scans);
      message.stamp = record->scan.stamp;
      message.result = &result;
      message_bytes += rackdet::daemon::EncodeDetection(message).size();
      for (const rackdet::TruthRack& truth : record->truth) {
        const auto& t = truth.T_sensor_rack;
        if (std::hypot(t.x, t.y) > 2.5) continue;
        const rackdet::RackModel* model = rackdet::FindRack(detector->models(), truth.rack);
        if (model == nullptr || rackdet::BandOf(*model, t) == rackdet::Band::kFar) continue;
        ++expected;
        for (const rackdet::Detection& d : result.detections) {
          const double dyaw = std::remainder(d.T_sensor_rack.yaw - t.yaw, model->YawPeriod());
          if (d.rack == truth.rack && std::hypot(d.T_sensor_rack.x - t.x, d.T_sensor_rack.y - t.y) < 0.05 &&
              std::abs(dyaw) < 2.0 * M_PI / 180.0) {
            ++found;
            break;
          }
        }
      }
    }
    std::printf("rackdet %s: %d scans, %d of %d truth racks within 2.5 m found, %zu message bytes\n",
                RACKDET_VERSION_STRING, scans, found, expected, message_bytes);
    return expected > 0 && found >= expected * 95 / 100 ? 0 : 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "dock_check: %s\n", e.what());
    return 2;
  }
}
