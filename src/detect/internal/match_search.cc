// Branch and bound over headings x origins (Olson, "Real-time correlative scan matching",
// ICRA 2009; Cartographer's FastCorrelativeScanMatcher2D), exact for the matcher's score
// (template_matcher.h). Per heading:
//
//  - Nodes are 8 x 8 blocks of origins. A block's bound is eq. (5) with the hits counted on
//    the coarse grid (a point hits if any origin of the block would hit it), no free-point
//    penalty and a perfect alignment: the score is monotone in each of these terms, in
//    floating point too, so the bound is >= the score of every origin in the block. The
//    bounds of 8 neighbouring blocks are summed at once, one byte lane each (the grid
//    stores every 8th cell consecutively), so every block of the window is bounded.
//  - A block is pruned when its bound is below the candidate threshold (min_hits and
//    eq. (5)'s value there) or, once the chunk holds max_candidates local maxima, below the
//    worst of them: then no origin in it can enter the result. The blocks kept are
//    searched best bound first, so that this threshold rises early. A block's 8 columns
//    are lanes again: bounded over strips of 8, 4 and 2 rows (hit_grids.h), then the
//    exact hits of single rows, each level pruned like the blocks.
//  - An origin reaching the thresholds is scored exactly as Evaluate does (the alignment
//    stopped as soon as it cannot reach what is needed). It is a candidate when no passing
//    neighbour within nms_radius_cells beats it; the neighbours are scored on demand
//    (memoised per heading), whether or not their own blocks were pruned, so the local
//    maximum test sees exactly what the dense search sees.
#include "detect/internal/match_search.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <stdexcept>

#include "detect/internal/byte_order.h"
#include "detect/internal/template_matcher_internal.h"
#include "rackdet/core/thread_pool.h"

