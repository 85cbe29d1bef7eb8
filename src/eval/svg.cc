#include "rackdet/eval/svg.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <stdexcept>

namespace rackdet {
namespace {

constexpr double kTitleHeight = 36.0;   // [px]
constexpr double kLegendHeight = 78.0;  // [px]
constexpr double kPlotMargin = 8.0;     // [px] between the view's edge and the plot's edge

/// A pixel coordinate with two decimals: enough for any screen, small files.
std::string F(double v) {
  if (!std::isfinite(v)) return "0";
  char buf[48];
  const auto r = std::to_chars(buf, buf + sizeof(buf), v, std::chars_format::fixed, 2);
  if (r.ec != std::errc()) return "0";
  return std::string(buf, r.ptr);
}

/// A number for a human: %g after rounding to the tick step, so 0.30000000004 reads 0.3.
std::string Human(double v, double step = 0.0) {
  if (step > 0.0) v = std::round(v / step) * step;
  if (std::fabs(v) < 1e-12) v = 0.0;
  char buf[48];
  std::snprintf(buf, sizeof(buf), "%g", v);
  return buf;
}

/// The smallest of 1, 2, 5 x 10^k not below `raw`.
double NiceStep(double raw) {
  if (!(raw > 0.0) || !std::isfinite(raw)) return 1.0;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (const double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * p >= raw * (1.0 - 1e-9)) return m * p;
  }
  return 10.0 * p;
}

/// Sensor frame -> page: x forward is up, y left is left.
struct View {
  double cx = 0.0, cy = 0.0;  // [px] page position of the sensor
  double scale = 1.0;         // [px/m]
  double half_extent = 1.0;   // [m]

