// The 1st classifier: rotation-based template matching of a rack's reference points
// against the binary image (the paper's eq. (5) and Fig. 2).
//
// Score of a pose (heading R, origin cell t), with the rack's template points q_i (leg
// centres, plus points along panels), i = 1..N:
//
//   Eq. (5):  S(R, t) = sum_i { alpha * B^(q_i) - beta * (1 - B(t + R q_i)) }
//                     = N (alpha - beta) + beta * hits(R, t),   as B^(q_i) = 1 always.
//
// Three extensions, each an option (TemplateMatcherConfig::Eq5Only() switches all off):
//  - hit tolerance: B is replaced by B dilated by `hit_tolerance_cells` (Chebyshev). A
//    leg is ~1 cell wide, and the rack origin (quantised to a cell centre, +-0.5 cell),
//    the template offset (rounded to a cell, +-0.5 cell), the heading (+-step/2: 0.24 cell
//    at a 0.7 m leg radius with 2 deg) and the leg's visible face (up to half its size)
//    add up to ~1.5 cells: with B itself a fully seen rack would often score 2 or 3 legs
//    instead of 4. One cell of tolerance makes 4 legs score full (tested on 50 poses)
//    while keeping each leg's acceptance zone 3 cells (16 cm) wide.
//  - alignment bonus: with a tolerance, a rack scores full over a plateau of neighbouring
//    cells and headings (one cell is 4.3 deg of rotation at a 0.7 m leg radius, so the
//    rounded templates of neighbouring headings are often identical). Each pose also gets
//    `alignment_bonus * A`, A in [0, 1] the mean over the template points of
//    1 - d_i / ((tol + 1) sqrt 2), d_i [cells] the distance from where the sensor would
//    see the point (the *unrounded* rotated point; for a leg moved by its half size
//    towards the sensor, which sees the near face) to the centroid of the occupied cells
//    within tol + 1 cells of its cell (a sub-cell estimate of where the leg was seen; 0
//    for a miss). It is < beta, so it only orders poses of equal hit count: the
//    best-aligned pose of the plateau wins, not the one with the lowest index. Computed
//    only for the few poses that pass the hit threshold. Measured on 100 ray-cast poses
//    (template_matcher_test): the best candidate's heading within one 2 deg step of the
//    truth in ~96 %, within 2.4 deg in all; without it ~50 % are off by 2-5 deg.
//  - free-zone penalty: "free points" where the rack has nothing at scan height (the
//    middle of each side between legs and the centre of the footprint) cost
//    `free_penalty` each when occupied (same tolerance). A wall or a box corner can put
//    3 "legs" on occupied cells but then also runs through side midpoints; a rack seen
//    through its open sides never does. The default 0.5 rejects a 3-leg corner with two
//    occupied sides but keeps a 4-leg rack parked against a wall (one occupied side).
//
// A pose is a candidate when hits >= ceil(min_hit_fraction * N) (3 of 4 legs by default,
// so a rack with one leg occluded or out of the image is kept) and its score is at least
// eq. (5)'s value at that hit count. Per heading only local maxima of the score within
// `nms_radius_cells` are kept, so one rack gives one candidate per heading rather than a
// blob of shifted copies; the ROI merge joins the headings.
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/raster.h"

namespace rackdet {

class ThreadPool;

struct TemplateMatcherConfig {
  double heading_step = DegToRad(2.0);  ///< [rad] rounded so that it divides the yaw period
  double alpha = 1.0;                   ///< eq. (5) weight of a reference point
  double beta = 1.0;                    ///< eq. (5) cost of a reference point on a free cell
  int hit_tolerance_cells = 1;          ///< [cells] Chebyshev radius counted as a hit; 0..3
  double alignment_bonus = 0.5;         ///< [score] at most, for perfect alignment; < beta
  double free_penalty = 0.5;            ///< [score] per occupied free point; 0 = off
  double min_hit_fraction = 0.75;       ///< of the N template points, for a candidate
  bool include_panels = true;           ///< sample the model's panels as template points
  double panel_spacing = 0.10;          ///< [m] between template points along a panel
  int nms_radius_cells = 1;             ///< [cells] per-heading local maximum; 0 = off
  int max_candidates = 100;             ///< best candidates returned by Match

