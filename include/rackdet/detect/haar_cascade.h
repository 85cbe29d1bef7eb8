// The 2nd classifier (paper II.B.2, Fig. 3): Haar-like features on a 25x21 bird's-eye
// window cut at a candidate's pose, evaluated by a cascade of boosted stages.
//
// Window. The 25x21 window is the raster aligned with the candidate's heading: scan points
// are moved into the candidate's rack frame (p_rack = T_rack_sensor * p_sensor) and binned
// into cells of `resolution` metres, binary occupancy. Cell (col, row) covers
//   x_rack in [(col - 12.5) * res, (col - 11.5) * res),
//   y_rack in [(row - 10.5) * res, (row -  9.5) * res),
// so col grows along the rack's x axis, row along its y axis, and the centre cell (12, 10)
// is centred on the rack origin. At 0.0528 m/cell the window spans 1.32 m x 1.11 m. Since
// 25 and 21 are odd, a half turn of the rack maps cell (c, r) onto (24 - c, 20 - r) exactly
// (RotateHalfTurn): a window cut at yaw + pi is the window at yaw rotated by 180 degrees.
// The trainer is given both orientations of every positive of a half-turn-symmetric rack,
// so the cascade answers the same for either heading the matcher reports.
//
// Features. Haar-like features over the window's own 26x22 summed-area table, at every
// position and size that fits: two-rectangle edges (along x and y), three-rectangle lines
// (along x and y), the four-rectangle checkerboard and centre-surround; 141 796 in all.
// Values are exact integers (weighted counts of occupied cells).
//
// Cascade. Each stage is a Gentle AdaBoost sum of regression stumps (a stump outputs
// `left` if its feature value < threshold, else `right`); a window passes a stage when
// the sum >= the stage threshold, and is rejected at the first stage it fails.
#pragma once

#include <array>
#include <cstdint>
#include <string>
#include <vector>

#include "rackdet/core/types.h"

namespace rackdet {

constexpr int kWindowCols = 25;  ///< along the rack's x axis
constexpr int kWindowRows = 21;  ///< along the rack's y axis
constexpr int kWindowCells = kWindowCols * kWindowRows;
constexpr int kIntegralCols = kWindowCols + 1;
constexpr int kIntegralRows = kWindowRows + 1;

/// A 25x21 binary occupancy window, row-major: cells[row * 25 + col], 1 = occupied.
struct Window {
  std::array<std::uint8_t, kWindowCells> cells{};

  std::uint8_t at(int col, int row) const { return cells[static_cast<std::size_t>(row * kWindowCols + col)]; }
  void set(int col, int row, std::uint8_t v) { cells[static_cast<std::size_t>(row * kWindowCols + col)] = v; }
  int Count() const;
  bool operator==(const Window& o) const { return cells == o.cells; }
};

/// The window of `points_sensor` centred on the rack origin of T_sensor_rack and aligned
/// with its heading (cell mapping in the file comment). Points outside are ignored.
Window ExtractWindow(const Points2& points_sensor, const Pose2& T_sensor_rack, double resolution);

/// The finite points of one scan binned into strips along x, for cutting many windows of
/// the scan: a window visits only the strips its circumcircle reaches. Built in two passes
/// over the points (a counting sort), its buffers reused scan after scan.
struct PointStrips {
  static constexpr std::size_t kMaxStrips = 1024;
  /// Grows the buffers to their bounds for scans of up to `points` points.
  void Reserve(std::size_t points) {
    begin.reserve(kMaxStrips + 1);
    this->points.reserve(points);
  }

