// Exact nearest-point lookup within a bounded distance, for the ICP's correspondence search
// (paper eq. (7)) against a densely sampled reference surface: a few dozen instructions a
// query, no allocation, and cheap to build at start-up.
//
// Why not a grid of candidate points: a reference view samples each face every millimetre,
// so the Voronoi cell of a sample is a strip 1 mm wide reaching out to the association
// distance; cells listing the points that can be nearest need to be very fine or hold long
// lists, and computing those lists costs more than the whole start-up budget. Instead the
// points are cut, in their given order, into runs whose nearest sample is computed directly:
//   - a line run: samples p0 + j v (a leg face, a panel): project, round, and compare the
//     samples within a proven window of the rounded index;
//   - an arc run: samples at equal angular steps on a circle, at most 170 degrees of it (a
//     round leg): the query's angle about the centre gives the index the same way; a query
//     very near the centre, where the samples' deviations could hide the nearest, compares
//     them all;
//   - a single point: anything else (an irregular cloud still works, only slower).
// A run is accepted only if its samples lie close enough to the ideal line or arc that the
// window provably holds its nearest sample (FitLine, FitArc in nearest_grid.cc). A coarse
// grid lists, per cell, the runs whose bounding box is within max_distance of the cell; a
// query reads its cell, skips the runs whose box is farther than the best point so far, and
// searches the others (usually one).
//
// The k-d tree (kdtree.h) answers the unbounded question; tests check that this lookup
// returns the point brute force and the k-d tree return.
#pragma once

#include <cstdint>
#include <vector>

#include "rackdet/core/kdtree.h"
#include "rackdet/core/types.h"

namespace rackdet {

/// Nearest point to a query among a fixed point set, when it lies within max_distance.
///
/// Contract: built once in the constructor and never modified; Nearest() is const, does not
/// allocate, and may be called from any number of threads at once. Exact: whenever the
/// nearest point of the set is within the query's max_distance, it is returned with its
/// squared distance computed as |q - p|^2 (the same bits as brute force); among points at
/// exactly the same distance any one may be returned. Otherwise the result is {-1, inf}, or
/// a point beyond max_distance by at most 1e-9 relative: callers needing the hard bound
/// compare the distance.
class NearestGrid2 {
 public:
  /// `max_distance` [m] bounds every query (> 0); `cell_size` [m] is the grid's cell.
  /// Throws std::invalid_argument on a non-finite point or a bad size.
  NearestGrid2(const Points2& points, double max_distance, double cell_size = 0.05);

  /// The nearest point within `max_distance` [m] (>= 0, clamped to the built bound).
  KdTree2::Neighbor Nearest(const Point2& query, double max_distance) const;  // inline below
  KdTree2::Neighbor Nearest(const Point2& query) const { return Nearest(query, max_distance_); }

  double max_distance() const { return max_distance_; }  ///< [m]
  std::size_t size() const { return points_.size(); }
  int line_runs() const { return Count(Run::kLine); }
  int arc_runs() const { return Count(Run::kArc); }
  int single_points() const { return Count(Run::kPoint); }

 private:
  // Plain doubles, not Point2: a vector of structs holding Eigen types needs alignment.
  struct Run {
    enum Kind : std::uint8_t { kPoint, kLine, kArc };
    double x0 = 0.0, x1 = 0.0, y0 = 0.0, y1 = 0.0;  // [m] bounding box of its points
    Kind kind = kPoint;
    int first = 0;  // index of its first point
    int count = 1;  // points first .. first + count - 1
    // Compared around a computed index k: the `span` = min(2 w + 1, count) samples from
    // clamp(k - w, 0, count - span), which hold k - w .. k + w (w = `window`).
    int window = 0;
    int span = 1;
    double shift = 0.0;       // w
    double last_start = 0.0;  // count - span
    // Line: sample j ideally at (ox, oy) + j (ax, ay); scale = 1 / |(ax, ay)|^2.
    // Arc: centre (ox, oy), (ax, ay) the unit direction of its middle, sample j ideally at
    // angle turn * (j - (count - 1) / 2) / scale from it (turn = +1 counter-clockwise, -1
    // clockwise), near_centre2: below it from the centre every sample is compared (at most
    // (radius / 2)^2, see FitArc), tan_half = tan(half its extent).
    double ox = 0.0, oy = 0.0, ax = 0.0, ay = 0.0;
    double scale = 0.0;
    double turn = 1.0;
    double near_centre2 = 0.0;
    double inner2 = 0.0;  // nearer than near_centre2: the wide window down to this, then all
    double tan_half = 0.0;
  };

  static void SetWindow(int first, int count, int window, Run* run);
  void Cut();
  bool FitLine(int first, int count, Run* run) const;
  bool FitArc(int first, int count, Run* run) const;
  void BuildGrid();
  /// Lower *best2 / *best_index to the run's nearest sample if that is nearer.
  void VisitLine(const Run& run, const Point2& q, double* best2, int* best_index) const;
  void VisitArc(const Run& run, const Point2& q, double* best2, int* best_index) const;
  /// The same for the run's `span` samples from `start`.
  void Compare(const Run& run, int start, const Point2& q, double* best2, int* best_index) const;
  /// The same for `span` samples from `start`.
  void CompareSpan(const Run& run, int start, int span, const Point2& q, double* best2,
                   int* best_index) const {
    for (int j = 0; j < span; ++j) Consider(run.first + start + j, q, best2, best_index);
  }
  void Consider(int index, const Point2& q, double* best2, int* best_index) const;
  static int WindowStart(const Run& run, double t);
  /// c clamped to [0, last], rounded: a window's first sample.
  static int ClampedStart(double c, double last) {
    return static_cast<int>((c < 0.0 ? 0.0 : (c > last ? last : c)) + 0.5);
  }
  int Count(Run::Kind kind) const;