namespace rackdet::internal {
namespace {

constexpr int kBlock = HitGrids::kBlock;
// Blocks a chunk's lists hold before they grow (8 bytes each): a larger image or bank than
// the default's may grow them once, in a scan that needs more.
constexpr std::size_t kReservedBlocks = std::size_t{1} << 17;
constexpr double kNoCandidate = -std::numeric_limits<double>::infinity();

inline std::uint64_t Load8(const std::uint8_t* p) {
  std::uint64_t word = 0;
  std::memcpy(&word, p, sizeof(word));
  return word;
}

/// The 8 bytes at base + o summed over the `count` offsets o, lane by lane: every byte is
/// 0 or 1 and there are at most 255 offsets, so no lane carries into the next.
inline std::uint64_t SumLanes(const std::uint8_t* base, const std::ptrdiff_t* offsets,
                              std::size_t count) {
  auto load = [base](std::ptrdiff_t o) { return Load8(base + o); };
  if (count == 4)
    return load(offsets[0]) + load(offsets[1]) + load(offsets[2]) + load(offsets[3]);  // 4 legs
  std::uint64_t sum = 0;
  std::size_t i = 0;
  for (; i + 4 <= count; i += 4) {
    sum += load(offsets[i]) + load(offsets[i + 1]) + load(offsets[i + 2]) + load(offsets[i + 3]);
  }
  for (; i < count; ++i) sum += load(offsets[i]);
  return sum;
}

/// Bit b set when lane b (the b-th byte in memory) of `sums` is >= needed (1..max + 1).
inline unsigned LanesAtLeast(std::uint64_t sums, int needed, int max) {
  std::uint8_t lanes[8];
  if (max < 128) {
    // (lane | 0x80) - needed stays within [0, 255] for lanes < 128 and needed <= 128: no
    // borrow crosses lanes, and the high bit tells lane >= needed.
    constexpr std::uint64_t kHigh = 0x8080808080808080ull, kOnes = 0x0101010101010101ull;
    const std::uint64_t t = ((sums | kHigh) - kOnes * static_cast<std::uint64_t>(needed)) & kHigh;
    if (t == 0) return 0;
    if (kLittleEndian) {
      // Byte b's bit to bit 56 + b of the product (each column sums to < 256: no carries).
      return static_cast<unsigned>(((t >> 7) * 0x0102040810204080ull) >> 56);
    }
    std::memcpy(lanes, &t, sizeof(lanes));
    unsigned mask = 0;
    for (unsigned b = 0; b < 8; ++b) mask |= static_cast<unsigned>(lanes[b] >> 7) << b;
    return mask;
  }
  std::memcpy(lanes, &sums, sizeof(lanes));
  unsigned mask = 0;
  for (unsigned b = 0; b < 8; ++b) mask |= (lanes[b] >= needed ? 1u : 0u) << b;
  return mask;
}

/// The WindowSums of the cells [x0, x1] x [y0, y1] of the raw grid (0 or 1 each) around
/// `raw`.
WindowSums RawSums(const std::uint8_t* raw, std::ptrdiff_t stride, int x0, int y0, int x1, int y1) {
  WindowSums w;
  const int width = x1 - x0 + 1;
  if (kLittleEndian && width <= 8) {
    // A row in one word, byte b = cell x0 + b: the count is the top byte of the product
    // with 0x0101..01, sum(b * byte b) that with 0x0001..07 (each column of the products
    // sums to < 256, so nothing carries).
    const std::uint64_t mask =
        width == 8 ? ~std::uint64_t{0} : (std::uint64_t{1} << (8 * width)) - 1;
    for (int y = y0; y <= y1; ++y) {
      std::uint64_t word = 0;
      std::memcpy(&word, raw + std::ptrdiff_t(y) * stride + x0, sizeof(word));
      word &= mask;
      const int n = static_cast<int>((word * 0x0101010101010101ull) >> 56);
      const int sx = static_cast<int>((word * 0x0001020304050607ull) >> 56);
      w.n += n;
      w.sx += n * x0 + sx;
      w.sy += n * y;
    }
    return w;
  }
  for (int y = y0; y <= y1; ++y) {
    const std::uint8_t* p = raw + std::ptrdiff_t(y) * stride;
    for (int x = x0; x <= x1; ++x) {
      w.n += p[x];
      w.sx += p[x] * x;
      w.sy += p[x] * y;
    }
  }
  return w;
}

/// The coarse pass of one heading: which words of 8 blocks have lanes >= needed.
struct CoarseScan {
  const std::uint8_t* coarse = nullptr;  ///< at the window's first block
  std::ptrdiff_t band_stride = 0;        ///< between bands of blocks
  int bands = 0, groups = 0;             ///< rows of blocks, words of 8 blocks per row
  unsigned last = 0;                     ///< the lanes of the last word inside the window
  int needed = 0, max = 0;
  const std::ptrdiff_t* offsets = nullptr;
  std::size_t count = 0;
};

/// found(band, group, sums, mask) for every word with a lane kept. A function of its own,
/// with the 4 legs' offsets in registers: the hottest loop of the search.
template <typename Found>
void ScanCoarse(const CoarseScan& scan, Found found) {
  auto run = [&](auto sum) {
    const std::uint8_t* band = scan.coarse;
    for (int j = 0; j < scan.bands; ++j, band += scan.band_stride) {
      for (int g = 0; g < scan.groups; ++g) {
        const std::uint64_t sums = sum(band + 8 * g);
        const unsigned mask = LanesAtLeast(sums, scan.needed, scan.max);
        if (mask != 0) {
          const unsigned kept = mask & (g + 1 < scan.groups ? 0xFFu : scan.last);
          if (kept != 0) found(j, g, sums, kept);
        }
      }
    }
  };
  if (scan.count == 4) {
    const std::ptrdiff_t o0 = scan.offsets[0], o1 = scan.offsets[1], o2 = scan.offsets[2],
                         o3 = scan.offsets[3];
    run([o0, o1, o2, o3](const std::uint8_t* p) {
      return Load8(p + o0) + Load8(p + o1) + Load8(p + o2) + Load8(p + o3);
    });
  } else {
    run([&scan](const std::uint8_t* p) { return SumLanes(p, scan.offsets, scan.count); });
  }
}

class ChunkSearch {
 public:
  /// `headings`: how many this chunk will Collect.
  ChunkSearch(const TemplateMatcher& m, const BinaryImage& image, const SearchWindow& window,
              const MatchScratch& scratch, int headings, MatchChunk* s)
      : m_(m),
        config_(m.config()),
        image_(image),
        window_(window),
        grids_(scratch.grids),
        scratch_(scratch),
        s_(*s) {
    const std::size_t cells = static_cast<std::size_t>(image.width) * image.height;
    if (s_.cell_score.size() != cells)
      s_.cell_score.assign(cells, std::numeric_limits<double>::quiet_NaN());
    const std::size_t raw_cells = static_cast<std::size_t>(grids_.raw_size());
    if (s_.window_sums.size() != raw_cells) s_.window_sums.assign(raw_cells, -1);
    s_.best.clear();
    // Its bound: grown once, not scan after scan as the count of candidates varies.
    s_.best.reserve(static_cast<std::size_t>(std::max(0, config_.max_candidates)));
    s_.blocks.clear();
    // The other lists at their bounds for this image and window, so that a scan with more
    // blocks or scored cells than the ones before allocates nothing either: every block of
    // every heading (up to kReservedBlocks: the default 152-cell image's 361 blocks times 90
    // headings are 32 490, 260 kB a list), each cell once per heading, each raw cell once per
    // call.
    const std::size_t blocks = std::min<std::size_t>(
        kReservedBlocks,
        static_cast<std::size_t>((window.col_max - window.col_min) / kBlock + 1) *
            static_cast<std::size_t>((window.row_max - window.row_min) / kBlock + 1) *
            static_cast<std::size_t>(std::max(0, headings)));
    s_.blocks.reserve(blocks);
    s_.sorted.reserve(blocks);
    s_.hub_start.reserve(static_cast<std::size_t>(kMaxTemplatePoints) + 2);
    s_.touched.reserve(cells);
    s_.window_touched.reserve(raw_cells);
  }