  double U(const Point2& p) const { return cx - p.y() * scale; }
  double V(const Point2& p) const { return cy - p.x() * scale; }
  bool Inside(const Point2& p) const {
    return std::fabs(p.x()) <= half_extent && std::fabs(p.y()) <= half_extent;
  }
  std::string Xy(const Point2& p) const { return F(U(p)) + "," + F(V(p)); }
};

/// The rack frame's extent: legs' outer edges and panel ends. Empty models give a 0.1 m box.
void Footprint(const RackModel& m, Point2* lo, Point2* hi) {
  *lo = Point2::Constant(1e300);
  *hi = Point2::Constant(-1e300);
  for (const RackLeg& leg : m.legs) {
    const Point2 h = Point2::Constant(leg.size / 2.0);
    *lo = lo->cwiseMin(leg.center - h);
    *hi = hi->cwiseMax(leg.center + h);
  }
  for (const RackPanel& p : m.panels) {
    *lo = lo->cwiseMin(p.a).cwiseMin(p.b);
    *hi = hi->cwiseMax(p.a).cwiseMax(p.b);
  }
  if (lo->x() > hi->x()) {
    *lo = Point2::Constant(-0.05);
    *hi = Point2::Constant(0.05);
  }
}

/// Radius around the rack origin that holds the whole model.
double RackRadius(const SvgRack& r) {
  if (r.model == nullptr) return 0.3;
  Point2 lo, hi;
  Footprint(*r.model, &lo, &hi);
  return std::max(lo.norm(), hi.norm()) * 1.5;  // also holds the diagonal corners
}

double FitHalfExtent(const ScanPicture& pic) {
  double m = 0.0;
  auto grow = [&m](const Point2& p) {
    if (std::isfinite(p.x()) && std::isfinite(p.y())) m = std::max({m, std::fabs(p.x()), std::fabs(p.y())});
  };
  for (const Point2& p : pic.points) grow(p);
  for (const Point2& p : pic.extra_points) grow(p);
  for (const auto* racks : {&pic.truth, &pic.detections}) {
    for (const SvgRack& r : *racks) {
      const double rad = RackRadius(r);
      m = std::max({m, std::fabs(r.T_sensor_rack.x) + rad, std::fabs(r.T_sensor_rack.y) + rad});
    }
  }
  if (m <= 0.0) return 5.0;
  return std::max(1.0, m * 1.08);
}

void Polygon(std::string* out, const View& v, const std::vector<Point2>& corners, const char* cls) {
  *out += "<polygon class=\"";
  *out += cls;
  *out += "\" points=\"";
  for (std::size_t i = 0; i < corners.size(); ++i) {
    if (i) out->push_back(' ');
    *out += v.Xy(corners[i]);
  }
  *out += "\"/>\n";
}

/// An arrow from a to b (sensor frame) with a head of `head` px.
void Arrow(std::string* out, const View& v, const Point2& a, const Point2& b, const char* cls,
           double head = 9.0) {
  const double u0 = v.U(a), v0 = v.V(a), u1 = v.U(b), v1 = v.V(b);
  *out += "<line class=\"" + std::string(cls) + "\" x1=\"" + F(u0) + "\" y1=\"" + F(v0) +
          "\" x2=\"" + F(u1) + "\" y2=\"" + F(v1) + "\"/>\n";
  const double du = u1 - u0, dv = v1 - v0, len = std::hypot(du, dv);
  if (len < 1e-9) return;
  const double eu = du / len, ev = dv / len;
  const double bu = u1 - eu * head, bv = v1 - ev * head;
  *out += "<polygon class=\"" + std::string(cls) + "-head\" points=\"" + F(u1) + "," + F(v1) + " " +
          F(bu - ev * head * 0.45) + "," + F(bv + eu * head * 0.45) + " " + F(bu + ev * head * 0.45) +
          "," + F(bv - eu * head * 0.45) + "\"/>\n";
}

void DrawRack(std::string* out, const View& v, const SvgRack& r, const char* cls) {
  const Pose2& T = r.T_sensor_rack;
  *out += "<g class=\"rack " + std::string(cls) + "\">\n";
  double arrow_len = 0.3;
  if (r.model != nullptr) {
    const RackModel& m = *r.model;
    Point2 lo, hi;
    Footprint(m, &lo, &hi);
    Polygon(out, v,
            {T * Point2(lo.x(), lo.y()), T * Point2(hi.x(), lo.y()), T * Point2(hi.x(), hi.y()),
             T * Point2(lo.x(), hi.y())},
            "outline");
    for (const RackLeg& leg : m.legs) {
      const double h = leg.size / 2.0;
      if (leg.shape == RackLeg::Shape::kRound) {
        const Point2 c = T * leg.center;
        *out += "<circle class=\"leg\" cx=\"" + F(v.U(c)) + "\" cy=\"" + F(v.V(c)) + "\" r=\"" +
                F(std::max(1.5, h * v.scale)) + "\"/>\n";
      } else {
        const Point2& c = leg.center;
        Polygon(out, v,
                {T * Point2(c.x() - h, c.y() - h), T * Point2(c.x() + h, c.y() - h),
                 T * Point2(c.x() + h, c.y() + h), T * Point2(c.x() - h, c.y() + h)},
                "leg");
      }
    }
    for (const RackPanel& p : m.panels) {
      const Point2 a = T * p.a, b = T * p.b;
      *out += "<line class=\"panel\" x1=\"" + F(v.U(a)) + "\" y1=\"" + F(v.V(a)) + "\" x2=\"" +
              F(v.U(b)) + "\" y2=\"" + F(v.V(b)) + "\"/>\n";
    }
    arrow_len = std::max(0.2, 0.6 * hi.x());
  } else {
    const Point2 c = T * Point2::Zero();
    *out += "<circle class=\"origin\" cx=\"" + F(v.U(c)) + "\" cy=\"" + F(v.V(c)) + "\" r=\"4\"/>\n";
  }
  Arrow(out, v, T * Point2::Zero(), T * Point2(arrow_len, 0.0), "axis-arrow");
  const Point2 at = T * Point2::Zero();
  *out += "<text class=\"label\" x=\"" + F(v.U(at) + 6.0) + "\" y=\"" + F(v.V(at) - 6.0) + "\">" +
          XmlEscape(r.label) + "</text>\n";
  *out += "</g>\n";
}

void DrawFov(std::string* out, const View& v, double a0, double a1) {
  if (!(a1 > a0)) return;
  const double R = v.half_extent * 1.5;  // beyond the corners; the clip path trims it
  if (a1 - a0 >= 2.0 * kPi - 1e-9) {
    *out += "<circle class=\"fov\" cx=\"" + F(v.cx) + "\" cy=\"" + F(v.cy) + "\" r=\"" + F(R * v.scale) + "\"/>\n";
    return;
  }
  const Point2 p0(R * std::cos(a0), R * std::sin(a0)), p1(R * std::cos(a1), R * std::sin(a1));
  // Counter-clockwise in the sensor frame is counter-clockwise on the page too (the view is
  // a rotation, not a mirror), which is SVG's sweep-flag 0.
  *out += "<path class=\"fov\" d=\"M " + F(v.cx) + "," + F(v.cy) + " L " + v.Xy(p0) + " A " +
          F(R * v.scale) + "," + F(R * v.scale) + " 0 " + (a1 - a0 > kPi ? "1" : "0") + " 0 " +
          v.Xy(p1) + " Z\"/>\n";
}

const char* kScanStyle =
    "<style>\n"
    "  .bg { fill: #ffffff; }\n"
    "  .grid { stroke: #e4e4e4; stroke-width: 1; }\n"
    "  .gridaxis { stroke: #b0b0b0; stroke-width: 1.2; }\n"
    "  .gridlabel { font: 10px sans-serif; fill: #909090; }\n"
    "  .fov { fill: #fff4c2; fill-opacity: 0.5; stroke: #e0c060; stroke-width: 0.8; }\n"
    "  .pt { fill: #202020; }\n"
    "  .extra { fill: none; stroke: #1f78b4; stroke-width: 1.2; }\n"
    "  .sensor { fill: #1f78b4; stroke: #ffffff; stroke-width: 1.5; }\n"
    "  .heading { stroke: #1f78b4; stroke-width: 2; }\n"
    "  .heading-head { fill: #1f78b4; }\n"
    "  .truth .outline, .truth .leg, .truth .panel, .truth .axis-arrow { stroke: #1a9641; stroke-width: 1.6; stroke-dasharray: 6 4; }\n"
    "  .truth .outline { fill: none; }\n"
    "  .truth .leg { fill: #1a9641; fill-opacity: 0.25; stroke-dasharray: none; }\n"
    "  .truth .axis-arrow-head, .truth .origin { fill: #1a9641; }\n"
    "  .truth .label { fill: #1a9641; }\n"
    "  .detection .outline, .detection .leg, .detection .panel, .detection .axis-arrow { stroke: #d7191c; stroke-width: 1.6; }\n"
    "  .detection .outline { fill: none; }\n"
    "  .detection .leg { fill: #d7191c; fill-opacity: 0.25; }\n"
    "  .detection .axis-arrow-head, .detection .origin { fill: #d7191c; }\n"
    "  .detection .label { fill: #d7191c; }\n"
    "  .label { font: bold 12px sans-serif; }\n"
    "  .title { font: bold 16px sans-serif; fill: #202020; }\n"
    "  .legend { font: 12px sans-serif; fill: #303030; }\n"
    "  .scalebar { stroke: #202020; stroke-width: 3; }\n"
    "</style>\n";

}  // namespace

