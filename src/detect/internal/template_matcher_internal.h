// What the template matcher's three searches share (the branch and bound of Match, the
// dense row correlation of MatchDense, the pose-by-pose MatchExhaustive): the score, the
// search window and the alignment, written once so that all three compute the same doubles.
// Private to rackdet_detect.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

#include "rackdet/core/types.h"
#include "rackdet/detect/raster.h"
#include "rackdet/detect/template_matcher.h"

namespace rackdet::internal {

constexpr int kMaxTemplatePoints = 255;  // hits are summed in uint8

/// Eq. (5) with B^(q_i) = 1, plus the (optional) penalty and alignment terms. Monotone in
/// each argument in floating point too (each operation is), which the search's bounds use.
inline double Eq5Score(const TemplateMatcherConfig& c, int points, int hits, double alignment,
                       int free_hits) {
  return c.alpha * points - c.beta * (points - hits) - c.free_penalty * free_hits +
         c.alignment_bonus * alignment;
}

/// The score a candidate needs: eq. (5) at the hit threshold.
inline double Eq5MinScore(const TemplateMatcherConfig& c, const HeadingTemplate& h) {
  const int n = static_cast<int>(h.points.size());
  return c.alpha * n - c.beta * (n - h.min_hits);
}

/// The cells searched: a bounding box of image cells and, with a prior, a disc.
struct SearchWindow {
  int col_min = 0, col_max = -1, row_min = 0, row_max = -1;
  bool disc = false;
  double x = 0.0, y = 0.0, radius_sq = 0.0;  ///< [m], [m^2]

  bool empty() const { return col_min > col_max || row_min > row_max; }
  bool Contains(const BinaryImage& image, int col, int row) const {
    if (col < col_min || col > col_max || row < row_min || row > row_max) return false;
    if (!disc) return true;
    const Point2 c = image.CellCenter(col, row);
    const double ex = c.x() - x, ey = c.y() - y;
    return ex * ex + ey * ey <= radius_sq;
  }
};

SearchWindow MakeSearchWindow(const BinaryImage& image, const SearchHint* hint);

/// Whether heading k is searched under `hint` (all are without a prior pose).
bool HeadingInWindow(const TemplateMatcher& m, int k, const SearchHint* hint);

/// Throws std::invalid_argument when the image's resolution is not the bank's.
void CheckResolution(const BinaryImage& image, const RasterConfig& raster);

/// The candidate of heading k at an origin cell.
Candidate MakeCandidate(const TemplateMatcher& m, const BinaryImage& image, int col, int row, int k,
                        double score);

/// The occupied cells of a window: their count and the sums of their coordinates.
struct WindowSums {
  int n = 0;
  int sx = 0, sy = 0;  ///< [cells]
};

/// The alignment A of the header's "alignment bonus" for the origin cell whose centre is
/// `origin` [cells] from the sensor. sums(x0, y0, x1, y1) gives the WindowSums of the cells
/// [x0, x1] x [y0, y1], in cells from the origin cell. One function for every search, so
/// all compute the same doubles. After each template point, reachable(a) is told an upper
/// bound a of the result (the points left counted as perfect: the sum only grows by terms
/// <= 1, and floating-point addition and division are monotone); when it returns false the
/// computation stops and returns NaN.
template <typename Sums, typename Reachable>
double AlignmentFromSums(const HeadingTemplate& h, int tolerance, const Point2& origin, Sums sums,
                         Reachable reachable) {
  const int window = tolerance + 1;  // a leg's cells spill over the tolerance; see them all
  const double scale = 1.0 / ((tolerance + 1.0) * std::sqrt(2.0));
  const double points = static_cast<double>(h.points.size());
  double sum = 0.0;
  for (std::size_t i = 0; i < h.points.size(); ++i) {
    const CellOffset& o = h.points[i];
    // Compared with the centroid of the occupied cells around it: a sub-cell estimate of
    // where the leg was seen (the nearest cell alone biases the heading by a cell's play).
    const WindowSums w = sums(o.dx - window, o.dy - window, o.dx + window, o.dy + window);
    if (w.n > 0) {
      // Where the sensor (at (0, 0)) sees this point: for a leg, its face nearest to it.
      double gx = o.fx, gy = o.fy;
      if (o.near_face > 0.0) {
        const double px = origin.x() + gx, py = origin.y() + gy;
        const double norm = std::sqrt(px * px + py * py);
        if (norm > o.near_face) {
          gx -= o.near_face * px / norm;
          gy -= o.near_face * py / norm;
        }
      }
      const double ex = static_cast<double>(w.sx) / w.n - gx,
                   ey = static_cast<double>(w.sy) / w.n - gy;
      sum += std::max(0.0, 1.0 - std::sqrt(ex * ex + ey * ey) * scale);
    }
    double bound = sum;
    for (std::size_t j = i + 1; j < h.points.size(); ++j) bound += 1.0;
    if (!reachable(bound / points)) return std::numeric_limits<double>::quiet_NaN();
  }
  return sum / points;
}

/// The alignment with occupied(x, y) telling whether the cell (x, y) cells from the origin
/// cell is occupied, computed to the end.
template <typename Occupied>
double Alignment(const HeadingTemplate& h, int tolerance, const Point2& origin, Occupied occupied) {
  auto sums = [&occupied](int x0, int y0, int x1, int y1) {
    WindowSums w;
    for (int y = y0; y <= y1; ++y) {
      for (int x = x0; x <= x1; ++x) {
        if (!occupied(x, y)) continue;
        w.sx += x;
        w.sy += y;
        ++w.n;
      }
    }
    return w;
  };
  return AlignmentFromSums(h, tolerance, origin, sums, [](double) { return true; });
}

/// Alignment on the image itself (cells outside it are free).
inline double AlignmentOnImage(const TemplateMatcher& m, const BinaryImage& image, int col, int row,
                               const HeadingTemplate& h) {
  if (m.config().alignment_bonus == 0.0) return 0.0;
  return Alignment(h, m.config().hit_tolerance_cells, image.CellCenter(col, row) / image.resolution,
                   [&](int x, int y) {
                     return image.Contains(col + x, row + y) && image.at(col + x, row + y) != 0;
                   });
}

}  // namespace rackdet::internal
