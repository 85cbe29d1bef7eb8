// The 1st classifier (eq. (5), Fig. 2): see template_matcher.h for the score and its
// options. The template bank, the scoring of one pose, the obvious exhaustive search, and
// Match's entry points; the branch and bound itself is internal/match_search.cc, the
// previous dense search template_matcher_dense.cc.
#include "rackdet/detect/template_matcher.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <stdexcept>

#include "detect/internal/match_search.h"
#include "detect/internal/template_matcher_internal.h"
#include "rackdet/core/thread_pool.h"

namespace rackdet {

namespace internal {

SearchWindow MakeSearchWindow(const BinaryImage& image, const SearchHint* hint) {
  SearchWindow w;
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

bool HeadingInWindow(const TemplateMatcher& m, int k, const SearchHint* hint) {
  if (hint == nullptr || !hint->T_sensor_rack) return true;
  const double d = AngleDiff(m.heading(k).yaw, hint->T_sensor_rack->yaw, m.yaw_period());
  return std::fabs(d) <= hint->yaw_window + 1e-12;
}

void CheckResolution(const BinaryImage& image, const RasterConfig& raster) {
  if (std::fabs(image.resolution - raster.resolution) > 1e-9 * raster.resolution) {
    throw std::invalid_argument("TemplateMatcher: image resolution " +
                                std::to_string(image.resolution) + " m differs from the " +
                                std::to_string(raster.resolution) + " m of its template bank");
  }
}

Candidate MakeCandidate(const TemplateMatcher& m, const BinaryImage& image, int col, int row, int k,
                        double score) {
  Candidate c;
  c.rack_index = m.rack_index();
  c.col = col;
  c.row = row;
  const Point2 centre = image.CellCenter(col, row);
  c.T_sensor_rack = Pose2(centre.x(), centre.y(), WrapAngle(m.heading(k).yaw));
  c.score = score;
  c.heading_index = k;
  return c;
}

}  // namespace internal

namespace {

using internal::CheckResolution;
using internal::HeadingInWindow;
using internal::kMaxTemplatePoints;

int RoundToCell(double v, double resolution) {
  return static_cast<int>(std::floor(v / resolution + 0.5));
}

bool Contains(const std::vector<CellOffset>& offsets, const CellOffset& o) {
  for (const CellOffset& x : offsets) {
    if (x.SameCell(o)) return true;
  }
  return false;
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

  const double heading_count = std::round(yaw_period_ / config.heading_step);
  if (!(heading_count <= 65535.0)) {  // the search keeps a heading in 16 bits
    throw std::invalid_argument("TemplateMatcher: heading_step gives more than 65535 headings");
  }
  const int headings = std::max(1, static_cast<int>(heading_count));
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
  return internal::Eq5Score(config_, points, hits, alignment, free_hits);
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
  m.alignment = internal::AlignmentOnImage(*this, image, col, row, h);
  m.score = ScoreOf(m.points, m.hits, m.alignment, m.free_hits);
  m.candidate = m.hits >= h.min_hits && m.score >= internal::Eq5MinScore(config_, h);
  return m;
}

TemplateMatcher::Scratch::Scratch() : impl_(std::make_unique<internal::MatchScratch>()) {}
TemplateMatcher::Scratch::~Scratch() = default;
TemplateMatcher::Scratch::Scratch(Scratch&&) noexcept = default;
TemplateMatcher::Scratch& TemplateMatcher::Scratch::operator=(Scratch&&) noexcept = default;

bool TemplateMatcher::Searchable(const BinaryImage& image, const SearchHint* hint) const {
  if (hint != nullptr && !hint->rack.empty() && hint->rack != rack_name_) return false;
  if (image.width <= 0 || image.height <= 0) return false;
  CheckResolution(image, raster_);
  return true;
}

std::vector<Candidate> TemplateMatcher::Match(const BinaryImage& image, ThreadPool& pool,
                                              const SearchHint* hint) const {
  std::vector<Candidate> out;
  Match(image, pool, hint, &out);
  return out;
}

void TemplateMatcher::Match(const BinaryImage& image, ThreadPool& pool, const SearchHint* hint,
                            std::vector<Candidate>* out, Scratch* scratch) const {
  if (!Searchable(image, hint)) return;
  if (scratch == nullptr) {
    // The calling thread's own (see the class comment): shared by every matcher, so the
    // rack types of a scan share its grids.
    thread_local Scratch own;
    scratch = &own;
  }
  // A moved-from scratch has lost its buffers.
  if (scratch->impl_ == nullptr) scratch->impl_ = std::make_unique<internal::MatchScratch>();
  internal::BranchAndBoundMatch(*this, image, pool, hint, scratch->impl_.get(), out);
}

std::vector<Candidate> TemplateMatcher::MatchExhaustive(const BinaryImage& image, const SearchHint* hint) const {
  if (!Searchable(image, hint)) return {};
  const internal::SearchWindow window = internal::MakeSearchWindow(image, hint);
  std::vector<Candidate> all;
  const int radius = config_.nms_radius_cells;
  for (int k = 0; k < heading_count(); ++k) {
    if (!HeadingInWindow(*this, k, hint)) continue;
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