  double x0 = 0.0;     ///< [m] left edge of strip 0
  double width = 0.0;  ///< [m] of a strip
  std::vector<std::uint32_t> begin;  ///< strip s holds points[begin[s] .. begin[s + 1] - 1]
  Points2 points;
  std::size_t strips() const { return begin.empty() ? 0 : begin.size() - 1; }
};

/// Bins the finite points of `points` into *out (a point with a NaN or infinite coordinate
/// never falls into a window). Strips are 0.125 m wide, wider where the points spread over
/// more than 1024 of them (a scan of far outliers must not need an array of its extent).
void BinByX(const Points2& points, PointStrips* out);

/// The same window as ExtractWindow on the binned points: only the points of the strips
/// within the window's circumradius (plus a cell) of the pose's origin, and within it along
/// y, are transformed, the others cannot fall into it. Equal to ExtractWindow on the same
/// points in any order, since a window is a set of cells (haar_cascade_test compares them).
Window ExtractWindow(const PointStrips& strips, const Pose2& T_sensor_rack, double resolution);

/// The binned points near the window at T_sensor_rack in its cell coordinates: (u, v) =
/// (col, row) + the fraction within the cell, of every point that can fall into the window
/// or into one shifted from it by up to `margin` cells along the rack's axes. Writes at most
/// `capacity` of them to `uv` and returns their count, or -1 when there are more.
int WindowCoordinates(const PointStrips& strips, const Pose2& T_sensor_rack, double resolution,
                      double margin, Point2* uv, int capacity);
/// The window of those points shifted by (du, dv) cells: the window at the pose moved by
/// (du, dv) * resolution along the rack's x and y axes holds the cells (u - du, v - dv).
Window CutShifted(const Point2* uv, int count, double du, double dv);

/// The window of the same scene at the heading + pi: cell (c, r) -> (24 - c, 20 - r).
Window RotateHalfTurn(const Window& w);

/// Summed-area table of a window: sum[r * 26 + c] = number of occupied cells with
/// col < c and row < r.
struct IntegralImage {
  std::array<std::int32_t, kIntegralCols * kIntegralRows> sum{};

  /// Occupied cells in the w x h rectangle whose top-left cell is (col, row).
  std::int32_t RectSum(int col, int row, int w, int h) const {
    const int c0 = col, r0 = row, c1 = col + w, r1 = row + h;
    return sum[static_cast<std::size_t>(r1 * kIntegralCols + c1)] - sum[static_cast<std::size_t>(r0 * kIntegralCols + c1)] -
           sum[static_cast<std::size_t>(r1 * kIntegralCols + c0)] + sum[static_cast<std::size_t>(r0 * kIntegralCols + c0)];
  }
};

IntegralImage ComputeIntegralImage(const Window& w);

/// The Haar-like feature layouts. A feature is a grid of unit rectangles of cell_w x
/// cell_h cells whose top-left cell is (col, row):
///   kEdgeX          2x1 units: +left  - right
///   kEdgeY          1x2 units: +top   - bottom      (top = lower row index)
///   kLineX          3x1 units: -left  + 2 middle - right
///   kLineY          1x3 units: -top   + 2 middle - bottom
///   kChecker        2x2 units: +TL - TR - BL + BR
///   kCenterSurround 3x3 units: 8 centre - the 8 surrounding units
enum class HaarType : std::uint8_t { kEdgeX, kEdgeY, kLineX, kLineY, kChecker, kCenterSurround };

/// The name used in cascade files ("edge_x", "edge_y", "line_x", "line_y", "checker",
/// "center_surround").
const char* HaarTypeName(HaarType type);
/// Parses a HaarTypeName; false if unknown.
bool ParseHaarType(const std::string& name, HaarType* type);

struct HaarFeature {
  HaarType type = HaarType::kEdgeX;
  int col = 0, row = 0;        ///< [cells] top-left cell
  int cell_w = 1, cell_h = 1;  ///< [cells] size of one unit rectangle

