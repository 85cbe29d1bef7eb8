// Reads a ScanSource to its end the way `rackdet replay` does, touching every field, so the
// sanitizers see each value the reader produced.
#pragma once

#include <cstddef>
#include <cstdint>

#include "rackdet/formats/scan_log.h"

namespace rackdet::fuzz {

/// Returns the number of records read. Exceptions (FormatError...) propagate to the caller.
inline std::uint64_t DrainSource(ScanSource& source) {
  std::uint64_t records = 0;
  volatile double sink = 0.0;  // keeps the reads from being optimised away
  while (auto record = source.Next()) {
    ++records;
    const Scan& s = record->scan;
    double sum = s.stamp + s.angle_min + s.angle_increment + s.range_min + s.range_max;
    for (float r : s.ranges) sum += static_cast<double>(r);
    for (float i : s.intensities) sum += static_cast<double>(i);
    // What the detector does first with every scan.
    sum += static_cast<double>(ScanToPoints(s).size());
    for (const TruthRack& t : record->truth) sum += t.T_sensor_rack.x + static_cast<double>(t.rack.size());
    sink = sink + sum + static_cast<double>(record->sensor.size());
  }
  for (const SensorSpec& spec : source.sensors()) sink = sink + spec.range_max + spec.beam_count;
  sink = sink + static_cast<double>(source.skipped());
  return records;
}

}  // namespace rackdet::fuzz
