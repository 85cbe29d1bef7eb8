#include <cmath>

#include "rackdet/core/types.h"

namespace rackdet {
namespace {

// The one place a range becomes a point: ScanToPoints and ScanToBeamPoints give the same
// coordinates to the last bit.
Point2 BeamPoint(const Scan& scan, std::size_t i) {
  const double a = scan.Angle(i);
  const double r = scan.ranges[i];
  return Point2(r * std::cos(a), r * std::sin(a));
}

}  // namespace

Points2 ScanToPoints(const Scan& scan) {
  Points2 points;
  points.reserve(scan.ranges.size());
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    if (scan.IsValid(i)) points.push_back(BeamPoint(scan, i));
  }
  return points;
}

ScanPoints ScanToBeamPoints(const Scan& scan) {
  ScanPoints out;
  ScanToBeamPoints(scan, &out);
  return out;
}

void ScanToBeamPoints(const Scan& scan, ScanPoints* out) {
  out->points.clear();
  out->beam.clear();
  out->points.reserve(scan.ranges.size());
  out->beam.reserve(scan.ranges.size());
  out->point_of_beam.assign(scan.ranges.size(), -1);
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    if (!scan.IsValid(i)) continue;
    out->point_of_beam[i] = static_cast<int>(out->points.size());
    out->beam.push_back(static_cast<int>(i));
    out->points.push_back(BeamPoint(scan, i));
  }
}

}  // namespace rackdet
