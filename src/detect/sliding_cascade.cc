#include "rackdet/detect/sliding_cascade.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace rackdet {
namespace {

// The points binned on a grid x grid raster in the heading's frame (origin at
// (origin, origin) [m]), as a summed-area table with one extra row and column.
std::vector<std::int32_t> HeadingIntegral(const Points2& points, double c, double s, int grid,
                                          double origin, double res) {
  std::vector<std::uint8_t> occ(static_cast<std::size_t>(grid) * grid, 0);
  for (const Point2& p : points) {
    // p_heading = R(-yaw) p
    const double u = (c * p.x() + s * p.y() - origin) / res;
    const double v = (-s * p.x() + c * p.y() - origin) / res;
    if (u < 0 || v < 0 || u >= grid || v >= grid) continue;
    occ[static_cast<std::size_t>(static_cast<int>(v)) * grid + static_cast<int>(u)] = 1;
  }
  return SummedAreaTable(occ, grid);
}

}  // namespace

std::vector<std::int32_t> SummedAreaTable(const std::vector<std::uint8_t>& occupancy, int grid) {
  const int stride = grid + 1;
  std::vector<std::int32_t> sat(static_cast<std::size_t>(stride) * (grid + 1), 0);
  for (int row = 0; row < grid; ++row) {
    std::int32_t acc = 0;
    for (int col = 0; col < grid; ++col) {
      acc += occupancy[static_cast<std::size_t>(row) * grid + col];
      sat[static_cast<std::size_t>(row + 1) * stride + col + 1] =
          sat[static_cast<std::size_t>(row) * stride + col + 1] + acc;
    }
  }
  return sat;
}

std::vector<Candidate> SlideCascade(const HaarCascade& cascade, int rack_index,
                                    const SlidingHeadings& headings, const RasterConfig& raster,
                                    const Points2& points) {
  const double res = raster.resolution;
  const double half = raster.half_extent;
  // Rotated points leave the square, so the grid covers its circumscribed square.
  const int grid = static_cast<int>(std::ceil(2 * half * std::sqrt(2.0) / res)) + kWindowCols;
  const double origin = -0.5 * grid * res;
  const int stride = grid + 1;
  std::vector<Candidate> all;
  for (int k = 0; k < headings.count; ++k) {
    const double yaw = k * headings.step;
    const double c = std::cos(yaw), s = std::sin(yaw);
    const std::vector<std::int32_t> sat = HeadingIntegral(points, c, s, grid, origin, res);
    IntegralImage ii;
    for (int row0 = 0; row0 + kWindowRows <= grid; ++row0) {
      for (int col0 = 0; col0 + kWindowCols <= grid; ++col0) {
        // The window's centre in the heading frame, then in the sensor frame: only centres
        // within the raster's extent are searched, as for the 1st classifier.
        const double cx = origin + (col0 + kWindowCols / 2.0) * res;
        const double cy = origin + (row0 + kWindowRows / 2.0) * res;
        const double x = c * cx - s * cy, y = s * cx + c * cy;
        if (std::abs(x) >= half || std::abs(y) >= half) continue;
        for (int r = 0; r < kIntegralRows; ++r) {
          const std::int32_t* src = &sat[static_cast<std::size_t>(row0 + r) * stride + col0];
          std::copy(src, src + kIntegralCols, &ii.sum[static_cast<std::size_t>(r) * kIntegralCols]);
        }
        const CascadeResult cr = cascade.Evaluate(ii);
        if (!cr.accepted) continue;
        Candidate cand;
        cand.rack_index = rack_index;
        cand.T_sensor_rack = Pose2(x, y, WrapAngle(yaw));
        cand.score = cr.score;
        cand.heading_index = k;
        cand.col = col0;
        cand.row = row0;
        all.push_back(cand);
      }
    }
  }
  std::sort(all.begin(), all.end());
  return all;
}

}  // namespace rackdet
