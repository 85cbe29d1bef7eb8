// The 1st classifier (eq. (5), Fig. 2): see template_matcher.h for the score and its options.
//
// Fast path: the image is dilated once per call by the hit tolerance into a padded byte
// array (1 = a hit counts here). For one heading the bytes at t + d_i are summed over the
// template points i for every origin t of a row at once: N contiguous uint8 row additions
// per heading (16 lanes per SSE2 / NEON instruction; hits <= 255), no doubles, no
// per-cell branches. Only the rare cells reaching the hit threshold are looked at further
// (free points, search window, alignment, local maxima).
#include "rackdet/detect/template_matcher.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>

#include "rackdet/core/thread_pool.h"

namespace rackdet {
namespace {

constexpr int kMaxTemplatePoints = 255;  // hits are summed in uint8

int RoundToCell(double v, double resolution) {
  return static_cast<int>(std::floor(v / resolution + 0.5));
}

/// The image dilated by the tolerance, with `pad` free cells around it so that every
/// template point of every origin in the image reads inside the array.
struct DilatedImage {
  int pad = 0;
  int width = 0;   ///< padded
  int height = 0;  ///< padded
  std::vector<std::uint8_t> cells;    ///< 1 within the tolerance of an occupied cell
  std::vector<std::uint8_t> raw;      ///< the binary image itself, padded alike
  std::vector<std::uint8_t> row_any;  ///< 1 if the padded row has any such cell
};

DilatedImage Dilate(const BinaryImage& image, int pad, int tolerance) {
  DilatedImage d;
  d.pad = pad;
  d.width = image.width + 2 * pad;
  d.height = image.height + 2 * pad;
  d.cells.assign(static_cast<std::size_t>(d.width) * d.height, 0);
  d.row_any.assign(static_cast<std::size_t>(d.height), 0);
  d.raw.assign(d.cells.size(), 0);
  for (int row = 0; row < image.height; ++row) {
    const std::uint8_t* src = &image.data[static_cast<std::size_t>(row) * image.width];
    bool any = false;
    for (int col = 0; col < image.width; ++col) {
      if (src[col] == 0) continue;
      any = true;
      d.raw[static_cast<std::size_t>(row + pad) * d.width + col + pad] = 1;
      for (int y = row - tolerance; y <= row + tolerance; ++y) {
        std::uint8_t* dst = &d.cells[static_cast<std::size_t>(y + pad) * d.width + col + pad];
        for (int x = -tolerance; x <= tolerance; ++x) dst[x] = 1;
      }
    }
    if (any) {
      for (int r = row - tolerance; r <= row + tolerance; ++r) d.row_any[static_cast<std::size_t>(r + pad)] = 1;
    }
  }
  return d;
}

/// The cells searched: a bounding box of image cells and, with a prior, a disc.
struct Window {
  int col_min = 0, col_max = -1, row_min = 0, row_max = -1;
  bool disc = false;
  double x = 0.0, y = 0.0, radius_sq = 0.0;

