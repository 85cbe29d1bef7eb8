#include "rackdet/detect/haar_cascade.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <utility>

#include "detect/internal/byte_order.h"

namespace rackdet {
namespace {

constexpr double kHalfCols = kWindowCols / 2.0;  // 12.5: the origin is the centre of cell 12
constexpr double kHalfRows = kWindowRows / 2.0;  // 10.5: ... and of row 10

using internal::kLittleEndian;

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

// The cells of the points in [begin, end) under T_sensor_rack. Points farther than
// `radius` [m] from the rack origin along y cannot fall into the window (see
// ExtractWindow(PointStrips)) and are skipped before their transform; radius = inf keeps all.
template <typename It>
Window CutWindow(It begin, It end, const Pose2& T_sensor_rack, double resolution,
                 double radius = std::numeric_limits<double>::infinity()) {
  Window w;
  const Pose2 T_rack_sensor = T_sensor_rack.Inverse();
  const double c = std::cos(T_rack_sensor.yaw), s = std::sin(T_rack_sensor.yaw);
  const double inv_res = 1.0 / resolution;
  const double y_lo = T_sensor_rack.y - radius, y_hi = T_sensor_rack.y + radius;
  for (It it = begin; it != end; ++it) {
    const Point2& p = *it;
    if (!(p.y() >= y_lo && p.y() <= y_hi)) continue;
    // p_rack = T_rack_sensor * p_sensor, then into cells.
    const double u = (T_rack_sensor.x + c * p.x() - s * p.y()) * inv_res + kHalfCols;
    const double v = (T_rack_sensor.y + s * p.x() + c * p.y()) * inv_res + kHalfRows;
    if (!(u >= 0.0 && v >= 0.0 && u < kWindowCols && v < kWindowRows)) continue;
    w.cells[static_cast<std::size_t>(static_cast<int>(v) * kWindowCols + static_cast<int>(u))] = 1;
  }
  return w;
}

}  // namespace

Window ExtractWindow(const Points2& points_sensor, const Pose2& T_sensor_rack, double resolution) {
  return CutWindow(points_sensor.begin(), points_sensor.end(), T_sensor_rack, resolution);
}

void BinByX(const Points2& points, PointStrips* out) {
  constexpr double kStrip = 0.125;   // [m]
  constexpr double kMaxStrips = static_cast<double>(PointStrips::kMaxStrips);
  double x0 = std::numeric_limits<double>::infinity(), x1 = -x0;
  std::size_t finite = 0;
  for (const Point2& p : points) {
    if (!(std::isfinite(p.x()) && std::isfinite(p.y()))) continue;
    x0 = std::min(x0, p.x());
    x1 = std::max(x1, p.x());
    ++finite;
  }
  out->points.resize(finite);
  if (finite == 0) {
    out->begin.assign(1, 0);
    out->x0 = 0.0;
    out->width = kStrip;
    return;
  }
  // The strip of a point is floor((x - x0) / width), clamped into range.
  out->x0 = x0;
  out->width = std::max(kStrip, (x1 - x0) / (kMaxStrips - 1.0));
  const double inv = 1.0 / out->width;
  const std::size_t strips = static_cast<std::size_t>(std::min(kMaxStrips, (x1 - x0) * inv + 1.0));
  const auto strip_of = [&](double x) {
    return std::min(strips - 1, static_cast<std::size_t>((x - x0) * inv));
  };
  std::vector<std::uint32_t>& begin = out->begin;
  begin.assign(strips + 1, 0);
  for (const Point2& p : points) {
    if (std::isfinite(p.x()) && std::isfinite(p.y())) ++begin[strip_of(p.x()) + 1];
  }
  for (std::size_t s = 1; s <= strips; ++s) begin[s] += begin[s - 1];
  // Scatter: begin[s] runs through strip s and ends at its end, the next strip's start;
  // shifted back by one strip afterwards.
  for (const Point2& p : points) {
    if (std::isfinite(p.x()) && std::isfinite(p.y())) out->points[begin[strip_of(p.x())]++] = p;
  }
  for (std::size_t s = strips; s > 0; --s) begin[s] = begin[s - 1];
  begin[0] = 0;
}

namespace {

// The points of the strips that x in [x - radius, x + radius] reaches, as [*first, *last)
// indices into strips.points; false when none is (the radius's spare cell covers the
// rounding of a point's strip).
bool StripRange(const PointStrips& strips, double x, double radius, std::size_t* first,
                std::size_t* last) {
  const std::size_t n = strips.strips();
  if (n == 0 || !std::isfinite(x)) return false;
  const double top = static_cast<double>(n - 1);
  const double lo = std::floor((x - radius - strips.x0) / strips.width);
  const double hi = std::floor((x + radius - strips.x0) / strips.width);
  if (hi < 0.0 || lo > top) return false;
  // Clamped as doubles: a far pose must not convert out of size_t's range.
  *first = strips.begin[static_cast<std::size_t>(std::max(lo, 0.0))];
  *last = strips.begin[static_cast<std::size_t>(std::min(hi, top)) + 1];
  return true;
}

}  // namespace

Window ExtractWindow(const PointStrips& strips, const Pose2& T_sensor_rack, double resolution) {
  // A point in the window is at most the window's half-diagonal from the rack origin (a
  // rigid motion keeps distances), so its x and its y differ from the origin's by no more;
  // one cell more keeps rounding well away from the cut.
  const double radius = (std::hypot(kHalfCols, kHalfRows) + 1.0) * resolution;
  std::size_t first = 0, last = 0;
  if (!StripRange(strips, T_sensor_rack.x, radius, &first, &last)) return Window{};
  const auto begin = strips.points.begin();
  return CutWindow(begin + static_cast<std::ptrdiff_t>(first),
                   begin + static_cast<std::ptrdiff_t>(last), T_sensor_rack, resolution, radius);
}

int WindowCoordinates(const PointStrips& strips, const Pose2& T_sensor_rack, double resolution,
                      double margin, Point2* uv, int capacity) {
  const double radius = (std::hypot(kHalfCols + margin, kHalfRows + margin) + 1.0) * resolution;
  std::size_t first = 0, last = 0;
  if (!StripRange(strips, T_sensor_rack.x, radius, &first, &last)) return 0;
  const Pose2 T_rack_sensor = T_sensor_rack.Inverse();
  const double c = std::cos(T_rack_sensor.yaw), s = std::sin(T_rack_sensor.yaw);
  const double inv_res = 1.0 / resolution;
  const double y_lo = T_sensor_rack.y - radius, y_hi = T_sensor_rack.y + radius;
  const double u_lo = -margin, v_lo = -margin;
  const double u_hi = kWindowCols + margin, v_hi = kWindowRows + margin;
  int count = 0;
  for (std::size_t i = first; i < last; ++i) {
    const Point2& p = strips.points[i];
    if (!(p.y() >= y_lo && p.y() <= y_hi)) continue;
    const double u = (T_rack_sensor.x + c * p.x() - s * p.y()) * inv_res + kHalfCols;
    const double v = (T_rack_sensor.y + s * p.x() + c * p.y()) * inv_res + kHalfRows;
    if (!(u >= u_lo && v >= v_lo && u < u_hi && v < v_hi)) continue;
    if (count == capacity) return -1;
    uv[count++] = Point2(u, v);
  }
  return count;
}

Window CutShifted(const Point2* uv, int count, double du, double dv) {
  Window w;
  for (int i = 0; i < count; ++i) {
    const double u = uv[i].x() - du, v = uv[i].y() - dv;
    if (!(u >= 0.0 && v >= 0.0 && u < kWindowCols && v < kWindowRows)) continue;
    w.cells[static_cast<std::size_t>(static_cast<int>(v) * kWindowCols + static_cast<int>(u))] = 1;
  }
  return w;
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
  const std::uint8_t* cells = w.cells.data();
  std::int32_t* sum = ii.sum.data();
  for (int row = 0; row < kWindowRows; ++row, cells += kWindowCols) {
    // The running counts along the row, eight cells to a word: multiplying a word of 0/1
    // bytes by 0x0101..01 leaves in byte b the sum of bytes 0..b (little-endian; a count
    // <= 25 never carries into the next byte), and the word's last byte carries on.
    std::uint8_t run[32] = {};
    std::memcpy(run, cells, kWindowCols);
    if (kLittleEndian) {
      std::uint64_t carry = 0;
      for (int k = 0; k < 32; k += 8) {
        std::uint64_t word = 0;
        std::memcpy(&word, run + k, sizeof(word));
        word = word * 0x0101010101010101ull + carry * 0x0101010101010101ull;
        std::memcpy(run + k, &word, sizeof(word));
        carry = word >> 56;
      }
    } else {
      for (int col = 1; col < kWindowCols; ++col) run[col] = static_cast<std::uint8_t>(run[col] + run[col - 1]);
    }
    // Row r + 1 of the table is row r plus those counts (a loop the compiler vectorises).
    const std::int32_t* above = sum + row * kIntegralCols + 1;
    std::int32_t* here = sum + (row + 1) * kIntegralCols + 1;
    for (int col = 0; col < kWindowCols; ++col) here[col] = above[col] + run[col];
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
