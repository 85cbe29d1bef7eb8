#include "rackdet/detect/raster.h"

#include <cmath>
#include <limits>
#include <random>

#include <gtest/gtest.h>

namespace rackdet {
namespace {

int Occupied(const BinaryImage& image) {
  int n = 0;
  for (auto v : image.data) n += v;
  return n;
}

TEST(Raster, DefaultGeometryCoversTheHalfExtent) {
  const BinaryImage image = Rasterize({}, RasterConfig{});
  EXPECT_EQ(image.width, 152);  // ceil(8 m / 0.0528 m)
  EXPECT_EQ(image.height, 152);
  EXPECT_DOUBLE_EQ(image.resolution, 0.0528);
  EXPECT_DOUBLE_EQ(image.x_min, -4.0);
  EXPECT_DOUBLE_EQ(image.y_min, -4.0);
  EXPECT_GE(image.x_min + image.width * image.resolution, 4.0);
  EXPECT_EQ(image.data.size(), 152u * 152u);
  EXPECT_EQ(Occupied(image), 0);
}

TEST(Raster, ExactMultipleGetsNoExtraCell) {
  RasterConfig config;
  config.resolution = 0.05;
  config.half_extent = 2.0;
  const BinaryImage image = Rasterize({}, config);
  EXPECT_EQ(image.width, 80);
  EXPECT_EQ(image.height, 80);
}

TEST(Raster, PointLandsInTheDocumentedCell) {
  // Column grows with x, row with y; cell (u, v) covers x_min + u * res.
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> coord(-3.99, 3.99);
  const RasterConfig config;
  for (int trial = 0; trial < 200; ++trial) {
    const Point2 p(coord(rng), coord(rng));
    Points2 points{p};
    const BinaryImage image = Rasterize(points, config);
    const int col = static_cast<int>(std::floor((p.x() + 4.0) / 0.0528));
    const int row = static_cast<int>(std::floor((p.y() + 4.0) / 0.0528));
    ASSERT_EQ(Occupied(image), 1) << "point " << p.transpose();
    EXPECT_EQ(image.at(col, row), 1) << "point " << p.transpose() << " expected cell " << col << "," << row;
    int c = 0, r = 0;
    image.CellOf(p, &c, &r);
    EXPECT_EQ(c, col);
    EXPECT_EQ(r, row);
    // The cell's centre is within half a cell of the point.
    const Point2 centre = image.CellCenter(col, row);
    EXPECT_LE(std::fabs(centre.x() - p.x()), 0.0264 + 1e-12);
    EXPECT_LE(std::fabs(centre.y() - p.y()), 0.0264 + 1e-12);
  }
}

TEST(Raster, AxesAreNotSwapped) {
  // Forward (x) is a column, left (y) a row: a point 1 m ahead differs from 1 m left.
  Points2 ahead{Point2(1.0, 0.01)};
  Points2 left{Point2(0.01, 1.0)};
  const BinaryImage a = Rasterize(ahead, RasterConfig{});
  const BinaryImage l = Rasterize(left, RasterConfig{});
  int ca = 0, ra = 0, cl = 0, rl = 0;
  a.CellOf(ahead[0], &ca, &ra);
  l.CellOf(left[0], &cl, &rl);
  EXPECT_EQ(a.at(ca, ra), 1);
  EXPECT_EQ(l.at(cl, rl), 1);
  EXPECT_GT(ca, ra);  // ahead: large column, middle row
  EXPECT_GT(rl, cl);
}

TEST(Raster, BordersFollowTheHalfOpenInterval) {
  const RasterConfig config;
  Points2 inside{Point2(-4.0, -4.0), Point2(3.999, 3.999)};
  const BinaryImage in = Rasterize(inside, config);
  EXPECT_EQ(Occupied(in), 2);
  EXPECT_EQ(in.at(0, 0), 1);
  EXPECT_EQ(in.at(151, 151), 1);
  Points2 outside{Point2(4.0, 0.0), Point2(0.0, 4.0), Point2(-4.0001, 0.0), Point2(0.0, -4.01),
                  Point2(4.01, 0.0), Point2(100.0, 100.0), Point2(-1e300, 0.0)};
  EXPECT_EQ(Occupied(Rasterize(outside, config)), 0);
}

TEST(Raster, NonFinitePointsAreDropped) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  Points2 points{Point2(nan, 0.0), Point2(0.0, nan), Point2(inf, 0.0), Point2(-inf, 1.0)};
  EXPECT_EQ(Occupied(Rasterize(points, RasterConfig{})), 0);
  const BinaryImage image = Rasterize({}, RasterConfig{});
  int c = 0, r = 0;
  image.CellOf(Point2(nan, 1e30), &c, &r);
  EXPECT_FALSE(image.Contains(c, r));
}

TEST(Raster, DuplicatePointsSetOneCell) {
  Points2 points{Point2(1.0, 1.0), Point2(1.0, 1.0), Point2(1.001, 1.001)};
  EXPECT_EQ(Occupied(Rasterize(points, RasterConfig{})), 1);
}

TEST(Raster, ResolutionAndExtentAreConfigurable) {
  RasterConfig config;
  config.resolution = 0.1;
  config.half_extent = 1.0;
  Points2 points{Point2(0.05, -0.95), Point2(1.5, 0.0)};
  const BinaryImage image = Rasterize(points, config);
  EXPECT_EQ(image.width, 20);
  EXPECT_EQ(Occupied(image), 1);
  EXPECT_EQ(image.at(10, 0), 1);
}

}  // namespace
}  // namespace rackdet
