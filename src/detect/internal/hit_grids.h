// The precomputed grids of the template matcher's branch and bound (match_search.cc), all
// over one rectangle of the image and exact (cells outside the image are free):
//
//  - hits: B_tol, the binary image dilated by the hit tolerance (Chebyshev): a template
//    point counts as a hit on a cell where it is 1. strip(l) at (x, y) is the OR of B_tol
//    over the 2^l cells [y, y + 2^l) of column x (l = 0..3, strip(0) = B_tol): bounds for
//    2^l origins of a column at once.
//  - coarse: at (x, y) the OR of B_tol over the 8 x 8 cells [x, x + 8) x [y, y + 8), the
//    level 3 of a max-pyramid (Cartographer's precomputation grids). Stored by x mod 8
//    ("phase"), so that the cells x, x + 8, x + 16, ... are consecutive bytes: one 8-byte
//    load per template point bounds the hits of 8 neighbouring 8 x 8 blocks of origins.
//  - raw: the image itself as 0 or 1, with a margin for the alignment's windows.
//
// Contract: not thread-safe; one per thread. Its buffers are kept between calls, so once
// they have grown to an image's size building allocates nothing. Private to rackdet_detect.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "rackdet/detect/raster.h"

namespace rackdet::internal {

class HitGrids {
 public:
  static constexpr int kBlock = 8;   ///< [cells] the coarse grid's block side: 8 lanes
  static constexpr int kStrips = 4;  ///< strip levels 0..3: 1, 2, 4, 8 rows

  /// Makes the grids exact for template points at the cells [x0, x1] x [y0, y1] (which
  /// may extend past the image) of `image` with `tolerance` [cells] (0..3). Keeps them when
  /// they already are (same image content and tolerance, a rectangle that covers the
  /// request: the rack types of one scan share them). Returns true when rebuilt.
  bool Prepare(const BinaryImage& image, int tolerance, int x0, int y0, int x1, int y1);

  /// strip(l), readable at x in [x0, x1 + 7], y in [y0, y1]; strip(0) is B_tol.
  const std::uint8_t* strip(int l) const { return strips_[static_cast<std::size_t>(l)].data(); }
  std::ptrdiff_t HitIndex(int x, int y) const {
    return std::ptrdiff_t(y - y0_) * hits_stride_ + (x - x0_);
  }
  std::ptrdiff_t hits_stride() const { return hits_stride_; }

  /// The coarse grid at (x, y), readable for x in [x0, x1], y in [y0, y1], with
  /// CoarseIndex(x + 8, y) == CoarseIndex(x, y) + 1 while x + 8 <= x1. An 8-byte load there
  /// stays inside (bytes past x1 mean nothing).
  const std::uint8_t* coarse() const { return coarse_.data(); }
  std::ptrdiff_t CoarseIndex(int x, int y) const {
    const int u = x - x0_;
    return std::ptrdiff_t(y - y0_) * coarse_stride_ + (u % kBlock) * coarse_phase_ + u / kBlock;
  }
  std::ptrdiff_t coarse_stride() const { return coarse_stride_; }

  /// The image as 0 or 1, readable within tolerance + 1 cells of [x0, x1] x [y0, y1], and
  /// an 8-byte load at the left end of such a row.
  const std::uint8_t* raw() const { return raw_.data(); }
  std::ptrdiff_t RawIndex(int x, int y) const {
    return std::ptrdiff_t(y - raw_y0_) * raw_stride_ + (x - raw_x0_);
  }
  std::ptrdiff_t raw_stride() const { return raw_stride_; }
  std::ptrdiff_t raw_size() const { return raw_stride_ * raw_height_; }

 private:
  bool Covers(const BinaryImage& image, int tolerance, int x0, int y0, int x1, int y1) const;
  void CopyRaw(const BinaryImage& image);
  void MarkRow(const BinaryImage& image, int row);
  void PoolCoarseRows();
  void PoolStrips();

  std::vector<std::uint8_t> image_;  ///< the image data they were built from
  int image_width_ = -1, image_height_ = -1, tolerance_ = -1;
  int x0_ = 0, y0_ = 0, x1_ = -1, y1_ = -1;  ///< [cells] the rectangle served
  std::vector<std::uint8_t> strips_[kStrips], coarse_, raw_;
  std::ptrdiff_t hits_stride_ = 0;
  int hits_rows_ = 0;                 ///< rows y0 .. y1 + 7, for the strips below y1
  std::ptrdiff_t coarse_stride_ = 0;  ///< one row: kBlock phases
  std::ptrdiff_t coarse_phase_ = 0;   ///< one phase of a row
  int coarse_rows_ = 0;               ///< image rows y0 - tolerance .. held
  int raw_x0_ = 0, raw_y0_ = 0, raw_width_ = 0, raw_height_ = 0;
  std::ptrdiff_t raw_stride_ = 0;
};

}  // namespace rackdet::internal
