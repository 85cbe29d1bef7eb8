// The template matcher's exact branch and bound over headings x origins on the
// precomputed hit grids (hit_grids.h). Private to rackdet_detect.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

#include "detect/internal/hit_grids.h"
#include "rackdet/core/types.h"
#include "rackdet/detect/template_matcher.h"

namespace rackdet {

class ThreadPool;

namespace internal {

/// The working memory of one chunk of headings (k = chunk, chunk + chunks, ...).
struct MatchChunk {
  /// 8 x 8 origins of one heading whose bound passed the threshold.
  struct Block {  // 8 bytes: images are at most 4096 cells across, banks 3600 headings
    std::uint8_t hub = 0;  ///< upper bound of the hits of its origins (at most 255 points)
    std::uint16_t heading = 0;
    std::int16_t col = 0, row = 0;  ///< [cells] its first origin
  };
  std::vector<std::ptrdiff_t> coarse_offsets;  ///< of the heading bounded, in the coarse grid
  std::vector<Block> blocks, sorted;           ///< found; by hub, the highest first
  std::vector<int> hub_start;                  ///< counting sort by hub
  std::vector<double> cell_score;         ///< per image cell, this heading; NaN: not evaluated yet
  std::vector<std::size_t> touched;       ///< the cells of cell_score to reset to NaN
  std::vector<std::int32_t> window_sums;  ///< per raw grid cell, this call; -1: not yet
  std::vector<std::ptrdiff_t> window_touched;  ///< the cells of window_sums to reset
  std::vector<Candidate> best;                 ///< heap by Candidate::operator<, the worst on top
};

/// TemplateMatcher::Scratch's contents.
struct MatchScratch {
  HitGrids grids;
  std::vector<int> headings;  ///< searched in this call, ascending
  /// Their template and free points as offsets in the hit grid: heading k's start at
  /// hit_begin[k] and free_begin[k].
  std::vector<std::ptrdiff_t> hit_offsets, free_offsets;
  std::vector<int> hit_begin, free_begin;
  std::vector<MatchChunk> chunks;
};

/// The body of TemplateMatcher::Match once the hint's rack type, an empty image and the
/// resolution are checked: appends the matcher's best candidates, best first, to *out.
void BranchAndBoundMatch(const TemplateMatcher& m, const BinaryImage& image, ThreadPool& pool,
                         const SearchHint* hint, MatchScratch* scratch,
                         std::vector<Candidate>* out);

}  // namespace internal
}  // namespace rackdet
