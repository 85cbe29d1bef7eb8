// Eq. (4): the scan's points into a bird's-eye binary image (see raster.h for the mapping).
#include "rackdet/detect/raster.h"

#include <cmath>

namespace rackdet {

void BinaryImage::CellOf(const Point2& p, int* col, int* row) const {
  const double u = std::floor((p.x() - x_min) / resolution);
  const double v = std::floor((p.y() - y_min) / resolution);
  // Guard the conversion: a far, infinite or NaN coordinate must not overflow an int.
  const double limit = 1e9;
  *col = (std::isfinite(u) && std::fabs(u) < limit) ? static_cast<int>(u) : -1;
  *row = (std::isfinite(v) && std::fabs(v) < limit) ? static_cast<int>(v) : -1;
}

BinaryImage Rasterize(const Points2& points_sensor, const RasterConfig& config) {
  BinaryImage image;
  Rasterize(points_sensor, config, &image);
  return image;
}

void Rasterize(const Points2& points_sensor, const RasterConfig& config, BinaryImage* out) {
  BinaryImage& image = *out;
  image.resolution = config.resolution;
  image.x_min = -config.half_extent;
  image.y_min = -config.half_extent;
  // Enough cells to cover [-half_extent, half_extent); the tolerance keeps an exact
  // multiple (e.g. 8 m at 0.05 m) from gaining a cell to rounding.
  const int n = static_cast<int>(std::ceil(2.0 * config.half_extent / config.resolution - 1e-9));
  image.width = n > 0 ? n : 0;
  image.height = image.width;
  image.data.assign(static_cast<std::size_t>(image.width) * image.height, 0);
  const double h = config.half_extent;
  for (const Point2& p : points_sensor) {
    // The image covers [-h, h) exactly; the last cell may reach past h, its excess is
    // outside the documented coverage and dropped like any point outside.
    if (!(p.x() >= -h && p.x() < h && p.y() >= -h && p.y() < h)) continue;
    int col = 0, row = 0;
    image.CellOf(p, &col, &row);
    if (!image.Contains(col, row)) continue;
    image.data[static_cast<std::size_t>(row) * image.width + col] = 1;
  }
}

}  // namespace rackdet
