#include "detect/internal/hit_grids.h"

#include <algorithm>
#include <cstring>

namespace rackdet::internal {
namespace {

// Byte stores may alias anything, so the loops below take their bounds as locals (with a
// member as the bound the compiler reloads it after every store and cannot vectorise),
// and rows are cleared and copied one at a time: short rows keep every memset a few
// vector stores.
void OrOf(std::uint8_t* out, const std::uint8_t* a, const std::uint8_t* b, std::ptrdiff_t n) {
  // n is a multiple of 16; out may be a.
  for (std::ptrdiff_t i = 0; i < n; i += 16) {
    std::uint64_t x[2], y[2];
    std::memcpy(x, a + i, sizeof(x));
    std::memcpy(y, b + i, sizeof(y));
    x[0] |= y[0];
    x[1] |= y[1];
    std::memcpy(out + i, x, sizeof(x));
  }
}

void CopyOccupied(std::uint8_t* dst, const std::uint8_t* src, std::ptrdiff_t n) {
  for (std::ptrdiff_t i = 0; i < n; ++i) dst[i] = src[i] != 0 ? 1 : 0;
}

void ClearRows(std::uint8_t* data, std::ptrdiff_t stride, int rows) {
  for (int y = 0; y < rows; ++y)
    std::memset(data + std::ptrdiff_t(y) * stride, 0, static_cast<std::size_t>(stride));
}

std::ptrdiff_t RoundUp16(std::ptrdiff_t n) { return (n + 15) / 16 * 16; }

}  // namespace

bool HitGrids::Covers(const BinaryImage& image, int tolerance, int x0, int y0, int x1,
                      int y1) const {
  if (tolerance != tolerance_ || image.width != image_width_ || image.height != image_height_) {
    return false;
  }
  if (x0 < x0_ || y0 < y0_ || x1 > x1_ || y1 > y1_) return false;
  return image.data == image_;  // last: a byte compare of the whole image
}

bool HitGrids::Prepare(const BinaryImage& image, int tolerance, int x0, int y0, int x1, int y1) {
  if (Covers(image, tolerance, x0, y0, x1, y1)) return false;
  image_.resize(image.data.size());
  for (std::size_t i = 0; i < image_.size(); i += static_cast<std::size_t>(image.width)) {
    std::memcpy(image_.data() + i, image.data.data() + i, static_cast<std::size_t>(image.width));
  }
  image_width_ = image.width;
  image_height_ = image.height;
  tolerance_ = tolerance;
  x0_ = x0;
  y0_ = y0;
  x1_ = x1;
  y1_ = y1;
  const int rows = y1 - y0 + 1;
  hits_stride_ = RoundUp16(x1 - x0 + kBlock);  // an 8-byte load at x1 stays inside
  hits_rows_ = rows + kBlock - 1;
  for (std::vector<std::uint8_t>& s : strips_)
    s.resize(static_cast<std::size_t>(hits_stride_) * hits_rows_);
  ClearRows(strips_[0].data(), hits_stride_, hits_rows_);
  coarse_phase_ = ((x1 - x0) / kBlock + 2) / 2 * 2;  // >= (x1 - x0) / 8 + 1; even: rows of 16
  coarse_stride_ = kBlock * coarse_phase_;
  coarse_rows_ = rows + kBlock - 1 + 2 * tolerance;
  coarse_.resize(static_cast<std::size_t>(coarse_stride_) * coarse_rows_ +
                 kBlock);  // a load's slack
  ClearRows(coarse_.data(), coarse_stride_, coarse_rows_);
  raw_x0_ = x0 - tolerance - 1;
  raw_y0_ = y0 - tolerance - 1;
  raw_width_ = x1 - x0 + 3 + 2 * tolerance + kBlock;  // an 8-byte load at the window's start
  raw_height_ = rows + 2 + 2 * tolerance;
  raw_stride_ = raw_width_;
  raw_.resize(static_cast<std::size_t>(raw_stride_) * raw_height_);
  CopyRaw(image);
  const int row_lo = std::max(0, y0 - tolerance);
  const int row_hi = std::min(image.height - 1, y0 - tolerance + coarse_rows_ - 1);
  for (int row = row_lo; row <= row_hi; ++row) MarkRow(image, row);
  PoolCoarseRows();
  PoolStrips();
  return true;
}

void HitGrids::CopyRaw(const BinaryImage& image) {
  const int col_lo = std::max(0, raw_x0_),
            col_hi = std::min(image.width - 1, raw_x0_ + raw_width_ - 1);
  for (int y = 0; y < raw_height_; ++y) {
    std::uint8_t* dst = raw_.data() + std::ptrdiff_t(y) * raw_stride_;
    const int row = raw_y0_ + y;
    if (row < 0 || row >= image.height || col_lo > col_hi) {
      std::memset(dst, 0, static_cast<std::size_t>(raw_stride_));
      continue;
    }
    const int left = col_lo - raw_x0_, width = col_hi - col_lo + 1;
    std::memset(dst, 0, static_cast<std::size_t>(left));
    CopyOccupied(dst + left, image.data.data() + std::ptrdiff_t(row) * image.width + col_lo, width);
    std::memset(dst + left + width, 0, static_cast<std::size_t>(raw_stride_ - left - width));
  }
}

void HitGrids::MarkRow(const BinaryImage& image, int row) {
  // An occupied cell u (columns from x0) makes B_tol 1 on [u - tol, u + tol] in the rows
  // within tol, and the coarse grid's blocks starting at s in [u - 7 - tol, u + tol] in
  // this row (the rows are pooled afterwards). Runs already marked in this row are
  // skipped, so a wall costs about one store per cell.
  const int tol = tolerance_;
  const int hy_lo = std::max(row - tol, y0_), hy_hi = std::min(row + tol, y0_ + hits_rows_ - 1);
  const std::ptrdiff_t hits_stride = hits_stride_;
  std::uint8_t* hits = hy_lo <= hy_hi ? strips_[0].data() + HitIndex(x0_, hy_lo) : nullptr;
  const int hits_last = static_cast<int>(hits_stride) - 1;
  const int coarse_last = static_cast<int>(coarse_stride_) - 1;  // last block start s
  const std::ptrdiff_t phase = coarse_phase_;
  std::uint8_t* coarse = coarse_.data() + std::ptrdiff_t(row - (y0_ - tol)) * coarse_stride_;
  const int x0 = x0_;
  auto mark = [&](int u, int* hits_done, int* coarse_done) {
    if (hits != nullptr) {
      const int lo = std::max({u - tol, *hits_done + 1, 0}), hi = std::min(u + tol, hits_last);
      if (lo <= hi) {
        for (int y = 0; y <= hy_hi - hy_lo; ++y) {
          std::uint8_t* run = hits + std::ptrdiff_t(y) * hits_stride;
          for (int x = lo; x <= hi; ++x) run[x] = 1;  // a few cells: no memset call
        }
        *hits_done = hi;
      }
    }
    const int lo = std::max({u - (kBlock - 1) - tol, *coarse_done + 1, 0});
    const int hi = std::min(u + tol, coarse_last);
    for (int s = lo; s <= hi; ++s) coarse[(s % kBlock) * phase + s / kBlock] = 1;
    *coarse_done = std::max(*coarse_done, hi);
  };
  const int col_lo = std::max(0, x0 - tol);
  const int col_hi =
      std::min(image.width - 1, x0 + std::max(hits_last, coarse_last + kBlock - 1) + tol);
  const std::uint8_t* src = image.data.data() + std::ptrdiff_t(row) * image.width;
  int hits_done = -1 - tol, coarse_done = -kBlock - tol;  // the last u marked
  int col = col_lo;
  for (; col + 8 <= col_hi + 1; col += 8) {  // the image is mostly free: 8 cells at a time
    std::uint64_t word = 0;
    std::memcpy(&word, src + col, sizeof(word));
    if (word == 0) continue;
    for (int b = 0; b < 8; ++b) {
      if (src[col + b] != 0) mark(col + b - x0, &hits_done, &coarse_done);
    }
  }
  for (; col <= col_hi; ++col) {
    if (src[col] != 0) mark(col - x0, &hits_done, &coarse_done);
  }
}

void HitGrids::PoolCoarseRows() {
  // Each row holds the OR over its block's columns; OR-ing rows [b, b + 8 + 2 tol) gives
  // the block's rows [y, y + 8) dilated by tol. Doubling passes, in place (row b + shift
  // is still unchanged when row b reads it).
  std::uint8_t* data = coarse_.data();
  const std::ptrdiff_t stride = coarse_stride_;
  const int rows = coarse_rows_;
  auto pass = [data, stride, rows](int shift) {
    for (int b = 0; b + shift < rows; ++b) {
      std::uint8_t* row = data + std::ptrdiff_t(b) * stride;
      OrOf(row, row, row + std::ptrdiff_t(shift) * stride, stride);
    }
  };
  pass(1);
  pass(2);
  pass(4);
  if (tolerance_ > 0) pass(2 * tolerance_);
}

void HitGrids::PoolStrips() {
  // strip(l) = strip(l - 1) | strip(l - 1) 2^(l-1) rows down; the last rows, whose strips
  // reach past the rows held, are never read.
  const std::ptrdiff_t stride = hits_stride_;
  for (int l = 1; l < kStrips; ++l) {
    const std::uint8_t* in = strips_[l - 1].data();
    std::uint8_t* out = strips_[l].data();
    const int shift = 1 << (l - 1);
    for (int y = 0; y + shift < hits_rows_; ++y) {
      OrOf(out + std::ptrdiff_t(y) * stride, in + std::ptrdiff_t(y) * stride,
           in + std::ptrdiff_t(y + shift) * stride, stride);
    }
  }
}

}  // namespace rackdet::internal
