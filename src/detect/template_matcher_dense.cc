// The template matcher's previous search, kept as the reference of Match's branch and
// bound (template_matcher_test) and for benchmarks: every origin of every heading.
//
// The image is dilated once per call by the hit tolerance into a padded byte array (1 = a
// hit counts here). For one heading the bytes at t + d_i are summed over the template
// points i for every origin t of a row at once: N contiguous uint8 row additions per
// heading (16 lanes per SSE2 / NEON instruction; hits <= 255), no doubles, no per-cell
// branches. Only the rare cells reaching the hit threshold are looked at further (free
// points, search window, alignment, local maxima).
#include <algorithm>
#include <cstdint>
#include <limits>
#include <vector>

#include "detect/internal/template_matcher_internal.h"
#include "rackdet/core/thread_pool.h"
#include "rackdet/detect/template_matcher.h"

namespace rackdet {
namespace {

using internal::Alignment;
using internal::Eq5MinScore;
using internal::HeadingInWindow;
using internal::MakeSearchWindow;
using internal::SearchWindow;

/// The image dilated by the tolerance, with `pad` free cells around it so that every
/// template point of every origin in the image reads inside the array.
struct DilatedImage {
  int pad = 0;
  int width = 0;                      ///< padded
  int height = 0;                     ///< padded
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
      for (int r = row - tolerance; r <= row + tolerance; ++r)
        d.row_any[static_cast<std::size_t>(r + pad)] = 1;
    }
  }
  return d;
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

}  // namespace

std::vector<Candidate> TemplateMatcher::MatchDense(const BinaryImage& image, ThreadPool& pool,
                                                   const SearchHint* hint) const {
  if (!Searchable(image, hint)) return {};
  const int tol = config_.hit_tolerance_cells;
  // The alignment looks up to tol + 1 cells around a template point.
  const DilatedImage packed = Dilate(image, reach_ + tol + 1, tol);
  const SearchWindow window = MakeSearchWindow(image, hint);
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
      if (!HeadingInWindow(*this, k, hint)) continue;
      const HeadingTemplate& h = bank_[static_cast<std::size_t>(k)];
      offsets.clear();
      free_offsets.clear();
      for (const CellOffset& o : h.points)
        offsets.push_back(std::ptrdiff_t(o.dy) * packed.width + o.dx);
      for (const CellOffset& o : h.free_points)
        free_offsets.push_back(std::ptrdiff_t(o.dy) * packed.width + o.dx);
      const std::uint8_t threshold = static_cast<std::uint8_t>(h.min_hits);
      const double min_score = Eq5MinScore(config_, h);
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
        const std::uint8_t* base = packed.cells.data() +
                                   std::ptrdiff_t(row + packed.pad) * packed.width + packed.pad +
                                   col_lo;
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
            alignment =
                Alignment(h, tol, image.CellCenter(col, row) / image.resolution,
                          [raw, w = packed.width](int x, int y) { return raw[y * w + x] != 0; });
          }
          const double score = ScoreOf(n, a[j], alignment, free_hits);
          if (score >= min_score) passed.push_back({row * image.width + col, score});
        }
      }
      std::vector<Candidate>& slot = slots[static_cast<std::size_t>(k)];
      for (const Passed& p :
           LocalMaxima(passed, config_.nms_radius_cells, image.width, image.height, &best)) {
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
  if (static_cast<int>(all.size()) > config_.max_candidates)
    all.resize(static_cast<std::size_t>(std::max(0, config_.max_candidates)));
  return all;
}

}  // namespace rackdet
