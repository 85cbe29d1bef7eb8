// The Traditional Haar baseline of the paper's Table I: no 1st classifier, so the cascade
// is evaluated at every raster cell for every heading.
#pragma once

#include <cstdint>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/haar_cascade.h"
#include "rackdet/detect/raster.h"

namespace rackdet {

/// The heading grid the cascade slides over: `count` headings `step` [rad] apart from 0.
struct SlidingHeadings {
  int count = 0;
  double step = 0.0;  ///< [rad]
};

/// Every window centre within the raster's extent (|x|, |y| < raster.half_extent) and every
/// heading whose window `cascade` accepts, as candidates of rack `rack_index` scored by the
/// cascade, best first (Candidate::operator<). For each heading the points are turned into
/// the heading's frame and binned on a grid whose cells are the window's cells, so the
/// window at a grid offset is exactly ExtractWindow() at that cell's pose, and one integral
/// image of the grid serves every offset (Haar features are differences of rectangle sums,
/// which do not change when the same constant is added to the whole summed-area table).
/// Pure; safe from any number of threads.
std::vector<Candidate> SlideCascade(const HaarCascade& cascade, int rack_index,
                                    const SlidingHeadings& headings, const RasterConfig& raster,
                                    const Points2& points_sensor);

/// The summed-area table of a grid x grid occupancy image (row-major), with a zero first row
/// and column: entry (r, c) of the (grid + 1)-wide result is the sum of rows < r, cols < c.
std::vector<std::int32_t> SummedAreaTable(const std::vector<std::uint8_t>& occupancy, int grid);

}  // namespace rackdet
