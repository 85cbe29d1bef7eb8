// NearestGrid2: runs of samples, each searched in O(1), listed per grid cell (see the header).
#include "rackdet/core/nearest_grid.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

namespace rackdet {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// [rad] the widest arc run: under 180 degrees, so that its sweep is the short way between
// its ends and a query's angle is inside it when x > 0 and |y| <= x tan_half (VisitArc).
// A round leg's visible half is then one run, not two or more of 90 degrees.
constexpr double kMaxArc = kPi * (170.0 / 180.0);
constexpr double kSafety = 0.8;  // the window conditions hold with 25 % to spare (rounding, AtanUnit)
constexpr double kSlack = 1e-9;        // [m] bounds are widened by this (rounding)
constexpr int kWideWindow = 8;  // an arc's window for queries nearer its centre (FitArc)
constexpr double kMaxCells = 1 << 22;  // a larger grid coarsens its cells

// atan on [-1, 1], |error| < 1e-5 rad (Abramowitz & Stegun 4.4.49); the arc window absorbs it.
inline double AtanUnit(double z) {
  const double z2 = z * z;
  return z *
         (0.9998660 + z2 * (-0.3302995 + z2 * (0.1801410 + z2 * (-0.0851330 + z2 * 0.0208351))));
}

// atan(y / x) for x > 0, |error| < 1e-5 rad: beyond 45 degrees by atan(z) = +-pi/2 -
// atan(1 / z).
inline double AtanRatio(double y, double x) {
  if (std::abs(y) <= x) return AtanUnit(y / x);
  const double a = 0.5 * kPi - AtanUnit(x / std::abs(y));
  return y > 0.0 ? a : -a;
}

// The sine of the turn from step a to step b, or 2 for a turn of 90 degrees or more.
double TurnSine(const Point2& a, const Point2& b) {
  if (!(a.dot(b) > 0.0)) return 2.0;
  return (a.x() * b.y() - a.y() * b.x()) / (a.norm() * b.norm());
}

// Whether step d continues a run that began with step d0 and turns by turn0 (a sine) per
// step: a similar length and a similar turn. Only a grouping heuristic: the fits verify.
bool SimilarStep(const Point2& d0, double turn0, const Point2& d_prev, const Point2& d) {
  const double l0 = d0.norm(), l = d.norm();
  if (!(l >= 0.95 * l0 && l <= 1.05 * l0)) return false;
  return std::abs(TurnSine(d_prev, d) - turn0) <= 0.01 + 0.1 * std::abs(turn0);
}

}  // namespace

NearestGrid2::NearestGrid2(const Points2& points, double max_distance, double cell_size)
    : points_(points), max_distance_(max_distance), cell_(cell_size) {
  if (!(max_distance > 0.0) || !std::isfinite(max_distance) || !(cell_size > 0.0) ||
      !std::isfinite(cell_size)) {
    throw std::invalid_argument("NearestGrid2: max_distance and cell_size must be > 0");
  }
  for (const Point2& p : points_) {
    if (!p.allFinite()) throw std::invalid_argument("NearestGrid2: a point is not finite");
  }
  if (points_.empty()) return;
  double xmin = kInf, xmax = -kInf, ymin = kInf, ymax = -kInf;
  for (const Point2& p : points_) {
    xmin = std::min(xmin, p.x()), xmax = std::max(xmax, p.x());
    ymin = std::min(ymin, p.y()), ymax = std::max(ymax, p.y());
  }
  for (;;) {
    const double margin = max_distance_ + cell_;
    const double nx = std::floor((xmax - xmin + 2.0 * margin) / cell_) + 1.0;
    const double ny = std::floor((ymax - ymin + 2.0 * margin) / cell_) + 1.0;
    if (nx * ny <= kMaxCells) {
      x0_ = xmin - margin, y0_ = ymin - margin;
      nx_ = static_cast<int>(nx), ny_ = static_cast<int>(ny);
      grid_nx_ = nx, grid_ny_ = ny;
      break;
    }
    cell_ *= 2.0;
  }
  inv_cell_ = 1.0 / cell_;
  Cut();
  for (Run& run : runs_) {
    run.x0 = run.y0 = kInf, run.x1 = run.y1 = -kInf;
    for (int j = run.first; j < run.first + run.count; ++j) {
      const Point2& p = points_[static_cast<std::size_t>(j)];
      run.x0 = std::min(run.x0, p.x()), run.x1 = std::max(run.x1, p.x());
      run.y0 = std::min(run.y0, p.y()), run.y1 = std::max(run.y1, p.y());
    }
  }
  BuildGrid();
}

