#include <cmath>

#include "rackdet/core/types.h"

namespace rackdet {
namespace {

// A range as a point. ScanToBeamPoints computes the same product from the cos and sin it
// keeps per scan geometry (the same values): both give the same coordinates to the last bit.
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
  const std::size_t n = scan.ranges.size();
  out->points.clear();
  out->beam.clear();
  out->points.reserve(n);
  out->beam.reserve(n);
  out->point_of_beam.assign(n, -1);
  // The same angles give the same cos and sin: BeamPoint's coordinates to the last bit.
  if (out->beam_cos.size() != n || out->table_angle_min != scan.angle_min ||
      out->table_angle_increment != scan.angle_increment) {
    out->beam_cos.resize(n);
    out->beam_sin.resize(n);
    for (std::size_t i = 0; i < n; ++i) {
      const double a = scan.Angle(i);
      out->beam_cos[i] = std::cos(a);
      out->beam_sin[i] = std::sin(a);
    }
    out->table_angle_min = scan.angle_min;
    out->table_angle_increment = scan.angle_increment;
  }
  for (std::size_t i = 0; i < n; ++i) {
    if (!scan.IsValid(i)) continue;
    out->point_of_beam[i] = static_cast<int>(out->points.size());
    out->beam.push_back(static_cast<int>(i));
    const double r = scan.ranges[i];
    out->points.push_back(Point2(r * out->beam_cos[i], r * out->beam_sin[i]));
  }
}

}  // namespace rackdet