  /// The paper's eq. (5) alone: binary B, no alignment bonus, no free-zone penalty.
  static TemplateMatcherConfig Eq5Only() {
    TemplateMatcherConfig c;
    c.hit_tolerance_cells = 0;
    c.alignment_bonus = 0.0;
    c.free_penalty = 0.0;
    return c;
  }
};

/// One template point in raster cells, relative to the rack origin's cell.
struct CellOffset {
  int dx = 0;  ///< [cells] along columns (x): round(fx)
  int dy = 0;  ///< [cells] along rows (y): round(fy)
  double fx = 0.0, fy = 0.0;  ///< [cells] the rotated point before rounding
  double near_face = 0.0;     ///< [cells] a leg's half size: the sensor sees its near face
  bool SameCell(const CellOffset& o) const { return dx == o.dx && dy == o.dy; }
};

/// The rack's template at one heading: the rotated reference points rounded to cells,
/// duplicates merged.
struct HeadingTemplate {
  double yaw = 0.0;                     ///< [rad] in [0, yaw period)
  std::vector<CellOffset> points;       ///< the q_i of eq. (5)
  std::vector<CellOffset> free_points;  ///< penalised when occupied
  int min_hits = 0;                     ///< hits needed for a candidate
};

/// The evaluation of one pose, with the integer terms the score is made of.
struct MatchScore {
  int points = 0;     ///< N
  int hits = 0;       ///< template points within the tolerance of an occupied cell
  double alignment = 0.0;  ///< A in [0, 1], see the alignment bonus
  int free_hits = 0;  ///< occupied free points
  double score = 0.0;
  bool candidate = false;  ///< passes min_hits and the score threshold
};

namespace internal {
struct MatchScratch;
}  // namespace internal

/// Owns the template bank of one rack type (built once in the constructor) and matches
/// it against images of the raster it was built for.
///
/// Search: Match is an exact branch and bound over headings x origins on precomputed
/// max-grids of the hit image (src/detect/internal/match_search.cc): 8 x 8 blocks of
/// origins, then column strips, then single origins, each bounded from above and pruned
/// below the candidate threshold. It returns what the dense search (MatchDense) and the
/// pose-by-pose one (MatchExhaustive) return, bit for bit, at a fraction of the cost.
///
/// Threads: Match splits the headings over the pool in chunks; every chunk writes its own
/// slot and the gathered list is sorted by Candidate::operator< (a total order for one
/// rack), so the result is identical for any number of threads. Match is const and may be
/// called concurrently from several threads (with different pools).
///
/// Memory: Match works in a Scratch (the precomputed grids of the image, each chunk's
/// buffers). The caller may pass one (one per calling thread); without one, Match uses the
/// calling thread's own, a thread_local made on its first call and kept until the thread
/// ends. One Scratch serves every matcher: the rack types of one scan then share the grids
/// (they are rebuilt only for another image or tolerance). Either way, once the buffers
/// have grown, Match allocates nothing but its returned vector, and nothing at all with
/// the appending overload when *out has the room.
class TemplateMatcher {
 public:
  /// Reusable working memory of Match. Not thread-safe: one per thread calling Match.
  class Scratch {
   public:
    Scratch();
    ~Scratch();
    Scratch(Scratch&&) noexcept;
    Scratch& operator=(Scratch&&) noexcept;

   private:
    friend class TemplateMatcher;
    std::unique_ptr<internal::MatchScratch> impl_;
  };

  /// Throws std::invalid_argument for an unusable configuration (e.g. a rack without legs,
  /// alignment_bonus >= beta, more than 255 template points).
  TemplateMatcher(const RackModel& rack, int rack_index, const RasterConfig& raster,
                  const TemplateMatcherConfig& config);

  /// The best candidates (at most max_candidates), best first. The sensor is at the image
  /// frame's origin (raster.h), which the alignment uses to know which leg faces it sees.
  /// Candidates are per-heading local maxima, so one rack appears once per heading near
  /// its true one; MergeCandidates (roi_merge.h) joins them. With a hint, only cells
  /// whose centre is within hint->radius of the prior position and headings within
  /// hint->yaw_window of the prior yaw (modulo the yaw period) are searched; a hint naming
  /// another rack type gives no candidates. Throws std::invalid_argument if the image's
  /// resolution is not the raster's.
  std::vector<Candidate> Match(const BinaryImage& image, ThreadPool& pool,
                               const SearchHint* hint = nullptr) const;

  /// The same candidates, appended to *out (what it held is kept, in front); in `scratch`,
  /// or with nullptr in the calling thread's own.
  void Match(const BinaryImage& image, ThreadPool& pool, const SearchHint* hint,
             std::vector<Candidate>* out, Scratch* scratch = nullptr) const;

  /// The same result by the previous dense search: every origin of every heading by row
  /// correlation of the dilated image (for tests and benchmarks; allocates).
  std::vector<Candidate> MatchDense(const BinaryImage& image, ThreadPool& pool,
                                    const SearchHint* hint = nullptr) const;

  /// The same result by the obvious evaluation of every pose on the raw image (slow; for
  /// tests).
  std::vector<Candidate> MatchExhaustive(const BinaryImage& image,
                                         const SearchHint* hint = nullptr) const;

  /// Evaluates one pose directly on the image (cells outside the image are free).
  MatchScore Evaluate(const BinaryImage& image, int col, int row, int heading_index) const;

  int heading_count() const { return static_cast<int>(bank_.size()); }
  double heading_step() const { return yaw_period_ / static_cast<double>(bank_.size()); }
  double yaw_period() const { return yaw_period_; }
  int rack_index() const { return rack_index_; }
  const std::string& rack_name() const { return rack_name_; }
  const HeadingTemplate& heading(int k) const { return bank_[static_cast<std::size_t>(k)]; }
  const TemplateMatcherConfig& config() const { return config_; }
  /// [cells] the largest |dx|, |dy| of any template or free point of any heading.
  int reach() const { return reach_; }

 private:
  /// False when nothing can match (another rack type, an empty image); throws on a wrong
  /// resolution.
  bool Searchable(const BinaryImage& image, const SearchHint* hint) const;
  double ScoreOf(int points, int hits, double alignment, int free_hits) const;

  std::string rack_name_;
  int rack_index_ = 0;
  RasterConfig raster_;
  TemplateMatcherConfig config_;
  double yaw_period_ = 2.0 * kPi;  ///< [rad]
  std::vector<HeadingTemplate> bank_;
  int reach_ = 0;  ///< [cells] largest |dx|, |dy| of any template or free point
};

}  // namespace rackdet