// Splits the points, in order, into maximal groups of similar consecutive steps, and fits
// each (halving a group that fits neither a line nor an arc, down to single points).
void NearestGrid2::Cut() {
  const auto at = [&](int i) -> const Point2& { return points_[static_cast<std::size_t>(i)]; };
  const int end = static_cast<int>(points_.size());
  int i = 0;
  while (i < end) {
    int j = std::min(end, i + 2);  // exclusive end of the group
    if (i + 2 < end) {
      const Point2 d0 = at(i + 1) - at(i), d1 = at(i + 2) - at(i + 1);
      const double turn0 = TurnSine(d0, d1);
      if (d0.norm() > 0.0 && turn0 <= 1.0 && SimilarStep(d0, turn0, d0, d1)) {
        j = i + 3;
        while (j < end && SimilarStep(d0, turn0, at(j - 1) - at(j - 2), at(j) - at(j - 1))) ++j;
      } else {
        j = i + 1;
      }
    }
    // Fit [i, j), halving on failure; `pending` is a small explicit stack of ranges.
    std::vector<std::pair<int, int>> pending{{i, j - i}};
    while (!pending.empty()) {
      const auto [a, n] = pending.back();
      pending.pop_back();
      Run run;
      if (n >= 3 && (FitLine(a, n, &run) || FitArc(a, n, &run))) {
        runs_.push_back(run);
      } else if (n >= 6) {
        pending.push_back({a + n / 2, n - n / 2});  // popped second: keeps the order
        pending.push_back({a, n / 2});
      } else {
        for (int k = a; k < a + n; ++k) {
          Run single;
          single.first = k;
          runs_.push_back(single);
        }
      }
    }
    i = j;
  }
}

void NearestGrid2::SetWindow(int first, int count, int window, Run* run) {
  run->first = first, run->count = count, run->window = window;
  run->span = std::min(2 * window + 1, count);
  run->shift = window;
  run->last_start = count - run->span;
}

// A line run p0 + j v, j = 0 .. n-1, with samples off it by at most eps. If the nearest
// sample j* (distance <= R = max_distance) were outside the window k +- w of the rounded
// projection k, then d_ideal(j*)^2 - d_ideal(k)^2 >= |v|^2 w (w + 1) while the real
// distances differ from the ideal by eps at most, so d_ideal(j*) - d_ideal(k) <= 2 eps and
// |v|^2 w (w + 1) <= 2 eps (d_ideal(j*) + d_ideal(k)) <= 4 eps (R + eps): impossible when
// eps (R + eps) < |v|^2 w (w + 1) / 4.
bool NearestGrid2::FitLine(int first, int count, Run* run) const {
  const Point2& p0 = points_[static_cast<std::size_t>(first)];
  const Point2 v = (points_[static_cast<std::size_t>(first + count - 1)] - p0) / (count - 1);
  const double s2 = v.squaredNorm();
  if (!(s2 > 0.0)) return false;
  double eps = 0.0;
  for (int j = 0; j < count; ++j) {
    eps = std::max(eps, (points_[static_cast<std::size_t>(first + j)] - (p0 + j * v)).norm());
  }
  const double lhs = eps * (max_distance_ + eps);
  for (int w = 1; w <= 2; ++w) {
    if (lhs < kSafety * s2 * w * (w + 1) / 4.0) {
      run->kind = Run::kLine;
      SetWindow(first, count, w, run);
      run->ox = p0.x(), run->oy = p0.y(), run->ax = v.x(), run->ay = v.y();
      run->scale = 1.0 / s2;
      return true;
    }
  }
  return false;
}