std::string XmlEscape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
  for (const char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default: out.push_back(c);
    }
  }
  return out;
}

std::string RenderScanSvg(const ScanPicture& pic) {
  const double side = std::max(200, pic.size_px);
  const double width = side, height = kTitleHeight + side + kLegendHeight;
  View v;
  v.half_extent = pic.half_extent_m > 0.0 ? pic.half_extent_m : FitHalfExtent(pic);
  v.cx = side / 2.0;
  v.cy = kTitleHeight + side / 2.0;
  v.scale = (side / 2.0 - kPlotMargin) / v.half_extent;

  std::string out;
  out.reserve(4096 + 64 * (pic.points.size() + pic.extra_points.size()));
  out += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  out += "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + F(width) + "\" height=\"" + F(height) +
         "\" viewBox=\"0 0 " + F(width) + " " + F(height) + "\">\n";
  out += kScanStyle;
  const double plot_x0 = kPlotMargin, plot_y0 = kTitleHeight + kPlotMargin;
  const double plot_side = side - 2.0 * kPlotMargin;
  out += "<defs><clipPath id=\"view\"><rect x=\"" + F(plot_x0) + "\" y=\"" + F(plot_y0) + "\" width=\"" +
         F(plot_side) + "\" height=\"" + F(plot_side) + "\"/></clipPath></defs>\n";
  out += "<rect class=\"bg\" x=\"0\" y=\"0\" width=\"" + F(width) + "\" height=\"" + F(height) + "\"/>\n";
  out += "<text class=\"title\" x=\"" + F(kPlotMargin) + "\" y=\"24\">" + XmlEscape(pic.title) + "</text>\n";

  // Grid: lines of constant x (horizontal on the page) and constant y (vertical).
  const double step = NiceStep(v.half_extent / 5.0);
  const int n = static_cast<int>(std::floor(v.half_extent / step + 1e-9));
  out += "<g id=\"grid\">\n";
  for (int k = -n; k <= n; ++k) {
    const double w = k * step;
    const char* cls = k == 0 ? "gridaxis" : "grid";
    const double page_v = v.V(Point2(w, 0.0)), page_u = v.U(Point2(0.0, w));
    out += "<line class=\"" + std::string(cls) + "\" x1=\"" + F(plot_x0) + "\" y1=\"" + F(page_v) +
           "\" x2=\"" + F(plot_x0 + plot_side) + "\" y2=\"" + F(page_v) + "\"/>\n";
    out += "<line class=\"" + std::string(cls) + "\" x1=\"" + F(page_u) + "\" y1=\"" + F(plot_y0) +
           "\" x2=\"" + F(page_u) + "\" y2=\"" + F(plot_y0 + plot_side) + "\"/>\n";
    if (k != 0) {
      out += "<text class=\"gridlabel\" x=\"" + F(plot_x0 + 3.0) + "\" y=\"" + F(page_v - 3.0) + "\">x " +
             Human(w, step) + "</text>\n";
      out += "<text class=\"gridlabel\" x=\"" + F(page_u + 3.0) + "\" y=\"" + F(plot_y0 + plot_side - 4.0) +
             "\">y " + Human(w, step) + "</text>\n";
    }
  }
  out += "</g>\n";

  out += "<g clip-path=\"url(#view)\">\n";
  DrawFov(&out, v, pic.fov_min, pic.fov_max);

  // Racks below the points, so that one sees whether the points fall on the legs.
  out += "<g id=\"truth\">\n";
  for (const SvgRack& r : pic.truth) DrawRack(&out, v, r, "truth");
  out += "</g>\n<g id=\"detections\">\n";
  for (const SvgRack& r : pic.detections) DrawRack(&out, v, r, "detection");
  out += "</g>\n";

  std::size_t outside = 0;
  const double pr = std::clamp(side / 500.0, 1.2, 2.5);  // [px] point radius
  out += "<g id=\"points\">\n";
  for (const Point2& p : pic.points) {
    if (!v.Inside(p)) {
      ++outside;
      continue;
    }
    out += "<circle class=\"pt\" cx=\"" + F(v.U(p)) + "\" cy=\"" + F(v.V(p)) + "\" r=\"" + F(pr) + "\"/>\n";
  }
  out += "</g>\n";

  std::size_t extra_outside = 0;
  out += "<g id=\"extra-points\">\n";
  for (const Point2& p : pic.extra_points) {
    if (!v.Inside(p)) {
      ++extra_outside;
      continue;
    }
    out += "<circle class=\"extra\" cx=\"" + F(v.U(p)) + "\" cy=\"" + F(v.V(p)) + "\" r=\"" + F(pr * 2.0) + "\"/>\n";
  }
  out += "</g>\n";

  // The sensor: its heading (+x, up) and a marker at the origin.
  out += "<g id=\"sensor\">\n";
  Arrow(&out, v, Point2::Zero(), Point2(std::min(step, v.half_extent * 0.3), 0.0), "heading");
  out += "<circle class=\"sensor\" cx=\"" + F(v.cx) + "\" cy=\"" + F(v.cy) + "\" r=\"5\"/>\n";
  out += "</g>\n";
  out += "</g>\n";  // clip

  // Scale bar: one grid step, bottom left inside the view.
  const double bar_px = step * v.scale;
  const double bar_y = plot_y0 + plot_side - 22.0;
  out += "<g id=\"scalebar\"><line class=\"scalebar\" x1=\"" + F(plot_x0 + 12.0) + "\" y1=\"" + F(bar_y) +
         "\" x2=\"" + F(plot_x0 + 12.0 + bar_px) + "\" y2=\"" + F(bar_y) + "\"/><text class=\"legend\" x=\"" +
         F(plot_x0 + 12.0) + "\" y=\"" + F(bar_y - 6.0) + "\">" + Human(step) + " m</text></g>\n";

  // Legend.
  const double ly = kTitleHeight + side + 18.0;
  out += "<g id=\"legend\">\n";
  out += "<text class=\"legend\" x=\"" + F(kPlotMargin) + "\" y=\"" + F(ly) +
         "\">sensor frame (REP-103): x forward drawn up, y left drawn left; grid " + Human(step) +
         " m; sensor at the centre, view " + Human(2.0 * v.half_extent, 0.01) + " m wide</text>\n";
  const double sy = ly + 22.0;
  double x = kPlotMargin;
  out += "<circle class=\"pt\" cx=\"" + F(x + 5.0) + "\" cy=\"" + F(sy - 4.0) + "\" r=\"3\"/>";
  std::string pts = std::to_string(pic.points.size() - outside) + " scan points";
  if (outside > 0) pts += " (" + std::to_string(outside) + " outside the view)";
  out += "<text class=\"legend\" x=\"" + F(x + 14.0) + "\" y=\"" + F(sy) + "\">" + pts + "</text>\n";
  x += 14.0 + 7.0 * static_cast<double>(pts.size()) + 16.0;
  out += "<g class=\"truth\"><line class=\"outline\" x1=\"" + F(x) + "\" y1=\"" + F(sy - 4.0) + "\" x2=\"" +
         F(x + 26.0) + "\" y2=\"" + F(sy - 4.0) + "\"/></g>";
  out += "<text class=\"legend\" x=\"" + F(x + 32.0) + "\" y=\"" + F(sy) + "\">truth (" +
         std::to_string(pic.truth.size()) + ")</text>\n";
  x += 32.0 + 80.0;
  out += "<g class=\"detection\"><line class=\"outline\" x1=\"" + F(x) + "\" y1=\"" + F(sy - 4.0) + "\" x2=\"" +
         F(x + 26.0) + "\" y2=\"" + F(sy - 4.0) + "\"/></g>";
  out += "<text class=\"legend\" x=\"" + F(x + 32.0) + "\" y=\"" + F(sy) + "\">detections (" +
         std::to_string(pic.detections.size()) + ")</text>\n";
  if (!pic.extra_points.empty()) {
    const double ey = sy + 20.0;
    out += "<circle class=\"extra\" cx=\"" + F(kPlotMargin + 5.0) + "\" cy=\"" + F(ey - 4.0) + "\" r=\"4\"/>";
    std::string e = std::to_string(pic.extra_points.size() - extra_outside) + " " + pic.extra_points_label;
    out += "<text class=\"legend\" x=\"" + F(kPlotMargin + 14.0) + "\" y=\"" + F(ey) + "\">" + XmlEscape(e) +
           "</text>\n";
  }
  out += "</g>\n</svg>\n";
  return out;
}

