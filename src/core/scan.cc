#include <cmath>

#include "rackdet/core/types.h"

namespace rackdet {

Points2 ScanToPoints(const Scan& scan) {
  Points2 points;
  points.reserve(scan.ranges.size());
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    if (!scan.IsValid(i)) continue;
    const double a = scan.Angle(i);
    const double r = scan.ranges[i];
    points.emplace_back(r * std::cos(a), r * std::sin(a));
  }
  return points;
}

}  // namespace rackdet