// An arc run: samples at equal angular steps d on a circle of radius rho, extent <= 170 deg
// (kMaxArc).
// For a query at distance D >= rho / 2 from the centre, d^2 = D^2 + rho^2 - 2 D rho cos(angle
// to the sample): a sample outside the window k +- w of the nearest-by-angle index k is
// farther in angle by (w + 1/2) d against d / 2, so its ideal d^2 exceeds the best one by
// at least 4 D rho sin((w + 1) d / 2) sin(w d / 2) >= 2 rho^2 sin(...) sin(...); the same
// argument as FitLine's bounds eps. (The window also holds nearer the centre, down to the D
// where the first bound stops exceeding 4 eps (R + eps): near_centre2.) When the query's
// angle falls outside the arc, the windows at both ends are compared (the angle grows from
// each end towards the middle).
bool NearestGrid2::FitArc(int first, int count, Run* run) const {
  const auto at = [&](int j) -> const Point2& {
    return points_[static_cast<std::size_t>(first + j)];
  };
  // The circle through the first, middle and last points, in coordinates relative to the
  // first (better conditioned).
  const Point2 b = at(count / 2) - at(0), c = at(count - 1) - at(0);
  const double det = 2.0 * (b.x() * c.y() - b.y() * c.x());
  if (!(std::abs(det) > 0.0)) return false;
  const Point2 centre = at(0) + Point2(c.y() * b.squaredNorm() - b.y() * c.squaredNorm(),
                                       b.x() * c.squaredNorm() - c.x() * b.squaredNorm()) /
                                    det;
  const double rho = (at(0) - centre).norm();
  if (!(rho > 0.0) || !std::isfinite(rho)) return false;
  // The signed angle swept from the first to the last sample, taken the short way: a run
  // that sweeps more fails the fit below (its samples are not where this angle puts them).
  const Point2 u0 = at(0) - centre, u1 = at(count - 1) - centre;
  const double total = std::atan2(u0.x() * u1.y() - u0.y() * u1.x(), u0.dot(u1));
  const double step = total / (count - 1);  // signed
  if (!(std::abs(total) <= kMaxArc) || !(std::abs(step) > 0.0)) return false;
  const double theta0 = std::atan2(u0.y(), u0.x());
  // Ideal sample j at centre + rho (cos, sin)(theta0 + j step), stepped by a rotation.
  const double cs = std::cos(step), sn = std::sin(step);
  Point2 u(std::cos(theta0), std::sin(theta0));
  double eps = 0.0;
  for (int j = 0; j < count; ++j) {
    eps = std::max(eps, (at(j) - centre - rho * u).norm());
    u = Point2(cs * u.x() - sn * u.y(), sn * u.x() + cs * u.y());
  }
  const double lhs = eps * (max_distance_ + eps);
  const double a = std::abs(step);
  // Window w holds for queries at D from the centre while lhs < D * per_distance(w).
  const auto per_distance = [&](int w) {
    return kSafety * rho * std::sin((w + 1) * a / 2.0) * std::sin(w * a / 2.0);
  };
  // The D below which window w is not proven (never below a thousandth of the radius, where
  // the query's angle is rounding), at most `cap`.
  const auto below = [&](int w, double cap) {
    return std::min(cap, std::max(lhs / per_distance(w), 1e-3 * rho));
  };
  for (int w = 1; w <= 2; ++w) {
    if (lhs < per_distance(w) * rho / 2.0) {
      const double mid = theta0 + 0.5 * total;
      run->kind = Run::kArc;
      SetWindow(first, count, w, run);
      run->ox = centre.x(), run->oy = centre.y();
      run->ax = std::cos(mid), run->ay = std::sin(mid);
      run->scale = 1.0 / a;
      run->turn = step > 0.0 ? 1.0 : -1.0;
      // The window holds for queries at D >= near from the centre, where the bound
      // D rho sin((w + 1) a / 2) sin(w a / 2) (4 D rho ... / 4) still exceeds eps (R + eps)
      // with the margin; near < rho / 2 for every run accepted here, and with the samples
      // on their ideal circle (eps ~ 0) it is tiny. Nearer, the wide window kWideWindow
      // holds down to its own bound (while its angles stay within 180 degrees); nearer
      // still, every sample is compared.
      const double near = below(w, 0.5 * rho);
      run->near_centre2 = near * near;
      run->inner2 = run->near_centre2;
      if ((kWideWindow + 0.5) * a <= kPi && 2 * kWideWindow + 1 < count) {
        const double inner = below(kWideWindow, near);
        run->inner2 = inner * inner;
      }
      run->tan_half = std::tan(0.5 * std::abs(total));
      return true;
    }
  }
  return false;
}

void NearestGrid2::VisitArc(const Run& run, const Point2& q, double* best2, int* best_index) const {
  const double vx = q.x() - run.ox, vy = q.y() - run.oy;
  const double d2 = vx * vx + vy * vy;
  const double x = vx * run.ax + vy * run.ay;
  const double y = run.turn * (vy * run.ax - vx * run.ay);
  const bool inside = x > 0.0 && std::abs(y) <= x * run.tan_half;
  if (d2 < run.near_centre2) {
    if (d2 < run.inner2) {
      for (int j = 0; j < run.count; ++j) Consider(run.first + j, q, best2, best_index);
      return;
    }
    // The wide window (FitArc): 2 kWideWindow + 1 samples, fewer than the run's.
    constexpr int span = 2 * kWideWindow + 1;
    const int last = run.count - span;
    if (inside) {
      const double t = AtanRatio(y, x) * run.scale + 0.5 * (run.count - 1);
      CompareSpan(run, ClampedStart(t - kWideWindow, last), span, q, best2, best_index);
    } else {
      CompareSpan(run, 0, span, q, best2, best_index);
      CompareSpan(run, last, span, q, best2, best_index);
    }
    return;
  }
  if (inside) {
    const double t = AtanRatio(y, x) * run.scale + 0.5 * (run.count - 1);
    Compare(run, WindowStart(run, t), q, best2, best_index);
  } else {
    Compare(run, 0, q, best2, best_index);
    Compare(run, static_cast<int>(run.last_start), q, best2, best_index);
  }
}