  Points2 points_;
  std::vector<Run> runs_;
  double max_distance_ = 0.0;  // [m]
  // The grid: cell (i, j) covers [x0 + i h, x0 + (i + 1) h) x [y0 + j h, ...), c = j nx + i.
  // Its runs are cell_runs_[cell_begin_[c] .. cell_begin_[c + 1] - 1], nearest box first;
  // cell_lower2_[c] [m^2] bounds |q - p|^2 from below over its queries and its runs' points
  // (the other points are farther than max_distance from the cell).
  double x0_ = 0.0, y0_ = 0.0, cell_ = 0.0, inv_cell_ = 0.0;
  int nx_ = 0, ny_ = 0;
  double grid_nx_ = 0.0, grid_ny_ = 0.0;  // nx_, ny_
  std::vector<std::uint32_t> cell_begin_;
  std::vector<double> cell_lower2_;
  std::vector<std::uint32_t> cell_runs_;
};

// Inline: a query runs for every scan point of every ICP iteration.

inline void NearestGrid2::Consider(int index, const Point2& q, double* best2,
                                   int* best_index) const {
  // |q - p|^2 in the order brute force and FLANN compute it: equal inputs, equal bits.
  const Point2& p = points_[static_cast<std::size_t>(index)];
  const double dx = q.x() - p.x(), dy = q.y() - p.y();
  const double d2 = dx * dx + dy * dy;
  if (d2 < *best2) {
    *best2 = d2;
    *best_index = index;
  }
}

// The first of the `span` samples compared around index t (rounded): see Run::span.
inline int NearestGrid2::WindowStart(const Run& run, double t) {
  return ClampedStart(t - run.shift, run.last_start);
}

inline void NearestGrid2::Compare(const Run& run, int start, const Point2& q, double* best2,
                                  int* best_index) const {
  const int first = run.first + start;
  if (run.span == 3) {  // the usual windows, unrolled
    Consider(first, q, best2, best_index);
    Consider(first + 1, q, best2, best_index);
    Consider(first + 2, q, best2, best_index);
    return;
  }
  if (run.span == 5) {
    Consider(first, q, best2, best_index);
    Consider(first + 1, q, best2, best_index);
    Consider(first + 2, q, best2, best_index);
    Consider(first + 3, q, best2, best_index);
    Consider(first + 4, q, best2, best_index);
    return;
  }
  CompareSpan(run, start, run.span, q, best2, best_index);
}

inline void NearestGrid2::VisitLine(const Run& run, const Point2& q, double* best2,
                                    int* best_index) const {
  const double t = ((q.x() - run.ox) * run.ax + (q.y() - run.oy) * run.ay) * run.scale;
  Compare(run, WindowStart(run, t), q, best2, best_index);
}

inline KdTree2::Neighbor NearestGrid2::Nearest(const Point2& query, double max_distance) const {
  KdTree2::Neighbor out;
  const double qx = query.x(), qy = query.y();
  const double fx = (qx - x0_) * inv_cell_, fy = (qy - y0_) * inv_cell_;
  // Outside the grid every point is farther than max_distance; NaN fails these too (and an
  // empty set has no cells).
  if (!(fx >= 0.0 && fy >= 0.0 && fx < grid_nx_ && fy < grid_ny_)) return out;
  const std::size_t cell =
      static_cast<std::size_t>(static_cast<int>(fy) * nx_ + static_cast<int>(fx));
  const double r = max_distance < max_distance_ ? max_distance : max_distance_;
  double best2 = r * r * (1.0 + 1e-9);
  if (cell_lower2_[cell] >= best2) return out;
  int best = -1;
  const std::uint32_t end = cell_begin_[cell + 1];
  for (std::uint32_t e = cell_begin_[cell]; e < end; ++e) {
    const Run& run = runs_[cell_runs_[e]];
    // Distance to the run's box: a lower bound of the distance to its points (the same
    // subtractions as Consider's, so it never exceeds the squared distance computed there).
    const double ex = qx - run.x1 > run.x0 - qx ? qx - run.x1 : run.x0 - qx;
    const double ey = qy - run.y1 > run.y0 - qy ? qy - run.y1 : run.y0 - qy;
    const double dx = ex > 0.0 ? ex : 0.0, dy = ey > 0.0 ? ey : 0.0;
    if (dx * dx + dy * dy >= best2) continue;
    if (run.kind == Run::kLine) {
      VisitLine(run, query, &best2, &best);
    } else if (run.kind == Run::kArc) {
      VisitArc(run, query, &best2, &best);
    } else {
      Consider(run.first, query, &best2, &best);
    }
  }
  if (best >= 0) out = {best, best2};
  return out;
}

}  // namespace rackdet
