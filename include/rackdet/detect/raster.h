// Eq. (4): a scan's points into a bird's-eye binary image.
//
// The image is axis-aligned with the sensor frame: column u grows with x (forward), row v
// with y (left), and cell (u, v) covers x in [x_min + u*res, x_min + (u+1)*res). This differs
// from the paper's image frame R' only by a translation and a scale, so eq. (1)'s axis swap
// is not needed: poses found in the image are poses in the sensor frame.
#pragma once

#include <cstdint>
#include <vector>

#include "rackdet/core/types.h"

namespace rackdet {

struct RasterConfig {
  double resolution = 0.0528;  ///< [m/pixel], the paper's value
  double half_extent = 4.0;    ///< [m] the image covers x, y in [-half_extent, half_extent)
};

/// A binary occupancy image, row-major, 1 = a scan point fell in the cell.
struct BinaryImage {
  int width = 0;   ///< columns (x)
  int height = 0;  ///< rows (y)
  double resolution = 0.0;  ///< [m/pixel]
  double x_min = 0.0, y_min = 0.0;  ///< [m] sensor-frame corner of cell (0, 0)
  std::vector<std::uint8_t> data;

  std::uint8_t at(int col, int row) const { return data[static_cast<std::size_t>(row) * width + col]; }
  bool Contains(int col, int row) const { return col >= 0 && row >= 0 && col < width && row < height; }
  /// Sensor-frame centre of a cell.
  Point2 CellCenter(int col, int row) const {
    return {x_min + (col + 0.5) * resolution, y_min + (row + 0.5) * resolution};
  }
  /// The cell a sensor-frame point falls in (may be outside the image).
  void CellOf(const Point2& p, int* col, int* row) const;
};

BinaryImage Rasterize(const Points2& points_sensor, const RasterConfig& config);
/// The same into *image, whose buffer is reused.
void Rasterize(const Points2& points_sensor, const RasterConfig& config, BinaryImage* image);

}  // namespace rackdet
