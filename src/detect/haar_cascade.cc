#include "rackdet/detect/haar_cascade.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

namespace rackdet {
namespace {

constexpr double kHalfCols = kWindowCols / 2.0;  // 12.5: the origin is the centre of cell 12
constexpr double kHalfRows = kWindowRows / 2.0;  // 10.5: ... and of row 10

/// Weight of unit rectangle (ux, uy) of a feature type.
int UnitWeight(HaarType type, int ux, int uy) {
  switch (type) {
    case HaarType::kEdgeX: return ux == 0 ? 1 : -1;
    case HaarType::kEdgeY: return uy == 0 ? 1 : -1;
    case HaarType::kLineX: return ux == 1 ? 2 : -1;
    case HaarType::kLineY: return uy == 1 ? 2 : -1;
    case HaarType::kChecker: return (ux + uy) % 2 == 0 ? 1 : -1;
    case HaarType::kCenterSurround: return (ux == 1 && uy == 1) ? 8 : -1;
  }
  return 0;
}

}  // namespace

int Window::Count() const {
  int n = 0;
  for (const std::uint8_t c : cells) n += c;
  return n;
}

namespace {

// The cells of the points in [begin, end) under T_sensor_rack.
template <typename It>
Window CutWindow(It begin, It end, const Pose2& T_sensor_rack, double resolution) {
  Window w;
  const Pose2 T_rack_sensor = T_sensor_rack.Inverse();
  const double c = std::cos(T_rack_sensor.yaw), s = std::sin(T_rack_sensor.yaw);
  const double inv_res = 1.0 / resolution;
  for (It it = begin; it != end; ++it) {
    const Point2& p = *it;
    // p_rack = T_rack_sensor * p_sensor, then into cells.
    const double u = (T_rack_sensor.x + c * p.x() - s * p.y()) * inv_res + kHalfCols;
    const double v = (T_rack_sensor.y + s * p.x() + c * p.y()) * inv_res + kHalfRows;
    if (!(u >= 0.0 && v >= 0.0 && u < kWindowCols && v < kWindowRows)) continue;
    w.set(static_cast<int>(u), static_cast<int>(v), 1);
  }
  return w;
}

}  // namespace

Window ExtractWindow(const Points2& points_sensor, const Pose2& T_sensor_rack, double resolution) {
  return CutWindow(points_sensor.begin(), points_sensor.end(), T_sensor_rack, resolution);
}

Window ExtractWindowSortedByX(const Points2& points_by_x, const Pose2& T_sensor_rack,
                              double resolution) {
  // A point in the window is at most the window's half-diagonal from the rack origin (a
  // rigid motion keeps distances), so its x differs from the origin's by no more; one cell
  // more keeps rounding well away from the cut.
  const double radius = (std::hypot(kHalfCols, kHalfRows) + 1.0) * resolution;
  const auto below = [](const Point2& p, double x) { return p.x() < x; };
  const auto first = std::lower_bound(points_by_x.begin(), points_by_x.end(),
                                      T_sensor_rack.x - radius, below);
  const auto last = std::lower_bound(first, points_by_x.end(), T_sensor_rack.x + radius, below);
  return CutWindow(first, last, T_sensor_rack, resolution);
}

void SortByX(const Points2& points, Points2* out) {
  out->clear();
  for (const Point2& p : points) {
    if (std::isfinite(p.x()) && std::isfinite(p.y())) out->push_back(p);
  }
  std::sort(out->begin(), out->end(), [](const Point2& a, const Point2& b) { return a.x() < b.x(); });
}

Window RotateHalfTurn(const Window& w) {
  Window r;
  for (int row = 0; row < kWindowRows; ++row) {
    for (int col = 0; col < kWindowCols; ++col) {
      r.set(kWindowCols - 1 - col, kWindowRows - 1 - row, w.at(col, row));
    }
  }
  return r;
}

IntegralImage ComputeIntegralImage(const Window& w) {
  IntegralImage ii;  // row 0 and column 0 stay zero
  for (int row = 0; row < kWindowRows; ++row) {
    std::int32_t row_sum = 0;
    const std::size_t above = static_cast<std::size_t>(row * kIntegralCols);
    const std::size_t here = above + kIntegralCols;
    for (int col = 0; col < kWindowCols; ++col) {
      row_sum += w.at(col, row);
      ii.sum[here + static_cast<std::size_t>(col) + 1] = ii.sum[above + static_cast<std::size_t>(col) + 1] + row_sum;
    }
  }
  return ii;
}

const char* HaarTypeName(HaarType type) {
  switch (type) {
    case HaarType::kEdgeX: return "edge_x";
    case HaarType::kEdgeY: return "edge_y";
    case HaarType::kLineX: return "line_x";
    case HaarType::kLineY: return "line_y";
    case HaarType::kChecker: return "checker";
    case HaarType::kCenterSurround: return "center_surround";
  }
  return "?";
}

bool ParseHaarType(const std::string& name, HaarType* type) {
  for (HaarType t : {HaarType::kEdgeX, HaarType::kEdgeY, HaarType::kLineX, HaarType::kLineY,
                     HaarType::kChecker, HaarType::kCenterSurround}) {
    if (name == HaarTypeName(t)) {
      *type = t;
      return true;
    }
  }
  return false;
}

int HaarFeature::units_x() const {
  switch (type) {
    case HaarType::kEdgeX: return 2;
    case HaarType::kLineX: case HaarType::kCenterSurround: return 3;
    case HaarType::kChecker: return 2;
    default: return 1;
  }
}

int HaarFeature::units_y() const {
  switch (type) {
    case HaarType::kEdgeY: return 2;
    case HaarType::kLineY: case HaarType::kCenterSurround: return 3;
    case HaarType::kChecker: return 2;
    default: return 1;
  }
}

bool HaarFeature::Valid() const {
  return cell_w >= 1 && cell_h >= 1 && col >= 0 && row >= 0 && col + width() <= kWindowCols &&
         row + height() <= kWindowRows;
}

std::int32_t EvaluateFeature(const HaarFeature& f, const IntegralImage& ii) {
  std::int32_t v = 0;
  for (int uy = 0; uy < f.units_y(); ++uy) {
    for (int ux = 0; ux < f.units_x(); ++ux) {
      v += UnitWeight(f.type, ux, uy) * ii.RectSum(f.col + ux * f.cell_w, f.row + uy * f.cell_h, f.cell_w, f.cell_h);
    }
  }
  return v;
}

std::int32_t EvaluateFeatureDirect(const HaarFeature& f, const Window& w) {
  std::int32_t v = 0;
  for (int row = f.row; row < f.row + f.height(); ++row) {
    for (int col = f.col; col < f.col + f.width(); ++col) {
      v += UnitWeight(f.type, (col - f.col) / f.cell_w, (row - f.row) / f.cell_h) * w.at(col, row);
    }
  }
  return v;
}

std::vector<HaarFeature> EnumerateHaarFeatures() {
  std::vector<HaarFeature> out;
  for (HaarType t : {HaarType::kEdgeX, HaarType::kEdgeY, HaarType::kLineX, HaarType::kLineY,
                     HaarType::kChecker, HaarType::kCenterSurround}) {
    for (int h = 1; h <= kWindowRows; ++h) {
      for (int w = 1; w <= kWindowCols; ++w) {
        for (int row = 0; row < kWindowRows; ++row) {
          for (int col = 0; col < kWindowCols; ++col) {
            HaarFeature f{t, col, row, w, h};
            if (f.Valid()) out.push_back(f);
          }
        }
      }
    }
  }
  return out;
}

FeatureTaps CompileFeature(const HaarFeature& f) {
  // Each unit rectangle adds its weight to four corners of a (units+1)^2 corner grid; shared
  // corners merge, and corners whose weights cancel are dropped.
  std::array<int, 16> grid{};
  const int gx = f.units_x() + 1;
  for (int uy = 0; uy < f.units_y(); ++uy) {
    for (int ux = 0; ux < f.units_x(); ++ux) {
      const int wgt = UnitWeight(f.type, ux, uy);
      grid[static_cast<std::size_t>(uy * gx + ux)] += wgt;
      grid[static_cast<std::size_t>(uy * gx + ux + 1)] -= wgt;
      grid[static_cast<std::size_t>((uy + 1) * gx + ux)] -= wgt;
      grid[static_cast<std::size_t>((uy + 1) * gx + ux + 1)] += wgt;
    }
  }
  FeatureTaps t;
  for (int cy = 0; cy <= f.units_y(); ++cy) {
    for (int cx = 0; cx <= f.units_x(); ++cx) {
      const int wgt = grid[static_cast<std::size_t>(cy * gx + cx)];
      if (wgt == 0) continue;
      const int offset = (f.row + cy * f.cell_h) * kIntegralCols + f.col + cx * f.cell_w;
      t.offset[static_cast<std::size_t>(t.count)] = static_cast<std::int16_t>(offset);
      t.weight[static_cast<std::size_t>(t.count)] = static_cast<std::int16_t>(wgt);
      ++t.count;
    }
  }
  return t;
}

HaarCascade::HaarCascade(std::vector<CascadeStage> stages, double resolution, std::string rack)
    : stages_(std::move(stages)), resolution_(resolution), rack_(std::move(rack)) {
  for (const CascadeStage& stage : stages_) {
    stage_begin_.push_back(static_cast<int>(stumps_.size()));
    for (const Stump& s : stage.stumps) {
      stumps_.push_back({CompileFeature(s.feature), s.threshold, s.left, s.right});
    }
  }
  stage_begin_.push_back(static_cast<int>(stumps_.size()));
}

bool HaarCascade::Classify(const Window& w, double* confidence) const {
  const CascadeResult r = Evaluate(w);
  if (confidence) *confidence = r.score;
  return r.accepted;
}

CascadeResult HaarCascade::Evaluate(const Window& w) const { return Evaluate(ComputeIntegralImage(w)); }

CascadeResult HaarCascade::Evaluate(const IntegralImage& ii) const { return EvaluatePrefix(ii, stage_count()); }

CascadeResult HaarCascade::EvaluatePrefix(const IntegralImage& ii, int max_stages) const {
  CascadeResult r;
  r.accepted = true;
  const int n = std::min(max_stages, stage_count());
  for (int s = 0; s < n; ++s) {
    // The sum runs in stump order from 0.0, exactly as the trainer accumulates it, so a
    // threshold chosen on training sums reproduces bit for bit.
    double sum = 0.0;
    for (int i = stage_begin_[static_cast<std::size_t>(s)]; i < stage_begin_[static_cast<std::size_t>(s) + 1]; ++i) {
      const CompiledStump& st = stumps_[static_cast<std::size_t>(i)];
      sum += EvaluateTaps(st.taps, ii.sum.data()) < st.threshold ? st.left : st.right;
    }
    r.last_sum = sum;
    r.last_margin = sum - stages_[static_cast<std::size_t>(s)].threshold;
    r.score = s + 0.5 * (1.0 + std::tanh(r.last_margin));
    if (r.last_margin < 0.0) {
      // tanh of a tiny negative margin can round the score up to s + 0.5, the score of
      // a pass; keep a rejection strictly below it.
      r.score = std::min(r.score, std::nextafter(s + 0.5, -std::numeric_limits<double>::infinity()));
      r.accepted = false;
      return r;
    }
    r.stages_passed = s + 1;
  }
  if (n == 0) r.score = 0.0;
  return r;
}

}  // namespace rackdet