  bool Contains(const BinaryImage& image, int col, int row) const {
    if (col < col_min || col > col_max || row < row_min || row > row_max) return false;
    if (!disc) return true;
    const Point2 c = image.CellCenter(col, row);
    const double ex = c.x() - x, ey = c.y() - y;
    return ex * ex + ey * ey <= radius_sq;
  }
};

Window MakeWindow(const BinaryImage& image, const SearchHint* hint) {
  Window w;
  w.col_max = image.width - 1;
  w.row_max = image.height - 1;
  if (hint == nullptr || !hint->T_sensor_rack) return w;
  const Pose2& prior = *hint->T_sensor_rack;
  w.disc = true;
  w.x = prior.x;
  w.y = prior.y;
  w.radius_sq = hint->radius * hint->radius;
  int c0 = 0, r0 = 0, c1 = 0, r1 = 0;
  image.CellOf(Point2(prior.x - hint->radius, prior.y - hint->radius), &c0, &r0);
  image.CellOf(Point2(prior.x + hint->radius, prior.y + hint->radius), &c1, &r1);
  w.col_min = std::max(w.col_min, c0);
  w.row_min = std::max(w.row_min, r0);
  w.col_max = std::min(w.col_max, c1);
  w.row_max = std::min(w.row_max, r1);
  return w;
}

/// A pose that passed the thresholds, before the per-heading local maximum.
struct Passed {
  int index;  ///< row * width + col
  double score;
};

/// Keeps the poses that are the best within `radius` cells (ties: the lowest index wins,
/// as in Candidate::operator<). `best` is an all-NaN image-sized scratch, left all-NaN.
std::vector<Passed> LocalMaxima(const std::vector<Passed>& passed, int radius, int width,
                                int height, std::vector<double>* best) {
  if (radius <= 0) return passed;
  for (const Passed& p : passed) (*best)[static_cast<std::size_t>(p.index)] = p.score;
  std::vector<Passed> kept;
  for (const Passed& p : passed) {
    const int col = p.index % width, row = p.index / width;
    bool is_max = true;
    for (int r = std::max(0, row - radius); is_max && r <= std::min(height - 1, row + radius);
         ++r) {
      for (int c = std::max(0, col - radius); c <= std::min(width - 1, col + radius); ++c) {
        const int index = r * width + c;
        const double s = (*best)[static_cast<std::size_t>(index)];
        if (s > p.score || (s == p.score && index < p.index)) {  // NaN compares false
          is_max = false;
          break;
        }
      }
    }
    if (is_max) kept.push_back(p);
  }
  for (const Passed& p : passed) {
    (*best)[static_cast<std::size_t>(p.index)] = std::numeric_limits<double>::quiet_NaN();
  }
  return kept;
}

/// The alignment A of header's "alignment bonus" for the origin cell whose centre is
/// `origin` [cells] from the sensor; occupied(x, y) tells whether the cell (x, y) cells
/// from the origin cell is occupied. One function for the fast and the slow path, so both
/// compute the same doubles.
template <typename Occupied>
double Alignment(const HeadingTemplate& h, int tolerance, const Point2& origin, Occupied occupied) {
  const int window = tolerance + 1;  // a leg's cells spill over the tolerance; see them all
  const double scale = 1.0 / ((tolerance + 1.0) * std::sqrt(2.0));
  double sum = 0.0;
  for (const CellOffset& o : h.points) {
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
    // Compared with the centroid of the occupied cells around it: a sub-cell estimate of
    // where the leg was seen (the nearest cell alone biases the heading by a cell's play).
    int sx = 0, sy = 0, n = 0;
    for (int y = o.dy - window; y <= o.dy + window; ++y) {
      for (int x = o.dx - window; x <= o.dx + window; ++x) {
        if (!occupied(x, y)) continue;
        sx += x;
        sy += y;
        ++n;
      }
    }
    if (n == 0) continue;
    const double ex = static_cast<double>(sx) / n - gx, ey = static_cast<double>(sy) / n - gy;
    sum += std::max(0.0, 1.0 - std::sqrt(ex * ex + ey * ey) * scale);
  }
  return sum / static_cast<double>(h.points.size());
}

bool Contains(const std::vector<CellOffset>& offsets, const CellOffset& o) {
  for (const CellOffset& x : offsets) {
    if (x.SameCell(o)) return true;
  }
  return false;
}

void CheckResolution(const BinaryImage& image, const RasterConfig& raster) {
  if (std::fabs(image.resolution - raster.resolution) > 1e-9 * raster.resolution) {
    throw std::invalid_argument("TemplateMatcher: image resolution " +
                                std::to_string(image.resolution) + " m differs from the " +
                                std::to_string(raster.resolution) + " m of its template bank");
  }
}

}  // namespace

TemplateMatcher::TemplateMatcher(const RackModel& rack, int rack_index,
                                 const RasterConfig& raster, const TemplateMatcherConfig& config)
    : rack_name_(rack.name), rack_index_(rack_index), raster_(raster), config_(config) {
  if (rack.legs.empty()) throw std::invalid_argument("TemplateMatcher: rack '" + rack.name + "' has no legs");
  if (rack.symmetry < 1) throw std::invalid_argument("TemplateMatcher: symmetry must be >= 1");
  if (!(raster.resolution > 0.0)) throw std::invalid_argument("TemplateMatcher: resolution must be > 0");
  if (!(config.heading_step > 0.0)) throw std::invalid_argument("TemplateMatcher: heading_step must be > 0");
  if (config.hit_tolerance_cells < 0 || config.hit_tolerance_cells > 3) {
    throw std::invalid_argument("TemplateMatcher: hit_tolerance_cells must be in 0..3");
  }
  if (config.alignment_bonus < 0.0 || (config.alignment_bonus > 0.0 && config.alignment_bonus >= config.beta)) {
    throw std::invalid_argument("TemplateMatcher: alignment_bonus must be in [0, beta)");
  }
  if (config.free_penalty < 0.0) throw std::invalid_argument("TemplateMatcher: free_penalty must be >= 0");
  if (!(config.min_hit_fraction > 0.0 && config.min_hit_fraction <= 1.0)) {
    throw std::invalid_argument("TemplateMatcher: min_hit_fraction must be in (0, 1]");
  }
  if (config.include_panels && !rack.panels.empty() && !(config.panel_spacing > 0.0)) {
    throw std::invalid_argument("TemplateMatcher: panel_spacing must be > 0");
  }
  yaw_period_ = rack.YawPeriod();

  // Reference points q_i in the rack frame: leg centres, then points along the panels.
  Points2 reference;
  for (const RackLeg& leg : rack.legs) reference.push_back(leg.center);
  if (config.include_panels) {
    for (const RackPanel& panel : rack.panels) {
      const double length = (panel.b - panel.a).norm();
      const int n = std::max(1, static_cast<int>(std::ceil(length / config.panel_spacing)));
      for (int i = 0; i <= n; ++i) reference.push_back(panel.a + (panel.b - panel.a) * (double(i) / n));
    }
  }

  // Free points: the middle of each side of the legs' bounding box and its centre, kept
  // only where no leg or panel comes near (so a rack never penalises itself).
  double x0 = rack.legs[0].center.x(), x1 = x0, y0 = rack.legs[0].center.y(), y1 = y0;
  for (const RackLeg& leg : rack.legs) {
    x0 = std::min(x0, leg.center.x());
    x1 = std::max(x1, leg.center.x());
    y0 = std::min(y0, leg.center.y());
    y1 = std::max(y1, leg.center.y());
  }
  const double xm = 0.5 * (x0 + x1), ym = 0.5 * (y0 + y1);
  const double clearance = (2.0 * config.hit_tolerance_cells + 2.0) * raster.resolution;
  Points2 free;
  for (const Point2& f : {Point2(xm, y0), Point2(xm, y1), Point2(x0, ym), Point2(x1, ym), Point2(xm, ym)}) {
    bool clear = true;
    for (const RackLeg& leg : rack.legs) {
      if ((f - leg.center).norm() < 0.5 * leg.size * std::sqrt(2.0) + clearance) clear = false;
    }
    for (const RackPanel& panel : rack.panels) {
      const Point2 ab = panel.b - panel.a;
      const double len_sq = ab.squaredNorm();
      const double s = len_sq > 0.0 ? std::clamp((f - panel.a).dot(ab) / len_sq, 0.0, 1.0) : 0.0;
      if ((f - (panel.a + s * ab)).norm() < clearance) clear = false;
    }
    bool duplicate = false;
    for (const Point2& g : free) duplicate = duplicate || (g - f).norm() < 1e-9;
    if (clear && !duplicate && config.free_penalty > 0.0) free.push_back(f);
  }

  const int headings = std::max(1, static_cast<int>(std::lround(yaw_period_ / config.heading_step)));
  bank_.resize(static_cast<std::size_t>(headings));
  for (int k = 0; k < headings; ++k) {
    HeadingTemplate& h = bank_[static_cast<std::size_t>(k)];
    h.yaw = yaw_period_ * k / headings;
    const Pose2 R(0.0, 0.0, h.yaw);
    auto to_cells = [&](const Point2& q) {
      const Point2 p = R * q;
      CellOffset o;
      o.fx = p.x() / raster.resolution;
      o.fy = p.y() / raster.resolution;
      o.dx = RoundToCell(p.x(), raster.resolution);
      o.dy = RoundToCell(p.y(), raster.resolution);
      return o;
    };
    for (std::size_t i = 0; i < reference.size(); ++i) {
      CellOffset o = to_cells(reference[i]);
      if (i < rack.legs.size()) o.near_face = 0.5 * rack.legs[i].size / raster.resolution;
      if (!Contains(h.points, o)) h.points.push_back(o);
    }
    for (const Point2& q : free) {
      const CellOffset o = to_cells(q);
      if (!Contains(h.points, o) && !Contains(h.free_points, o)) {
        h.free_points.push_back(o);
      }
    }
    const int n = static_cast<int>(h.points.size());
    if (n > kMaxTemplatePoints) {
      throw std::invalid_argument("TemplateMatcher: rack '" + rack.name + "' has " + std::to_string(n) +
                                  " template points, at most 255; raise panel_spacing");
    }
    h.min_hits = std::clamp(static_cast<int>(std::ceil(config.min_hit_fraction * n - 1e-9)), 1, n);
    for (const CellOffset& o : h.points) reach_ = std::max({reach_, std::abs(o.dx), std::abs(o.dy)});
    for (const CellOffset& o : h.free_points) reach_ = std::max({reach_, std::abs(o.dx), std::abs(o.dy)});
  }
}

double TemplateMatcher::ScoreOf(int points, int hits, double alignment, int free_hits) const {
  // Eq. (5) with B^(q_i) = 1, plus the (optional) penalty and alignment terms.
  return config_.alpha * points - config_.beta * (points - hits) - config_.free_penalty * free_hits +
         config_.alignment_bonus * alignment;
}

double TemplateMatcher::AlignmentOf(const BinaryImage& image, int col, int row, const HeadingTemplate& h) const {
  if (config_.alignment_bonus == 0.0) return 0.0;
  return Alignment(h, config_.hit_tolerance_cells, image.CellCenter(col, row) / image.resolution,
                   [&](int x, int y) { return image.Contains(col + x, row + y) && image.at(col + x, row + y) != 0; });
}

double TemplateMatcher::MinScore(const HeadingTemplate& h) const {
  const int n = static_cast<int>(h.points.size());
  return config_.alpha * n - config_.beta * (n - h.min_hits);
}

bool TemplateMatcher::HeadingInWindow(int k, const SearchHint* hint) const {
  if (hint == nullptr || !hint->T_sensor_rack) return true;
  const double d = AngleDiff(bank_[static_cast<std::size_t>(k)].yaw, hint->T_sensor_rack->yaw, yaw_period_);
  return std::fabs(d) <= hint->yaw_window + 1e-12;
}

MatchScore TemplateMatcher::Evaluate(const BinaryImage& image, int col, int row, int heading_index) const {
  const HeadingTemplate& h = bank_[static_cast<std::size_t>(heading_index)];
  const int tol = config_.hit_tolerance_cells;
  // Any occupied cell within the tolerance (Chebyshev) of cell (c, r)?
  auto hit_at = [&](int c, int r) {
    for (int y = r - tol; y <= r + tol; ++y) {
      for (int x = c - tol; x <= c + tol; ++x) {
        if (image.Contains(x, y) && image.at(x, y) != 0) return true;
      }
    }
    return false;
  };
  MatchScore m;
  m.points = static_cast<int>(h.points.size());
  for (const CellOffset& o : h.points) m.hits += hit_at(col + o.dx, row + o.dy) ? 1 : 0;
  for (const CellOffset& o : h.free_points) m.free_hits += hit_at(col + o.dx, row + o.dy) ? 1 : 0;
  m.alignment = AlignmentOf(image, col, row, h);
  m.score = ScoreOf(m.points, m.hits, m.alignment, m.free_hits);
  m.candidate = m.hits >= h.min_hits && m.score >= MinScore(h);
  return m;
}

std::vector<Candidate> TemplateMatcher::Match(const BinaryImage& image, ThreadPool& pool,
                                              const SearchHint* hint) const {
  if (hint != nullptr && !hint->rack.empty() && hint->rack != rack_name_) return {};
  if (image.width <= 0 || image.height <= 0) return {};
  CheckResolution(image, raster_);
  const int tol = config_.hit_tolerance_cells;
  // The alignment looks up to tol + 1 cells around a template point.
  const DilatedImage packed = Dilate(image, reach_ + tol + 1, tol);
  const Window window = MakeWindow(image, hint);
  if (window.col_min > window.col_max || window.row_min > window.row_max) return {};

  const int headings = heading_count();
  std::vector<std::vector<Candidate>> slots(static_cast<std::size_t>(headings));
  // A few chunks per thread, each with its own scratch; headings interleave over the
  // chunks so that a heading window still spreads over threads. Each heading writes only
  // slots[k], so the chunking never changes the result.
  const int chunks = std::min(headings, pool.size() == 1 ? 1 : 4 * pool.size());
  pool.ParallelFor(chunks, [&](int chunk) {
    std::vector<std::uint8_t> acc(static_cast<std::size_t>(window.col_max - window.col_min + 1));
    std::vector<double> best(image.data.size(), std::numeric_limits<double>::quiet_NaN());
    std::vector<std::ptrdiff_t> offsets, free_offsets;
    std::vector<Passed> passed;
    for (int k = chunk; k < headings; k += chunks) {
      if (!HeadingInWindow(k, hint)) continue;
      const HeadingTemplate& h = bank_[static_cast<std::size_t>(k)];
      offsets.clear();
      free_offsets.clear();
      for (const CellOffset& o : h.points) offsets.push_back(std::ptrdiff_t(o.dy) * packed.width + o.dx);
      for (const CellOffset& o : h.free_points) free_offsets.push_back(std::ptrdiff_t(o.dy) * packed.width + o.dx);
      const std::uint8_t threshold = static_cast<std::uint8_t>(h.min_hits);
      const double min_score = MinScore(h);
      const int n = static_cast<int>(h.points.size());
      passed.clear();
      for (int row = window.row_min; row <= window.row_max; ++row) {
        // A row can only hold a candidate if enough template rows have any hit at all.
        int rows_with_hits = 0;
        for (const CellOffset& o : h.points) {
          rows_with_hits += packed.row_any[static_cast<std::size_t>(row + packed.pad + o.dy)];
        }
        if (rows_with_hits < h.min_hits) continue;
        // (Narrowing the columns to the rows' hit spans was tried: ~5 % slower in a room.)
        const int col_lo = window.col_min;
        const int len = window.col_max - window.col_min + 1;
        const std::uint8_t* base = packed.cells.data() + std::ptrdiff_t(row + packed.pad) * packed.width +
                                    packed.pad + col_lo;
        std::uint8_t* a = acc.data();
        {
          const std::uint8_t* src = base + offsets[0];
          for (int j = 0; j < len; ++j) a[j] = src[j];
        }
        for (std::size_t i = 1; i + 1 < offsets.size(); ++i) {
          const std::uint8_t* src = base + offsets[i];
          for (int j = 0; j < len; ++j) a[j] = static_cast<std::uint8_t>(a[j] + src[j]);
        }
        std::uint8_t row_max = a[0];
        if (offsets.size() > 1) {
          const std::uint8_t* src = base + offsets.back();
          for (int j = 0; j < len; ++j) {
            a[j] = static_cast<std::uint8_t>(a[j] + src[j]);
            row_max = std::max(row_max, a[j]);
          }
        } else {
          for (int j = 0; j < len; ++j) row_max = std::max(row_max, a[j]);
        }
        if (row_max < threshold) continue;
        for (int j = 0; j < len; ++j) {
          if (a[j] < threshold) continue;
          const int col = col_lo + j;
          if (!window.Contains(image, col, row)) continue;
          int free_hits = 0;
          for (const std::ptrdiff_t f : free_offsets) free_hits += base[j + f] != 0 ? 1 : 0;
          // Skip the alignment where even a perfect one cannot reach the threshold.
          if (ScoreOf(n, a[j], 1.0, free_hits) < min_score) continue;
          double alignment = 0.0;
          if (config_.alignment_bonus != 0.0) {
            const std::uint8_t* raw = packed.raw.data() + (base - packed.cells.data()) + j;
            alignment = Alignment(h, tol, image.CellCenter(col, row) / image.resolution,
                                  [raw, w = packed.width](int x, int y) { return raw[y * w + x] != 0; });
          }
          const double score = ScoreOf(n, a[j], alignment, free_hits);
          if (score >= min_score) passed.push_back({row * image.width + col, score});
        }
      }
      std::vector<Candidate>& slot = slots[static_cast<std::size_t>(k)];
      for (const Passed& p : LocalMaxima(passed, config_.nms_radius_cells, image.width, image.height, &best)) {
        Candidate c;
        c.rack_index = rack_index_;
        c.col = p.index % image.width;
        c.row = p.index / image.width;
        const Point2 centre = image.CellCenter(c.col, c.row);
        c.T_sensor_rack = Pose2(centre.x(), centre.y(), WrapAngle(h.yaw));
        c.score = p.score;
        c.heading_index = k;
        slot.push_back(c);
      }
    }
  });
  // The sync point: gather the slots, order them, keep the best.
  std::vector<Candidate> all;
  for (const auto& slot : slots) all.insert(all.end(), slot.begin(), slot.end());
  std::sort(all.begin(), all.end());
  if (static_cast<int>(all.size()) > config_.max_candidates) all.resize(static_cast<std::size_t>(std::max(0, config_.max_candidates)));
  return all;
}

std::vector<Candidate> TemplateMatcher::MatchExhaustive(const BinaryImage& image, const SearchHint* hint) const {
  if (hint != nullptr && !hint->rack.empty() && hint->rack != rack_name_) return {};
  if (image.width <= 0 || image.height <= 0) return {};
  CheckResolution(image, raster_);
  const Window window = MakeWindow(image, hint);
  std::vector<Candidate> all;
  const int radius = config_.nms_radius_cells;
  for (int k = 0; k < heading_count(); ++k) {
    if (!HeadingInWindow(k, hint)) continue;
    const HeadingTemplate& h = bank_[static_cast<std::size_t>(k)];
    const int tol = config_.hit_tolerance_cells;
    std::map<std::pair<int, int>, double> scores;  // (row, col) -> score of a passing pose
    for (int row = 0; row < image.height; ++row) {
      for (int col = 0; col < image.width; ++col) {
        if (!window.Contains(image, col, row)) continue;
        // Hits first: the full evaluation only where a candidate is possible.
        int hits = 0;
        for (const CellOffset& o : h.points) {
          bool hit = false;
          for (int y = row + o.dy - tol; y <= row + o.dy + tol && !hit; ++y) {
            for (int x = col + o.dx - tol; x <= col + o.dx + tol && !hit; ++x) {
              hit = image.Contains(x, y) && image.at(x, y) != 0;
            }
          }
          hits += hit ? 1 : 0;
        }
        if (hits < h.min_hits) continue;
        const MatchScore m = Evaluate(image, col, row, k);
        if (m.candidate) scores[{row, col}] = m.score;
      }
    }
    for (const auto& [cell, score] : scores) {
      bool is_max = true;
      for (int dr = -radius; dr <= radius && is_max; ++dr) {
        for (int dc = -radius; dc <= radius && is_max; ++dc) {
          const auto it = scores.find({cell.first + dr, cell.second + dc});
          if (it == scores.end() || it->first == cell) continue;
          if (it->second > score || (it->second == score && it->first < cell)) is_max = false;
        }
      }
      if (!is_max) continue;
      Candidate c;
      c.rack_index = rack_index_;
      c.row = cell.first;
      c.col = cell.second;
      const Point2 centre = image.CellCenter(c.col, c.row);
      c.T_sensor_rack = Pose2(centre.x(), centre.y(), WrapAngle(bank_[static_cast<std::size_t>(k)].yaw));
      c.score = score;
      c.heading_index = k;
      all.push_back(c);
    }
  }
  std::sort(all.begin(), all.end());
  if (static_cast<int>(all.size()) > config_.max_candidates) all.resize(static_cast<std::size_t>(std::max(0, config_.max_candidates)));
  return all;
}

}  // namespace rackdet