  void Collect(int k);
  void Search();
  void ForgetWindowSums() {
    for (const std::ptrdiff_t i : s_.window_touched)
      s_.window_sums[static_cast<std::size_t>(i)] = -1;
    s_.window_touched.clear();
  }

 private:
  bool SameCells(int a, int b) const;
  bool Full() const { return static_cast<int>(s_.best.size()) >= config_.max_candidates; }
  void AddBlocks(int k, int band, int group, std::uint64_t sums, unsigned mask);
  void Select(int k);
  void ForgetScores();
  void UpdateNeeded();
  void ScanBlock(int col, int row);
  void Leaf(int col, int row);
  WindowSums CentredSums(std::ptrdiff_t centre);
  double CellScore(int col, int row, double at_least);
  bool IsLocalMaximum(int col, int row, double score);
  void Offer(int col, int row, double score);

  const TemplateMatcher& m_;
  const TemplateMatcherConfig& config_;
  const BinaryImage& image_;
  const SearchWindow& window_;
  const HitGrids& grids_;
  const MatchScratch& scratch_;
  MatchChunk& s_;
  // The heading selected.
  int k_ = -1;
  const HeadingTemplate* h_ = nullptr;
  int n_ = 0;
  double min_score_ = 0.0;
  const std::ptrdiff_t* hit_offsets_ = nullptr;  ///< n_ of them
  const std::ptrdiff_t* free_offsets_ = nullptr;
  std::size_t free_count_ = 0;
  int needed_ = 0;  ///< the hit count (of a bound or of an origin) not pruned
  // The last heading Collect bounded (-1: none yet), its needed_ and first block.
  int last_collected_ = -1;
  int last_needed_ = 0;
  std::size_t last_begin_ = 0;
};

void ChunkSearch::Select(int k) {
  k_ = k;
  h_ = &m_.heading(k);
  n_ = static_cast<int>(h_->points.size());
  min_score_ = Eq5MinScore(config_, *h_);
  const std::size_t ku = static_cast<std::size_t>(k);
  hit_offsets_ = scratch_.hit_offsets.data() + scratch_.hit_begin[ku];
  free_offsets_ = scratch_.free_offsets.data() + scratch_.free_begin[ku];
  free_count_ = h_->free_points.size();
  UpdateNeeded();
}

void ChunkSearch::UpdateNeeded() {
  // The least hits whose bound (no penalty, a perfect alignment) reaches the thresholds.
  const bool full = Full();
  const double worst = full ? s_.best.front().score : 0.0;
  needed_ = n_ + 1;
  for (int hits = h_->min_hits; hits <= n_; ++hits) {
    const double bound = Eq5Score(config_, n_, hits, 1.0, 0);
    if (bound >= min_score_ && (!full || bound >= worst)) {
      needed_ = hits;
      break;
    }
  }
}

bool ChunkSearch::SameCells(int a, int b) const {
  const std::vector<CellOffset>& p = m_.heading(a).points;
  const std::vector<CellOffset>& q = m_.heading(b).points;
  if (p.size() != q.size()) return false;
  for (std::size_t i = 0; i < p.size(); ++i) {
    if (!p[i].SameCell(q[i])) return false;
  }
  return true;
}

void ChunkSearch::Collect(int k) {
  Select(k);
  if (needed_ > n_) return;
  // Neighbouring headings often round every point to the same cells (a step moves a leg by
  // half a cell): their blocks' bounds are then the previous heading's, in the same order.
  const std::size_t begin = s_.blocks.size();
  if (last_collected_ >= 0 && needed_ == last_needed_ && SameCells(last_collected_, k)) {
    for (std::size_t i = last_begin_; i < begin; ++i) {
      MatchChunk::Block b = s_.blocks[i];
      b.heading = static_cast<std::uint16_t>(k);
      s_.blocks.push_back(b);
    }
    last_collected_ = k;
    last_begin_ = begin;
    return;
  }
  last_collected_ = k;
  last_needed_ = needed_;
  last_begin_ = begin;
  s_.coarse_offsets.clear();
  for (const CellOffset& o : h_->points) {
    s_.coarse_offsets.push_back(grids_.CoarseIndex(window_.col_min + o.dx, window_.row_min + o.dy));
  }
  // The blocks (row_min + 8 band, col_min + 64 group + 8 lane), a word of 8 at a time.
  CoarseScan scan;
  scan.coarse = grids_.coarse();
  scan.band_stride = kBlock * grids_.coarse_stride();
  scan.bands = (window_.row_max - window_.row_min) / kBlock + 1;
  scan.groups = (window_.col_max - window_.col_min) / (kBlock * 8) + 1;
  scan.last = (1u << ((window_.col_max - window_.col_min) / kBlock % 8 + 1)) - 1u;
  scan.needed = needed_;
  scan.max = n_;
  scan.offsets = s_.coarse_offsets.data();
  scan.count = s_.coarse_offsets.size();
  ScanCoarse(scan, [this, k](int band, int group, std::uint64_t sums, unsigned mask) {
    AddBlocks(k, band, group, sums, mask);
  });
}

void ChunkSearch::AddBlocks(int k, int band, int group, std::uint64_t sums, unsigned mask) {
  std::uint8_t hubs[8];
  std::memcpy(hubs, &sums, sizeof(hubs));
  for (int lane = 0; lane < 8; ++lane) {
    if ((mask >> lane) & 1u) {
      s_.blocks.push_back({hubs[lane], static_cast<std::uint16_t>(k),
                           static_cast<std::int16_t>(window_.col_min + kBlock * (8 * group + lane)),
                           static_cast<std::int16_t>(window_.row_min + kBlock * band)});
    }
  }
}

void ChunkSearch::Search() {
  // Best bound first (a stable counting sort keeps the headings in order within a hub).
  int max_hub = 0;
  for (const MatchChunk::Block& b : s_.blocks) max_hub = std::max(max_hub, int{b.hub});
  s_.hub_start.assign(static_cast<std::size_t>(max_hub) + 2, 0);
  for (const MatchChunk::Block& b : s_.blocks)
    ++s_.hub_start[static_cast<std::size_t>(max_hub - b.hub) + 1];
  for (std::size_t i = 1; i < s_.hub_start.size(); ++i) s_.hub_start[i] += s_.hub_start[i - 1];
  s_.sorted.resize(s_.blocks.size());
  for (const MatchChunk::Block& b : s_.blocks) {
    s_.sorted[static_cast<std::size_t>(s_.hub_start[static_cast<std::size_t>(max_hub - b.hub)]++)] =
        b;
  }
  k_ = -1;
  for (const MatchChunk::Block& b : s_.sorted) {
    if (b.heading != k_) {
      ForgetScores();
      Select(b.heading);
    }
    if (b.hub >= needed_) ScanBlock(b.col, b.row);
  }
  ForgetScores();
}

void ChunkSearch::ForgetScores() {
  for (const std::size_t i : s_.touched)
    s_.cell_score[i] = std::numeric_limits<double>::quiet_NaN();
  s_.touched.clear();
}

void ChunkSearch::ScanBlock(int col, int row) {
  // Column strips of 8, 4, 2 rows, then single rows: the 8 columns of the block are 8
  // lanes, each strip bounds the hits of its origins.
  const unsigned columns = (1u << std::min(kBlock, window_.col_max - col + 1)) - 1u;
  auto lanes = [&](int level, int r) {
    const std::uint8_t* base = grids_.strip(level) + grids_.HitIndex(col, r);
    return LanesAtLeast(SumLanes(base, hit_offsets_, static_cast<std::size_t>(n_)), needed_, n_) &
           columns;
  };
  auto scan = [&](auto&& self, int level, int r, unsigned mask) -> void {
    for (int part = 0; part < 2; ++part) {
      const int rr = r + part * (1 << level);
      if (rr > window_.row_max || needed_ > n_) return;
      const unsigned m = lanes(level, rr) & mask;
      if (m == 0) continue;
      if (level > 0) {
        self(self, level - 1, rr, m);
        continue;
      }
      for (unsigned b = 0; b < 8; ++b) {
        if ((m >> b) & 1u) Leaf(col + static_cast<int>(b), rr);
      }
    }
  };
  const unsigned m8 = lanes(HitGrids::kStrips - 1, row);
  if (m8 != 0) scan(scan, HitGrids::kStrips - 2, row, m8);
}

WindowSums ChunkSearch::CentredSums(std::ptrdiff_t centre) {
  // Memoised for the call: many origins and headings put a point on the same cell. Packed
  // as n | (sx + 512) << 8 | (sy + 512) << 19 (n <= 81, |sx|, |sy| <= 324 for tolerance 3).
  std::int32_t& m = s_.window_sums[static_cast<std::size_t>(centre)];
  if (m < 0) {
    const int w = config_.hit_tolerance_cells + 1;
    const WindowSums r = RawSums(grids_.raw() + centre, grids_.raw_stride(), -w, -w, w, w);
    m = r.n | (r.sx + 512) << 8 | (r.sy + 512) << 19;
    s_.window_touched.push_back(centre);
  }
  WindowSums r;
  r.n = m & 0xFF;
  r.sx = ((m >> 8) & 0x7FF) - 512;
  r.sy = ((m >> 19) & 0x7FF) - 512;
  return r;
}

double ChunkSearch::CellScore(int col, int row, double at_least) {
  const std::size_t index = static_cast<std::size_t>(row) * image_.width + col;
  double& memo = s_.cell_score[index];
  if (!std::isnan(memo)) return memo;
  const std::uint8_t* base = grids_.strip(0) + grids_.HitIndex(col, row);
  const int n = n_;
  const std::ptrdiff_t* hit_offsets = hit_offsets_;
  int hits = 0;
  for (int i = 0; i < n; ++i) hits += base[hit_offsets[i]];
  double score = kNoCandidate;
  if (hits >= h_->min_hits) {
    int free_hits = 0;
    for (std::size_t i = 0; i < free_count_; ++i) free_hits += base[free_offsets_[i]];
    // Skip the alignment where even a perfect one cannot reach the threshold.
    const double best = Eq5Score(config_, n, hits, 1.0, free_hits);
    if (best >= min_score_) {
      // Below `at_least` the exact score is not needed; it is not memoised then, as another
      // cell may ask for less.
      if (best < at_least) return kNoCandidate;
      const double need = std::max(at_least, min_score_);
      double alignment = 0.0;
      if (config_.alignment_bonus != 0.0) {
        const std::ptrdiff_t origin = grids_.RawIndex(col, row), stride = grids_.raw_stride();
        const int w = config_.hit_tolerance_cells + 1;
        // The window of the point at (dx, dy) from the origin, in cells from the origin.
        auto sums = [&](int x0, int y0, int, int) {
          const int dx = x0 + w, dy = y0 + w;
          WindowSums r = CentredSums(origin + dy * stride + dx);
          r.sx += r.n * dx;
          r.sy += r.n * dy;
          return r;
        };
        alignment = AlignmentFromSums(
            *h_, config_.hit_tolerance_cells, image_.CellCenter(col, row) / image_.resolution, sums,
            [&](double a) { return Eq5Score(config_, n, hits, a, free_hits) >= need; });
      }
      if (std::isnan(alignment) && need > min_score_) return kNoCandidate;
      const double s =
          std::isnan(alignment) ? kNoCandidate : Eq5Score(config_, n, hits, alignment, free_hits);
      if (s >= min_score_) score = s;
    }
  }
  memo = score;
  s_.touched.push_back(index);
  return score;
}

bool ChunkSearch::IsLocalMaximum(int col, int row, double score) {
  const int radius = config_.nms_radius_cells;
  if (radius <= 0) return true;
  const int index = row * image_.width + col;
  // Ties: the lowest index wins, as in Candidate::operator<.
  for (int r = std::max(0, row - radius); r <= std::min(image_.height - 1, row + radius); ++r) {
    for (int c = std::max(0, col - radius); c <= std::min(image_.width - 1, col + radius); ++c) {
      if ((r == row && c == col) || !window_.Contains(image_, c, r)) continue;
      const double s = CellScore(c, r, score);
      if (s > score || (s == score && r * image_.width + c < index)) return false;
    }
  }
  return true;
}

void ChunkSearch::Leaf(int col, int row) {
  if (window_.disc && !window_.Contains(image_, col, row)) return;
  const bool full = Full();
  const double score = CellScore(col, row, full ? s_.best.front().score : kNoCandidate);
  if (score == kNoCandidate || (full && score < s_.best.front().score)) return;
  if (!IsLocalMaximum(col, row, score)) return;
  Offer(col, row, score);
}

void ChunkSearch::Offer(int col, int row, double score) {
  const Candidate c = MakeCandidate(m_, image_, col, row, k_, score);
  std::vector<Candidate>& best = s_.best;
  if (!Full()) {
    best.push_back(c);
    std::push_heap(best.begin(), best.end());
  } else if (c < best.front()) {
    std::pop_heap(best.begin(), best.end());
    best.back() = c;
    std::push_heap(best.begin(), best.end());
  } else {
    return;
  }
  UpdateNeeded();
}

/// The headings searched, ascending: all without a prior; with one, those HeadingInWindow
/// keeps. Only the headings within yaw_window + 2 steps of the prior's nearest are tested:
/// any other is farther than yaw_window + a step from the prior.
void SearchedHeadings(const TemplateMatcher& m, const SearchHint* hint, std::vector<int>* out) {
  const int n = m.heading_count();
  out->clear();
  if (hint == nullptr || !hint->T_sensor_rack) {
    for (int k = 0; k < n; ++k) out->push_back(k);
    return;
  }
  const double step = m.heading_step();
  const double reach = std::ceil(std::max(0.0, hint->yaw_window) / step) + 2.0;
  if (!(2.0 * reach + 1.0 < n)) {  // wide (or NaN) windows: test them all
    for (int k = 0; k < n; ++k) {
      if (HeadingInWindow(m, k, hint)) out->push_back(k);
    }
    return;
  }
  double yaw = std::fmod(hint->T_sensor_rack->yaw, m.yaw_period());
  if (yaw < 0.0) yaw += m.yaw_period();
  const int nearest = static_cast<int>(std::lround(yaw / step)) % n;
  const int r = static_cast<int>(reach);
  for (int k = 0; k < n; ++k) {
    const int d = std::abs(k - nearest);
    if (std::min(d, n - d) <= r && HeadingInWindow(m, k, hint)) out->push_back(k);
  }
}

/// The searched headings' points as offsets in the hit grid (its stride is the call's).
void ComputeOffsets(const TemplateMatcher& m, MatchScratch* s) {
  const std::ptrdiff_t stride = s->grids.hits_stride();
  s->hit_offsets.clear();
  s->free_offsets.clear();
  s->hit_begin.assign(static_cast<std::size_t>(m.heading_count()), 0);
  s->free_begin.assign(static_cast<std::size_t>(m.heading_count()), 0);
  for (const int k : s->headings) {
    s->hit_begin[static_cast<std::size_t>(k)] = static_cast<int>(s->hit_offsets.size());
    s->free_begin[static_cast<std::size_t>(k)] = static_cast<int>(s->free_offsets.size());
    for (const CellOffset& o : m.heading(k).points) s->hit_offsets.push_back(o.dy * stride + o.dx);
    for (const CellOffset& o : m.heading(k).free_points) {
      s->free_offsets.push_back(o.dy * stride + o.dx);
    }
  }
}

}  // namespace

void BranchAndBoundMatch(const TemplateMatcher& m, const BinaryImage& image, ThreadPool& pool,
                         const SearchHint* hint, MatchScratch* scratch,
                         std::vector<Candidate>* out) {
  const SearchWindow window = MakeSearchWindow(image, hint);
  if (window.empty() || m.config().max_candidates <= 0) return;
  // A block's origin is kept in 16 bits (MatchChunk::Block).
  if (image.width > std::numeric_limits<std::int16_t>::max() ||
      image.height > std::numeric_limits<std::int16_t>::max()) {
    throw std::invalid_argument("TemplateMatcher: images of at most 32767 cells across");
  }
  const int reach = m.reach();
  scratch->grids.Prepare(image, m.config().hit_tolerance_cells, window.col_min - reach,
                         window.row_min - reach, window.col_max + reach, window.row_max + reach);
  SearchedHeadings(m, hint, &scratch->headings);
  ComputeOffsets(m, scratch);
  const int headings = static_cast<int>(scratch->headings.size());
  if (headings == 0) return;
  const int chunks = std::max(1, std::min(headings, pool.size()));
  if (static_cast<int>(scratch->chunks.size()) < chunks)
    scratch->chunks.resize(static_cast<std::size_t>(chunks));
  // Each chunk writes only its own MatchChunk; its heap is a superset of its headings'
  // share of the result, so the result never depends on the chunking.
  auto run = [&](int chunk) {
    ChunkSearch search(m, image, window, *scratch, (headings - chunk + chunks - 1) / chunks,
                       &scratch->chunks[static_cast<std::size_t>(chunk)]);
    for (int i = chunk; i < headings; i += chunks)
      search.Collect(scratch->headings[static_cast<std::size_t>(i)]);
    search.Search();
    search.ForgetWindowSums();
  };
  if (chunks == 1) {
    run(0);
  } else {
    pool.ParallelFor(chunks, [&run](int chunk) { run(chunk); });  // small enough not to allocate
  }
  // The sync point: gather the chunks, order them, keep the best.
  const std::size_t first = out->size();
  for (int c = 0; c < chunks; ++c) {
    const std::vector<Candidate>& best = scratch->chunks[static_cast<std::size_t>(c)].best;
    out->insert(out->end(), best.begin(), best.end());
  }
  std::sort(out->begin() + static_cast<std::ptrdiff_t>(first), out->end());
  const std::size_t keep = static_cast<std::size_t>(m.config().max_candidates);
  if (out->size() - first > keep) out->resize(first + keep);
}

}  // namespace rackdet::internal