void NearestGrid2::BuildGrid() {
  // A cell lists a run when the distance between the cell's square and the run's box is at
  // most max_distance: the run holding q's nearest point p* (|q - p*| <= max_distance) is
  // listed for q's cell, p* being in its box.
  struct Candidate {
    int cell, run;
    double d2;  // [m^2] squared distance between the cell's square and the run's box
  };
  const double reach2 = (max_distance_ + kSlack) * (max_distance_ + kSlack);
  std::vector<Candidate> found;
  found.reserve(64 * runs_.size());
  std::vector<std::uint32_t> start(static_cast<std::size_t>(nx_) * ny_ + 1, 0);
  const auto gap = [](double a0, double a1, double b0, double b1) {
    return std::max({0.0, a0 - b1, b0 - a1});
  };
  for (int r = 0; r < static_cast<int>(runs_.size()); ++r) {
    const Run& run = runs_[static_cast<std::size_t>(r)];
    const auto cell_of = [&](double v, double origin) {
      return static_cast<int>(std::floor((v - origin) * inv_cell_));
    };
    const int i0 = std::max(0, cell_of(run.x0 - max_distance_, x0_));
    const int i1 = std::min(nx_ - 1, cell_of(run.x1 + max_distance_, x0_));
    const int j0 = std::max(0, cell_of(run.y0 - max_distance_, y0_));
    const int j1 = std::min(ny_ - 1, cell_of(run.y1 + max_distance_, y0_));
    for (int j = j0; j <= j1; ++j) {
      const double cy = y0_ + j * cell_;
      const double dy = gap(run.y0, run.y1, cy, cy + cell_);
      for (int i = i0; i <= i1; ++i) {
        const double cx = x0_ + i * cell_;
        const double dx = gap(run.x0, run.x1, cx, cx + cell_);
        const double d2 = dx * dx + dy * dy;
        if (d2 > reach2) continue;
        found.push_back({j * nx_ + i, r, d2});
        ++start[static_cast<std::size_t>(j * nx_ + i) + 1];
      }
    }
  }
  // Bucket by cell (counting sort); in each cell the nearest box first, ties by run index.
  for (std::size_t c = 1; c < start.size(); ++c) start[c] += start[c - 1];
  std::vector<Candidate> by_cell(found.size());
  {
    std::vector<std::uint32_t> next(start.begin(), start.end() - 1);
    for (const Candidate& f : found) by_cell[next[static_cast<std::size_t>(f.cell)]++] = f;
  }
  cell_begin_ = start;
  cell_lower2_.assign(start.size() - 1, kInf);
  cell_runs_.resize(by_cell.size());
  for (std::size_t c = 0; c + 1 < start.size(); ++c) {
    const auto first = by_cell.begin() + start[c], last = by_cell.begin() + start[c + 1];
    if (first == last) continue;
    for (auto it = first + 1; it < last; ++it) {  // insertion sort: a cell lists a few runs
      const Candidate v = *it;
      auto hole = it;
      for (; hole > first &&
             (v.d2 < (hole - 1)->d2 || (v.d2 == (hole - 1)->d2 && v.run < (hole - 1)->run));
           --hole) {
        *hole = *(hole - 1);
      }
      *hole = v;
    }
    // Less a hair: a query rounded into the cell may lie a rounding error outside it.
    const double lower = std::max(0.0, std::sqrt(first->d2) - kSlack);
    cell_lower2_[c] = lower * lower;
    for (auto it = first; it != last; ++it) {
      cell_runs_[static_cast<std::size_t>(it - by_cell.begin())] =
          static_cast<std::uint32_t>(it->run);
    }
  }
}

int NearestGrid2::Count(Run::Kind kind) const {
  return static_cast<int>(
      std::count_if(runs_.begin(), runs_.end(), [kind](const Run& r) { return r.kind == kind; }));
}

}  // namespace rackdet
