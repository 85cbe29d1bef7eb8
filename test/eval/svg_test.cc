#include "rackdet/eval/svg.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <regex>
#include <sstream>

#include <gtest/gtest.h>

namespace rackdet {
namespace {

/// A small XML well-formedness check: every tag closed in order, attribute values quoted,
/// no stray '<' or unescaped '&' in text. Returns an empty string or the first problem.
std::string CheckXml(const std::string& xml) {
  std::vector<std::string> open;
  std::size_t i = 0;
  const std::regex entity("^&(amp|lt|gt|quot|apos|#[0-9]+);");
  while (i < xml.size()) {
    if (xml[i] == '&') {
      std::smatch m;
      const std::string rest = xml.substr(i, 10);
      if (!std::regex_search(rest, m, entity)) return "bad entity at " + std::to_string(i);
      i += m.length(0);
      continue;
    }
    if (xml[i] != '<') {
      ++i;
      continue;
    }
    const std::size_t end = xml.find('>', i);
    if (end == std::string::npos) return "unterminated tag at " + std::to_string(i);
    const std::string tag = xml.substr(i + 1, end - i - 1);
    i = end + 1;
    if (tag.empty()) return "empty tag";
    if (tag[0] == '?' || tag[0] == '!') continue;
    if (tag.find('<') != std::string::npos) return "'<' inside tag " + tag;
    if (std::count(tag.begin(), tag.end(), '"') % 2 != 0) return "unbalanced quotes in <" + tag + ">";
    if (tag[0] == '/') {
      const std::string name = tag.substr(1);
      if (open.empty() || open.back() != name) {
        return "</" + name + "> closes " + (open.empty() ? std::string("nothing") : "<" + open.back() + ">");
      }
      open.pop_back();
      continue;
    }
    const std::string name = tag.substr(0, tag.find_first_of(" \t\n/"));
    if (tag.back() != '/') open.push_back(name);
  }
  if (!open.empty()) return "<" + open.back() + "> never closed";
  return "";
}

/// The text of the first `<g id="ID">` element, up to its matching close.
std::string Group(const std::string& svg, const std::string& id) {
  const std::size_t start = svg.find("<g id=\"" + id + "\"");
  if (start == std::string::npos) return "";
  int depth = 0;
  for (std::size_t i = start; i < svg.size(); ++i) {
    if (svg.compare(i, 2, "<g") == 0) ++depth;
    if (svg.compare(i, 4, "</g>") == 0 && --depth == 0) return svg.substr(start, i + 4 - start);
  }
  return "";
}

std::size_t Count(const std::string& s, const std::string& what) {
  std::size_t n = 0;
  for (std::size_t p = s.find(what); p != std::string::npos; p = s.find(what, p + 1)) ++n;
  return n;
}

struct Circle {
  double cx, cy, r;
};

std::vector<Circle> Circles(const std::string& s) {
  std::vector<Circle> out;
  const std::regex re("<circle[^>]*cx=\"([-0-9.]+)\" cy=\"([-0-9.]+)\" r=\"([-0-9.]+)\"");
  for (auto it = std::sregex_iterator(s.begin(), s.end(), re); it != std::sregex_iterator(); ++it) {
    out.push_back({std::stod((*it)[1]), std::stod((*it)[2]), std::stod((*it)[3])});
  }
  return out;
}

RackModel SquareRack() {
  RackModel m;
  m.name = "rack-a";
  m.symmetry = 2;
  for (const double x : {0.55, -0.55}) {
    for (const double y : {0.45, -0.45}) m.legs.push_back({RackLeg::Shape::kSquare, Point2(x, y), 0.05});
  }
  return m;
}

RackModel RoundRack() {
  RackModel m;
  m.name = "rack-b";
  for (const double x : {0.4, -0.4}) {
    for (const double y : {0.3, -0.3}) m.legs.push_back({RackLeg::Shape::kRound, Point2(x, y), 0.04});
  }
  m.panels.push_back({Point2(0.4, 0.3), Point2(-0.4, 0.3)});
  return m;
}

TEST(SvgTest, EmptyPictureIsWellFormed) {
  const std::string svg = RenderScanSvg(ScanPicture{});
  EXPECT_EQ(CheckXml(svg), "") << svg;
  EXPECT_EQ(svg.rfind("<?xml", 0), 0u);
  EXPECT_NE(svg.find("<svg xmlns=\"http://www.w3.org/2000/svg\""), std::string::npos);
  EXPECT_EQ(Count(Group(svg, "points"), "<circle"), 0u);
}

TEST(SvgTest, OneCirclePerPointAtTheRightPlace) {
  ScanPicture pic;
  pic.half_extent_m = 4.0;
  pic.size_px = 816;  // 408 px to the edge less an 8 px margin: 100 px per metre
  pic.points = {Point2(1.0, 0.0), Point2(0.0, 1.0), Point2(-2.0, -3.0)};
  const std::string svg = RenderScanSvg(pic);
  ASSERT_EQ(CheckXml(svg), "") << svg;
  const auto sensor = Circles(Group(svg, "sensor"));
  ASSERT_EQ(sensor.size(), 1u);
  const auto pts = Circles(Group(svg, "points"));
  ASSERT_EQ(pts.size(), 3u);
  // x forward is up the page (smaller page y), y left is to the left (smaller page x).
  EXPECT_NEAR(pts[0].cx, sensor[0].cx, 0.01);
  EXPECT_NEAR(pts[0].cy, sensor[0].cy - 100.0, 0.01);
  EXPECT_NEAR(pts[1].cx, sensor[0].cx - 100.0, 0.01);
  EXPECT_NEAR(pts[1].cy, sensor[0].cy, 0.01);
  EXPECT_NEAR(pts[2].cx, sensor[0].cx + 300.0, 0.01);
  EXPECT_NEAR(pts[2].cy, sensor[0].cy + 200.0, 0.01);
  EXPECT_NE(svg.find("x forward drawn up, y left drawn left"), std::string::npos);
}

TEST(SvgTest, PointsOutsideAGivenExtentAreLeftOutAndCounted) {
  ScanPicture pic;
  pic.half_extent_m = 2.0;
  pic.points = {Point2(1.0, 1.0), Point2(5.0, 0.0), Point2(0.0, -2.5), Point2(-1.9, 1.9)};
  const std::string svg = RenderScanSvg(pic);
  ASSERT_EQ(CheckXml(svg), "");
  EXPECT_EQ(Circles(Group(svg, "points")).size(), 2u);
  EXPECT_NE(svg.find("2 scan points (2 outside the view)"), std::string::npos);
}

TEST(SvgTest, FitKeepsEverythingInView) {
  ScanPicture pic;
  pic.points = {Point2(12.0, -3.0), Point2(-1.0, 7.5)};
  static const RackModel rack = SquareRack();
  pic.truth.push_back({&rack, Pose2(0.0, -9.0, 0.3), "rack-a"});
  const std::string svg = RenderScanSvg(pic);
  ASSERT_EQ(CheckXml(svg), "");
  EXPECT_EQ(svg.find("outside the view"), std::string::npos);
  const auto pts = Circles(Group(svg, "points"));
  ASSERT_EQ(pts.size(), 2u);
  const double side = pic.size_px, top = 36.0;  // the title band
  for (const Circle& c : pts) {
    EXPECT_GT(c.cx, 0.0);
    EXPECT_LT(c.cx, side);
    EXPECT_GT(c.cy, top);
    EXPECT_LT(c.cy, top + side);
  }
}

TEST(SvgTest, RacksAreDrawnFromTheirModelsInDistinctStyles) {
  const RackModel a = SquareRack(), b = RoundRack();
  ScanPicture pic;
  pic.half_extent_m = 5.0;
  pic.truth.push_back({&a, Pose2(2.0, 0.5, 0.2), "rack-a"});
  pic.detections.push_back({&a, Pose2(2.02, 0.49, 0.21), "rack-a 0.87"});
  pic.detections.push_back({&b, Pose2(-1.0, -2.0, 1.0), "rack-b 0.55"});
  pic.extra_points = {Point2(1.5, 0.1), Point2(1.6, 0.1)};
  pic.extra_points_label = "ICP inliers";
  const std::string svg = RenderScanSvg(pic);
  ASSERT_EQ(CheckXml(svg), "") << svg;

  const std::string truth = Group(svg, "truth"), det = Group(svg, "detections");
  EXPECT_EQ(Count(truth, "class=\"rack truth\""), 1u);
  EXPECT_EQ(Count(det, "class=\"rack detection\""), 2u);
  // rack-a: an outline and four square legs; rack-b: four round legs and one panel.
  EXPECT_EQ(Count(truth, "<polygon class=\"outline\""), 1u);
  EXPECT_EQ(Count(truth, "<polygon class=\"leg\""), 4u);
  EXPECT_EQ(Count(det, "<polygon class=\"leg\""), 4u);
  EXPECT_EQ(Count(det, "<circle class=\"leg\""), 4u);
  EXPECT_EQ(Count(det, "<line class=\"panel\""), 1u);
  EXPECT_EQ(Count(svg, "<line class=\"axis-arrow\""), 3u) << "one x-axis arrow per rack";
  EXPECT_NE(det.find(">rack-a 0.87</text>"), std::string::npos);
  EXPECT_NE(det.find(">rack-b 0.55</text>"), std::string::npos);
  EXPECT_NE(truth.find(">rack-a</text>"), std::string::npos);
  // Truth dashed green, detections solid red.
  EXPECT_NE(svg.find(".truth .outline, .truth .leg, .truth .panel, .truth .axis-arrow { stroke: #1a9641; "
                     "stroke-width: 1.6; stroke-dasharray: 6 4; }"),
            std::string::npos);
  EXPECT_NE(svg.find(".detection .outline, .detection .leg, .detection .panel, .detection .axis-arrow { "
                     "stroke: #d7191c;"),
            std::string::npos);
  EXPECT_EQ(Circles(Group(svg, "extra-points")).size(), 2u);
  EXPECT_NE(svg.find("2 ICP inliers"), std::string::npos);

  // A round leg of rack-b, at T_sensor_rack * (0.4, 0.3), 20 mm radius.
  const double scale = (800.0 / 2.0 - 8.0) / 5.0;
  const Point2 leg = pic.detections[1].T_sensor_rack * Point2(0.4, 0.3);
  const auto sensor = Circles(Group(svg, "sensor"));
  ASSERT_EQ(sensor.size(), 1u);
  bool found = false;
  for (const Circle& c : Circles(det)) {
    if (std::fabs(c.cx - (sensor[0].cx - leg.y() * scale)) < 0.02 &&
        std::fabs(c.cy - (sensor[0].cy - leg.x() * scale)) < 0.02) {
      found = true;
      EXPECT_NEAR(c.r, std::max(1.5, 0.02 * scale), 0.01);
    }
  }
  EXPECT_TRUE(found) << "no round leg drawn at (" << leg.x() << ", " << leg.y() << ")";
}

TEST(SvgTest, RackWithoutModelIsAFrameAndLabel) {
  ScanPicture pic;
  pic.truth.push_back({nullptr, Pose2(1.0, 1.0, 0.0), "unknown-rack"});
  const std::string svg = RenderScanSvg(pic);
  ASSERT_EQ(CheckXml(svg), "");
  const std::string truth = Group(svg, "truth");
  EXPECT_EQ(Count(truth, "class=\"leg\""), 0u);
  EXPECT_EQ(Count(truth, "class=\"origin\""), 1u);
  EXPECT_EQ(Count(truth, "class=\"axis-arrow\""), 1u);
  EXPECT_NE(truth.find(">unknown-rack</text>"), std::string::npos);
}

TEST(SvgTest, TextIsEscaped) {
  ScanPicture pic;
  pic.title = "log <1> & \"quotes\"";
  const RackModel a = SquareRack();
  pic.detections.push_back({&a, Pose2(1.0, 0.0, 0.0), "a<b & c"});
  const std::string svg = RenderScanSvg(pic);
  EXPECT_EQ(CheckXml(svg), "") << svg;
  EXPECT_NE(svg.find("log &lt;1&gt; &amp; &quot;quotes&quot;"), std::string::npos);
  EXPECT_NE(svg.find(">a&lt;b &amp; c</text>"), std::string::npos);
  EXPECT_EQ(XmlEscape("'&'"), "&apos;&amp;&apos;");
}

TEST(SvgTest, CheckXmlCatchesBrokenDocuments) {
  // The checker itself must be able to fail, or the tests above prove nothing.
  EXPECT_NE(CheckXml("<svg><g></svg>"), "");
  EXPECT_NE(CheckXml("<svg><text>a & b</text></svg>"), "");
  EXPECT_NE(CheckXml("<svg><circle r=\"1/></svg>"), "");
  EXPECT_NE(CheckXml("<svg>"), "");
  EXPECT_EQ(CheckXml("<?xml version=\"1.0\"?><svg><g/><text>&amp;</text></svg>"), "");
}

TEST(SvgTest, GridAndScaleBar) {
  ScanPicture pic;
  pic.half_extent_m = 5.0;
  const std::string svg = RenderScanSvg(pic);
  // 5 m half-width: a 1 m grid, 11 lines each way, and a 1 m scale bar.
  const std::string grid = Group(svg, "grid");
  EXPECT_EQ(Count(grid, "<line class=\"grid\""), 20u);
  EXPECT_EQ(Count(grid, "<line class=\"gridaxis\""), 2u);
  EXPECT_NE(Group(svg, "scalebar").find(">1 m</text>"), std::string::npos);
  EXPECT_NE(svg.find("grid 1 m"), std::string::npos);
}

TEST(SvgTest, FovWedgeFollowsTheSensor) {
  ScanPicture pic;
  pic.fov_min = -DegToRad(135.0);
  pic.fov_max = DegToRad(135.0);
  const std::string svg = RenderScanSvg(pic);
  ASSERT_EQ(CheckXml(svg), "");
  // 270 deg: the large arc.
  const std::regex re("<path class=\"fov\" d=\"M [-0-9.]+,[-0-9.]+ L [-0-9.,]+ A [-0-9.]+,[-0-9.]+ 0 1 0 ");
  EXPECT_TRUE(std::regex_search(svg, re)) << svg.substr(0, 3000);
  pic.fov_max = pic.fov_min;
  EXPECT_EQ(Count(RenderScanSvg(pic), "class=\"fov\""), 0u);
}

TEST(SvgTest, LinePlotMapsTheUnitSquareToTheFrame) {
  const std::vector<PlotSeries> series = {
      {"cascade", {{0.0, 1.0}, {0.5, 0.9}, {1.0, 0.0}}},
      {"matcher only", {{0.0, 0.0}, {std::numeric_limits<double>::quiet_NaN(), 0.5}, {1.0, 1.0}}}};
  const std::string svg = RenderLinePlotSvg("PR <curve>", "recall", "precision", series);
  ASSERT_EQ(CheckXml(svg), "") << svg;
  EXPECT_NE(svg.find("PR &lt;curve&gt;"), std::string::npos);
  EXPECT_NE(svg.find(">recall</text>"), std::string::npos);
  EXPECT_NE(svg.find(">precision</text>"), std::string::npos);
  EXPECT_NE(svg.find(">cascade</text>"), std::string::npos);
  EXPECT_NE(svg.find(">matcher only</text>"), std::string::npos);
  const std::regex frame_re("<rect class=\"frame\" x=\"([0-9.]+)\" y=\"([0-9.]+)\" width=\"([0-9.]+)\" height=\"([0-9.]+)\"");
  std::smatch f;
  ASSERT_TRUE(std::regex_search(svg, f, frame_re));
  const double x0 = std::stod(f[1]), y0 = std::stod(f[2]), w = std::stod(f[3]), h = std::stod(f[4]);
  const std::regex poly_re("<polyline class=\"curve\" stroke=\"[^\"]+\" points=\"([^\"]*)\"");
  std::vector<std::string> polys;
  for (auto it = std::sregex_iterator(svg.begin(), svg.end(), poly_re); it != std::sregex_iterator(); ++it) {
    polys.push_back((*it)[1]);
  }
  ASSERT_EQ(polys.size(), 2u);
  // The first curve starts at (0, 1): the frame's top-left; the NaN point is skipped.
  std::istringstream first(polys[0]);
  std::string p;
  first >> p;
  EXPECT_EQ(p, std::to_string(x0).substr(0, std::to_string(x0).find('.') + 3) + "," +
                   std::to_string(y0).substr(0, std::to_string(y0).find('.') + 3));
  EXPECT_EQ(Count(polys[1], ","), 2u);
  std::istringstream second(polys[1]);
  std::string a, b;
  second >> a >> b;
  const double bx = std::stod(b.substr(0, b.find(','))), by = std::stod(b.substr(b.find(',') + 1));
  EXPECT_NEAR(bx, x0 + w, 0.01) << "(1, 1) is the frame's top-right";
  EXPECT_NEAR(by, y0, 0.01);
  const double ax = std::stod(a.substr(0, a.find(','))), ay = std::stod(a.substr(a.find(',') + 1));
  EXPECT_NEAR(ax, x0, 0.01) << "(0, 0) is the frame's bottom-left";
  EXPECT_NEAR(ay, y0 + h, 0.01);
}

TEST(SvgTest, LinePlotOutsideTheUnitSquareSpansTheData) {
  const std::string svg = RenderLinePlotSvg("t", "x", "y", {{"s", {{-3.0, 10.0}, {7.0, 250.0}}}});
  ASSERT_EQ(CheckXml(svg), "");
  const std::string ticks = Group(svg, "ticks");
  EXPECT_NE(ticks.find(">-4</text>"), std::string::npos) << ticks;
  EXPECT_NE(ticks.find(">8</text>"), std::string::npos);
  EXPECT_NE(ticks.find(">250</text>"), std::string::npos);
  EXPECT_EQ(CheckXml(RenderLinePlotSvg("empty", "x", "y", {})), "");
}

TEST(SvgTest, WriteSvgFile) {
  const std::string path = (std::filesystem::path(::testing::TempDir()) / "rackdet_svg_test.svg").string();
  const std::string svg = RenderScanSvg(ScanPicture{});
  WriteSvgFile(path, svg);
  std::ifstream f(path, std::ios::binary);
  std::stringstream ss;
  ss << f.rdbuf();
  EXPECT_EQ(ss.str(), svg);
  EXPECT_THROW(WriteSvgFile("/nonexistent-dir/x.svg", svg), std::runtime_error);
}

}  // namespace
}  // namespace rackdet