// --- Line plot ---------------------------------------------------------------------------

namespace {

struct Axis {
  double lo = 0.0, hi = 1.0, step = 0.2;
};

Axis MakeAxis(double lo, double hi) {
  Axis a;
  if (!(lo <= hi)) return a;  // no data: [0, 1]
  if (lo >= 0.0 && hi <= 1.0) {
    a.lo = 0.0;
    a.hi = 1.0;
    a.step = 0.2;
    return a;
  }
  if (hi - lo < 1e-12) {
    const double pad = std::max(0.5, std::fabs(lo) * 0.1);
    lo -= pad;
    hi += pad;
  }
  a.step = NiceStep((hi - lo) / 5.0);
  a.lo = std::floor(lo / a.step + 1e-9) * a.step;
  a.hi = std::ceil(hi / a.step - 1e-9) * a.step;
  return a;
}

const char* const kPalette[] = {"#1f77b4", "#d62728", "#2ca02c", "#ff7f0e",
                                "#9467bd", "#8c564b", "#e377c2", "#17becf"};

}  // namespace

std::string RenderLinePlotSvg(const std::string& title, const std::string& xlabel,
                              const std::string& ylabel, const std::vector<PlotSeries>& series) {
  const double W = 640.0, H = 480.0, left = 64.0, right = 20.0, top = 40.0, bottom = 52.0;
  const double pw = W - left - right, ph = H - top - bottom;
  double xlo = 1e300, xhi = -1e300, ylo = 1e300, yhi = -1e300;
  for (const auto& s : series) {
    for (const auto& [x, y] : s.second) {
      if (!std::isfinite(x) || !std::isfinite(y)) continue;
      xlo = std::min(xlo, x);
      xhi = std::max(xhi, x);
      ylo = std::min(ylo, y);
      yhi = std::max(yhi, y);
    }
  }
  const Axis ax = MakeAxis(xlo, xhi), ay = MakeAxis(ylo, yhi);
  auto px = [&](double x) { return left + (x - ax.lo) / (ax.hi - ax.lo) * pw; };
  auto py = [&](double y) { return top + ph - (y - ay.lo) / (ay.hi - ay.lo) * ph; };

  std::string out;
  out += "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  out += "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" + F(W) + "\" height=\"" + F(H) +
         "\" viewBox=\"0 0 " + F(W) + " " + F(H) + "\">\n";
  out += "<style>\n  .bg { fill: #ffffff; }\n  .grid { stroke: #e4e4e4; stroke-width: 1; }\n"
         "  .frame { fill: none; stroke: #404040; stroke-width: 1; }\n"
         "  .tick { font: 11px sans-serif; fill: #404040; }\n"
         "  .axislabel { font: 13px sans-serif; fill: #202020; }\n"
         "  .title { font: bold 15px sans-serif; fill: #202020; }\n"
         "  .legend { font: 12px sans-serif; fill: #202020; }\n"
         "  .curve { fill: none; stroke-width: 2; }\n</style>\n";
  out += "<rect class=\"bg\" x=\"0\" y=\"0\" width=\"" + F(W) + "\" height=\"" + F(H) + "\"/>\n";
  out += "<text class=\"title\" x=\"" + F(left) + "\" y=\"24\">" + XmlEscape(title) + "</text>\n";
  out += "<g id=\"ticks\">\n";
  const int nx = static_cast<int>(std::lround((ax.hi - ax.lo) / ax.step));
  const int ny = static_cast<int>(std::lround((ay.hi - ay.lo) / ay.step));
  for (int k = 0; k <= nx; ++k) {
    const double t = ax.lo + k * ax.step;
    out += "<line class=\"grid\" x1=\"" + F(px(t)) + "\" y1=\"" + F(top) + "\" x2=\"" + F(px(t)) + "\" y2=\"" +
           F(top + ph) + "\"/><text class=\"tick\" text-anchor=\"middle\" x=\"" + F(px(t)) + "\" y=\"" +
           F(top + ph + 16.0) + "\">" + Human(t, ax.step) + "</text>\n";
  }
  for (int k = 0; k <= ny; ++k) {
    const double t = ay.lo + k * ay.step;
    out += "<line class=\"grid\" x1=\"" + F(left) + "\" y1=\"" + F(py(t)) + "\" x2=\"" + F(left + pw) + "\" y2=\"" +
           F(py(t)) + "\"/><text class=\"tick\" text-anchor=\"end\" x=\"" + F(left - 6.0) + "\" y=\"" +
           F(py(t) + 4.0) + "\">" + Human(t, ay.step) + "</text>\n";
  }
  out += "</g>\n";
  out += "<rect class=\"frame\" x=\"" + F(left) + "\" y=\"" + F(top) + "\" width=\"" + F(pw) + "\" height=\"" +
         F(ph) + "\"/>\n";
  out += "<text class=\"axislabel\" text-anchor=\"middle\" x=\"" + F(left + pw / 2.0) + "\" y=\"" + F(H - 12.0) +
         "\">" + XmlEscape(xlabel) + "</text>\n";
  out += "<text class=\"axislabel\" text-anchor=\"middle\" transform=\"translate(16," + F(top + ph / 2.0) +
         ") rotate(-90)\">" + XmlEscape(ylabel) + "</text>\n";

  out += "<g id=\"series\">\n";
  for (std::size_t i = 0; i < series.size(); ++i) {
    const char* color = kPalette[i % (sizeof(kPalette) / sizeof(kPalette[0]))];
    out += "<polyline class=\"curve\" stroke=\"" + std::string(color) + "\" points=\"";
    bool first = true;
    for (const auto& [x, y] : series[i].second) {
      if (!std::isfinite(x) || !std::isfinite(y)) continue;
      if (!first) out.push_back(' ');
      out += F(px(x)) + "," + F(py(y));
      first = false;
    }
    out += "\"/>\n";
  }
  out += "</g>\n<g id=\"legend\">\n";
  for (std::size_t i = 0; i < series.size(); ++i) {
    const char* color = kPalette[i % (sizeof(kPalette) / sizeof(kPalette[0]))];
    const double y = top + 16.0 + 18.0 * static_cast<double>(i);
    const double x = left + pw - 170.0;
    out += "<line stroke=\"" + std::string(color) + "\" stroke-width=\"3\" x1=\"" + F(x) + "\" y1=\"" +
           F(y - 4.0) + "\" x2=\"" + F(x + 22.0) + "\" y2=\"" + F(y - 4.0) + "\"/><text class=\"legend\" x=\"" +
           F(x + 28.0) + "\" y=\"" + F(y) + "\">" + XmlEscape(series[i].first) + "</text>\n";
  }
  out += "</g>\n</svg>\n";
  return out;
}

void WriteSvgFile(const std::string& path, const std::string& svg) {
  std::ofstream f(path, std::ios::binary | std::ios::trunc);
  if (!f) throw std::runtime_error(path + ": cannot create");
  f.write(svg.data(), static_cast<std::streamsize>(svg.size()));
  f.close();
  if (f.fail()) throw std::runtime_error(path + ": write failed");
}

}  // namespace rackdet