  int units_x() const;
  int units_y() const;
  int width() const { return units_x() * cell_w; }   ///< [cells]
  int height() const { return units_y() * cell_h; }  ///< [cells]
  /// Positive unit sizes and the whole feature inside the window.
  bool Valid() const;
  bool operator==(const HaarFeature& o) const {
    return type == o.type && col == o.col && row == o.row && cell_w == o.cell_w && cell_h == o.cell_h;
  }
};

/// The feature's value from the integral image.
std::int32_t EvaluateFeature(const HaarFeature& f, const IntegralImage& ii);
/// The same value by summing the window's cells directly (the slow obvious reference).
std::int32_t EvaluateFeatureDirect(const HaarFeature& f, const Window& w);
/// Every valid feature in the window, in a fixed order (type, cell_h, cell_w, row, col).
std::vector<HaarFeature> EnumerateHaarFeatures();

/// A feature as signed taps into the flat integral image: value = sum(weight * sum[offset]).
/// At most 16 taps (a 3x3 grid has 16 corners).
struct FeatureTaps {
  std::array<std::int16_t, 16> offset{};
  std::array<std::int16_t, 16> weight{};
  int count = 0;
};
FeatureTaps CompileFeature(const HaarFeature& f);
inline std::int32_t EvaluateTaps(const FeatureTaps& t, const std::int32_t* sum) {
  std::int32_t v = 0;
  for (int i = 0; i < t.count; ++i) v += t.weight[static_cast<std::size_t>(i)] * sum[t.offset[static_cast<std::size_t>(i)]];
  return v;
}

/// A Gentle AdaBoost regression stump.
struct Stump {
  HaarFeature feature;
  std::int32_t threshold = 0;  ///< value < threshold -> left, else right
  double left = 0.0;
  double right = 0.0;
};

struct CascadeStage {
  std::vector<Stump> stumps;
  double threshold = 0.0;  ///< pass when the sum of the stumps' outputs >= threshold
};

/// What the cascade says about one window.
struct CascadeResult {
  bool accepted = false;
  int stages_passed = 0;   ///< stages whose sum reached their threshold
  double last_sum = 0.0;   ///< the sum of the last stage evaluated
  double last_margin = 0.0;  ///< last_sum - that stage's threshold (< 0 if rejected there)
  /// A monotone confidence for PR/ROC curves: k + (1 + tanh(last_margin)) / 2, where k is
  /// the number of stages passed before the last evaluated one. A window rejected at stage
  /// k scores in [k, k + 0.5); an accepted one in [S - 0.5, S) for S stages. Thresholding
  /// the score at S - 0.5 is exactly the cascade's decision.
  double score = 0.0;
};

/// A loaded cascade. Contract: immutable after construction; every method is const and
/// safe to call from any number of threads at once. An empty cascade accepts everything.
class HaarCascade {
 public:
  HaarCascade() = default;
  HaarCascade(std::vector<CascadeStage> stages, double resolution, std::string rack);

  /// True if the window passes every stage; `confidence` gets CascadeResult::score.
  bool Classify(const Window& w, double* confidence = nullptr) const;
  CascadeResult Evaluate(const Window& w) const;
  CascadeResult Evaluate(const IntegralImage& ii) const;
  /// Stops after `max_stages` stages (the trainer's "passes stages 0..k-1" test).
  CascadeResult EvaluatePrefix(const IntegralImage& ii, int max_stages) const;

  int stage_count() const { return static_cast<int>(stages_.size()); }
  int weak_count() const { return static_cast<int>(stumps_.size()); }
  const std::vector<CascadeStage>& stages() const { return stages_; }
  double resolution() const { return resolution_; }  ///< [m/cell] the window's cells
  const std::string& rack() const { return rack_; }
  /// The score threshold equivalent to the cascade's decision (S - 0.5).
  double accept_score() const { return stage_count() - 0.5; }

 private:
  struct CompiledStump {
    FeatureTaps taps;
    std::int32_t threshold;
    double left, right;
  };
  std::vector<CascadeStage> stages_;
  std::vector<CompiledStump> stumps_;   // all stages' stumps, in order
  std::vector<int> stage_begin_;        // stage s uses stumps_[stage_begin_[s], stage_begin_[s + 1])
  double resolution_ = 0.0528;
  std::string rack_;
};

}  // namespace rackdet
