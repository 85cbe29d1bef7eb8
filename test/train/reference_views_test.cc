// Reference views (ray-cast from the rack model), their file format, and the oracle fit.
#include "rackdet/train/reference_views.h"

#include <cmath>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <string>

#include <gtest/gtest.h>

#include "rackdet/eval/oracle_fit.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/formats/reference_io.h"
#include "rackdet/formats/scan_log.h"
#include "support/test_racks.h"

namespace rackdet {
namespace {

using testing::RoundRack;
using testing::SquareRack;

const ReferenceView& ViewNamed(const std::vector<ReferenceView>& views, const std::string& name) {
  for (const ReferenceView& v : views) {
    if (v.name == name) return v;
  }
  throw std::runtime_error("no view " + name);
}

// --- Reference views -------------------------------------------------------------------------

TEST(ReferenceViews, DefaultViewsAreTheNineRegions) {
  const std::vector<ReferenceView> views = BuildReferenceViews(SquareRack(), {});
  std::vector<std::string> names;
  for (const ReferenceView& v : views) names.push_back(v.name);
  EXPECT_EQ(names, (std::vector<std::string>{"front", "front-left", "front-right", "left", "right",
                                             "under", "back", "back-left", "back-right"}));
  const ReferenceView& front = ViewNamed(views, "front");
  EXPECT_NEAR(front.T_rack_viewpoint.x, -0.575 - 1.5, 1e-12);
  EXPECT_NEAR(front.T_rack_viewpoint.y, 0.0, 1e-12);
  EXPECT_NEAR(front.T_rack_viewpoint.yaw, 0.0, 1e-12);
}

TEST(ReferenceViews, PointsLieOnVisibleFacesWithOutwardNormals) {
  for (const RackModel& rack : {SquareRack(), RoundRack()}) {
    for (const ReferenceView& v : BuildReferenceViews(rack, {})) {
      ASSERT_FALSE(v.points_rack.empty()) << v.name;
      ASSERT_EQ(v.points_rack.size(), v.normals_rack.size()) << v.name;
      const Point2 eye(v.T_rack_viewpoint.x, v.T_rack_viewpoint.y);
      for (std::size_t i = 0; i < v.points_rack.size(); ++i) {
        const Point2& p = v.points_rack[i];
        const Point2& n = v.normals_rack[i];
        EXPECT_LT(DistanceToLegs(rack, p), 1e-9) << rack.name << " " << v.name;
        EXPECT_NEAR(n.norm(), 1.0, 1e-12);
        EXPECT_GT(n.dot(eye - p), 0.0) << "a face seen from behind in " << v.name;
        // The outward normal is the distance field's gradient at the point.
        double best = 1e9;
        Point2 gradient = Point2::Zero();
        for (const RackLeg& leg : rack.legs) {
          Point2 g;
          const double d = std::abs(SignedDistanceToLeg(leg, p, &g));
          if (d < best) best = d, gradient = g;
        }
        EXPECT_NEAR(n.dot(gradient), 1.0, 1e-9) << rack.name << " " << v.name;
      }
    }
  }
}

TEST(ReferenceViews, SquareLegsShowTheFacesOfTheirRegion) {
  const std::vector<ReferenceView> views = BuildReferenceViews(SquareRack(), {});
  const auto count = [](const ReferenceView& v, const Point2& normal) {
    int n = 0;
    for (const Point2& m : v.normals_rack) n += (m - normal).norm() < 1e-9;
    return n;
  };
  // 5 cm faces at 1 mm: 50 samples each.
  const ReferenceView& front = ViewNamed(views, "front");
  EXPECT_EQ(count(front, {-1, 0}), 4 * 50);  // every leg's front face
  EXPECT_EQ(count(front, {1, 0}), 0);        // no back face
  EXPECT_EQ(count(front, {0, 1}), 2 * 50);   // inner faces of the right legs
  EXPECT_EQ(count(front, {0, -1}), 2 * 50);  // inner faces of the left legs
  const ReferenceView& under = ViewNamed(views, "under");
  EXPECT_EQ(under.points_rack.size(), 4u * 2u * 50u);  // two inner faces per leg
  for (const Point2& p : under.points_rack) {
    const Point2& n = under.normals_rack[&p - under.points_rack.data()];
    EXPECT_LT(n.dot(p), 0.0) << "under: only faces that look at the centre";
  }
  const ReferenceView& front_left = ViewNamed(views, "front-left");
  EXPECT_EQ(count(front_left, {0, 1}), 4 * 50);  // every leg's left face
  EXPECT_EQ(count(front_left, {0, -1}), 0);
}

TEST(ReferenceViews, SpacingIsTheConfiguredStep) {
  ReferenceViewConfig config;
  config.point_spacing = 0.002;
  const ReferenceView v = ViewNamed(BuildReferenceViews(SquareRack(), config), "front");
  // Every point has a neighbour exactly one step away along its face.
  for (const Point2& p : v.points_rack) {
    double nearest = 1e9;
    for (const Point2& q : v.points_rack) {
      if (&p != &q) nearest = std::min(nearest, (p - q).norm());
    }
    EXPECT_LE(nearest, 0.002 + 1e-9);
  }
  EXPECT_EQ(v.points_rack.size(), 8u * 25u);
}

TEST(ReferenceViews, RoundLegsShowTheHalfFacingTheViewpoint) {
  const ReferenceView front = ViewNamed(BuildReferenceViews(RoundRack(), {}), "front");
  // A 4 cm leg at 1 mm: 126 samples around, a little under half visible from ~1.5-2.3 m.
  EXPECT_GT(front.points_rack.size(), 4u * 55u);
  EXPECT_LE(front.points_rack.size(), 4u * 63u);
}

TEST(ReferenceViews, InterLegOcclusionHidesWhatTheLegsAheadCover) {
  ReferenceViewConfig with;
  with.inter_leg_occlusion = true;
  with.viewpoints = {{"along", Pose2(-3.0, 0.45, 0.0)}};  // in line with the left legs
  const ReferenceView hidden = BuildReferenceViews(SquareRack(), with).front();
  ReferenceViewConfig without = with;
  without.inter_leg_occlusion = false;
  const ReferenceView all = BuildReferenceViews(SquareRack(), without).front();
  EXPECT_LT(hidden.points_rack.size(), all.points_rack.size());
  // The back-left leg's front face is behind the front-left leg.
  for (const Point2& p : hidden.points_rack) {
    EXPECT_FALSE(std::abs(p.x() - 0.525) < 1e-9 && std::abs(p.y() - 0.45) < 0.02)
        << "(" << p.x() << ", " << p.y() << ") should be hidden";
  }
}

TEST(ReferenceViews, OutlineHasEveryFace) {
  const ReferenceView outline = BuildOutlineReference(SquareRack());
  EXPECT_EQ(outline.name, kOutlineReferenceName);
  EXPECT_EQ(outline.points_rack.size(), 4u * 4u * 50u);
  const ReferenceView round = BuildOutlineReference(RoundRack());
  EXPECT_EQ(round.points_rack.size(), 4u * 126u);
  std::vector<ReferenceView> refs = BuildReferenceViews(SquareRack(), {});
  refs.push_back(outline);
  EXPECT_EQ(ViewpointReferences(refs).size(), 9u);
  ASSERT_EQ(OutlineReferences(refs).size(), 1u);
  EXPECT_EQ(OutlineReferences(refs).front().points_rack.size(), outline.points_rack.size());
}

TEST(ReferenceViews, RejectsANonPositiveSpacing) {
  ReferenceViewConfig config;
  config.point_spacing = 0.0;
  EXPECT_THROW(BuildReferenceViews(SquareRack(), config), std::invalid_argument);
}

// --- File format -------------------------------------------------------------------------------

TEST(ReferenceFile, RoundTrip) {
  ReferenceSet set{"rack-a", BuildReferenceViews(SquareRack(), {})};
  set.views.push_back(BuildOutlineReference(SquareRack()));
  set.views.back().normals_rack.clear();  // normals are optional
  std::stringstream text;
  WriteReferences(text, set, "made by a test\nsecond line");
  const ReferenceSet back = ParseReferences(text, "memory");
  EXPECT_EQ(back.rack, "rack-a");
  ASSERT_EQ(back.views.size(), set.views.size());
  for (std::size_t v = 0; v < set.views.size(); ++v) {
    const ReferenceView &a = set.views[v], &b = back.views[v];
    EXPECT_EQ(a.name, b.name);
    EXPECT_NEAR(a.T_rack_viewpoint.x, b.T_rack_viewpoint.x, 1e-6);
    EXPECT_NEAR(a.T_rack_viewpoint.y, b.T_rack_viewpoint.y, 1e-6);
    EXPECT_NEAR(a.T_rack_viewpoint.yaw, b.T_rack_viewpoint.yaw, 1e-6);
    ASSERT_EQ(a.points_rack.size(), b.points_rack.size());
    ASSERT_EQ(a.normals_rack.size(), b.normals_rack.size());
    for (std::size_t i = 0; i < a.points_rack.size(); ++i) {
      EXPECT_NEAR((a.points_rack[i] - b.points_rack[i]).norm(), 0.0, 1e-6);
    }
    for (std::size_t i = 0; i < a.normals_rack.size(); ++i) {
      EXPECT_NEAR((a.normals_rack[i] - b.normals_rack[i]).norm(), 0.0, 1e-6);
    }
  }
}

// Parses `text` and returns the FormatError's message (fails the test if none is thrown).
std::string ErrorOf(const std::string& text, std::uint64_t* line = nullptr) {
  std::istringstream in(text);
  try {
    ParseReferences(in, "bad.refs");
  } catch (const FormatError& e) {
    if (line) *line = e.line();
    return e.what();
  }
  ADD_FAILURE() << "no FormatError for:\n" << text;
  return "";
}

TEST(ReferenceFile, CorruptFilesGiveFileLineAndReason) {
  const std::string head = "# refs\nrackdet-refs 1\nrack rack-a\n";
  std::uint64_t line = 0;
  EXPECT_NE(ErrorOf("", &line).find("empty file"), std::string::npos);
  EXPECT_NE(ErrorOf("rackdet-rack 1\n", &line).find("bad.refs:1: expected the header"),
            std::string::npos);
  EXPECT_NE(ErrorOf("rackdet-refs 2\n").find("unsupported rackdet-refs version '2'"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head).find("no 'view'"), std::string::npos);
  // Truncated: the view promises three points, the file ends after two.
  const std::string truncated = head + "view front -2 0 0 3\np 0.1 0.2 -1 0\np 0.1 0.3 -1 0\n";
  EXPECT_NE(ErrorOf(truncated, &line).find("declares 3 points but has 2"), std::string::npos);
  EXPECT_EQ(line, 6u);
  // A new view before the last one's points are all there.
  EXPECT_NE(ErrorOf(head + "view a 0 0 0 2\np 0 0\nview b 0 0 0 1\np 0 0\n", &line)
                .find("view 'a' (line 4) declares 2 points but has 1"),
            std::string::npos);
  EXPECT_EQ(line, 6u);
  EXPECT_NE(ErrorOf(head + "view a 0 0 0 1\np 0.1 x\n", &line).find("expected y [m] (a finite number), got 'x'"),
            std::string::npos);
  EXPECT_EQ(line, 5u);
  EXPECT_NE(ErrorOf(head + "view a 0 0 0 1\np 0 0 0.5 0\n").find("unit length"), std::string::npos);
  EXPECT_NE(ErrorOf(head + "view a 0 0 0 2\np 0 0 1 0\np 0 1\n").find("for all points"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head + "p 0 0\n").find("a point before any 'view'"), std::string::npos);
  EXPECT_NE(ErrorOf(head + "view a 0 0 0 1\np 0 0\np 1 1\n").find("more points than view 'a'"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head + "view a 0 0 0 1\np 0 0\nview a 0 0 0 1\np 0 0\n").find("a second view named 'a'"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head + "view a 0 0 0 0\n").find("an integer >= 1"), std::string::npos);
  EXPECT_NE(ErrorOf("rackdet-refs 1\nview a 0 0 0 1\np 0 0\n").find("before the 'rack' line"),
            std::string::npos);
  EXPECT_NE(ErrorOf(head + "view a 0 0 0 1 extra\n").find("unexpected 'extra'"), std::string::npos);
  EXPECT_NE(ErrorOf(head + "\x01\x02garbage\n", &line).find("unknown record"), std::string::npos);
  EXPECT_EQ(line, 4u);
}

// Found by fuzzing (scripts/fuzz.sh, reference_io): a line of white space other than blanks
// and tabs ("\r " with its '\r' not last) has no tokens, and the reader took its keyword.
TEST(ReferenceFile, LinesOfOnlyWhiteSpaceAreBlank) {
  std::uint64_t line = 0;
  EXPECT_NE(ErrorOf("\r \n", &line).find("empty file"), std::string::npos);  // the fuzzer's input
  const std::string text = "\r \nrackdet-refs 1\n\f\nrack rack-a\n\v# a comment\n\r\t\r\n"
                           "view a 0 0 0 2\n \r\np 0.5 0.25\np -0.5 0.25\n\r \n";
  std::istringstream in(text);
  const ReferenceSet set = ParseReferences(in, "blank-lines.refs");
  EXPECT_EQ(set.rack, "rack-a");
  ASSERT_EQ(set.views.size(), 1u);
  EXPECT_EQ(set.views[0].points_rack.size(), 2u);
}

TEST(ReferenceFile, MissingFileIsARuntimeError) {
  EXPECT_THROW(LoadReferences("/nonexistent/rack.refs"), std::runtime_error);
}

TEST(ReferenceFile, CheckedInReferencesMatchTheirModels) {
  // models/*.refs are generated by `rackdet reference`; they must stay what the model gives.
  for (const std::string name : {"rack-a", "rack-b"}) {
    const std::string dir = std::string(RACKDET_SOURCE_DIR) + "/models/";
    const RackModel rack = LoadRackModel(dir + name + ".rack");
    const ReferenceSet set = LoadReferences(dir + name + ".refs");
    EXPECT_EQ(set.rack, name);
    std::vector<ReferenceView> expected = BuildReferenceViews(rack, {});
    expected.push_back(BuildOutlineReference(rack));
    ASSERT_EQ(set.views.size(), expected.size()) << name;
    for (std::size_t v = 0; v < expected.size(); ++v) {
      EXPECT_EQ(set.views[v].name, expected[v].name);
      ASSERT_EQ(set.views[v].points_rack.size(), expected[v].points_rack.size()) << expected[v].name;
      for (std::size_t i = 0; i < expected[v].points_rack.size(); ++i) {
        ASSERT_NEAR((set.views[v].points_rack[i] - expected[v].points_rack[i]).norm(), 0.0, 1e-6);
      }
    }
  }
}

// --- Oracle fit ----------------------------------------------------------------------------------

TEST(OracleFit, SignedDistanceToLegs) {
  const RackLeg square{RackLeg::Shape::kSquare, {1.0, 0.0}, 0.1};
  Point2 g;
  EXPECT_NEAR(SignedDistanceToLeg(square, {1.2, 0.0}, &g), 0.15, 1e-12);
  EXPECT_NEAR((g - Point2(1, 0)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(SignedDistanceToLeg(square, {1.08, 0.09}, &g), std::hypot(0.03, 0.04), 1e-12);
  EXPECT_NEAR((g - Point2(0.6, 0.8)).norm(), 0.0, 1e-12);
  EXPECT_NEAR(SignedDistanceToLeg(square, {1.0, -0.04}, &g), -0.01, 1e-12);
  EXPECT_NEAR((g - Point2(0, -1)).norm(), 0.0, 1e-12);
  const RackLeg round{RackLeg::Shape::kRound, {0.0, 0.0}, 0.04};
  EXPECT_NEAR(SignedDistanceToLeg(round, {0.0, 0.05}, &g), 0.03, 1e-12);
  EXPECT_NEAR(SignedDistanceToLeg(round, {0.01, 0.0}, &g), -0.01, 1e-12);
}

// Points on the visible faces, at a pose, with optional noise along the line of sight.
Points2 FacePoints(const RackModel& rack, const Pose2& T_sensor_rack, double sigma,
                   std::mt19937& rng) {
  ReferenceViewConfig config;
  config.point_spacing = 0.01;
  const Pose2 T_rack_sensor = T_sensor_rack.Inverse();
  config.viewpoints = {{"sensor", T_rack_sensor}};
  const ReferenceView view = BuildReferenceViews(rack, config).front();
  std::normal_distribution<double> noise(0.0, sigma);
  Points2 points;
  for (const Point2& p : view.points_rack) {
    const Point2 s = T_sensor_rack * p;
    points.push_back(sigma > 0.0 ? Point2(s + noise(rng) * s.normalized()) : s);
  }
  return points;
}

TEST(OracleFit, RecoversTheTruthOnNoiseFreePoints) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  for (const RackModel& rack : {SquareRack(), RoundRack()}) {
    for (int k = 0; k < 50; ++k) {
      const Pose2 truth(2.0 + u(rng), 0.4 * u(rng), DegToRad(20.0) * u(rng));
      const Points2 points = FacePoints(rack, truth, 0.0, rng);
      const Pose2 fit = OracleFit(rack, points, truth);
      EXPECT_NEAR(fit.x, truth.x, 1e-9) << rack.name;
      EXPECT_NEAR(fit.y, truth.y, 1e-9) << rack.name;
      EXPECT_NEAR(AngleDiff(fit.yaw, truth.yaw), 0.0, 1e-9) << rack.name;
    }
  }
}

TEST(OracleFit, ErrorIsZeroMeanOnNoisyPoints) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  const RackModel rack = SquareRack();
  const int n = 200;
  double sx = 0, sy = 0, sx2 = 0, sy2 = 0;
  for (int k = 0; k < n; ++k) {
    const Pose2 truth(2.0 + u(rng), 0.4 * u(rng), DegToRad(20.0) * u(rng));
    const Points2 points = FacePoints(rack, truth, 0.01, rng);
    const Pose2 fit = OracleFit(rack, points, truth);
    sx += fit.x - truth.x, sy += fit.y - truth.y;
    sx2 += std::pow(fit.x - truth.x, 2), sy2 += std::pow(fit.y - truth.y, 2);
  }
  const double mx = sx / n, my = sy / n;
  const double rx = std::sqrt(sx2 / n), ry = std::sqrt(sy2 / n);
  std::printf("oracle error mean (%.2f, %.2f) mm, RMS (%.2f, %.2f) mm\n", 1e3 * mx, 1e3 * my,
              1e3 * rx, 1e3 * ry);
  EXPECT_LT(std::abs(mx), 3.0 * rx / std::sqrt(n));
  EXPECT_LT(std::abs(my), 3.0 * ry / std::sqrt(n));
  EXPECT_LT(rx, 0.006);
  EXPECT_LT(ry, 0.006);
}

TEST(OracleFit, SelectsOnlyPointsNearTheLegs) {
  const RackModel rack = SquareRack();
  const Pose2 truth(2.0, 0.1, 0.1);
  Points2 points = {truth * Point2(-0.575, 0.45), truth * Point2(-0.59, -0.45),
                    truth * Point2(0.7, 0.0), truth * Point2(-0.62, 0.45)};
  const Points2 on = SelectPointsOnLegs(rack, points, truth);
  ASSERT_EQ(on.size(), 2u);
  EXPECT_NEAR((on[0] - points[0]).norm(), 0.0, 1e-12);
  EXPECT_NEAR((on[1] - points[1]).norm(), 0.0, 1e-12);
  // Fewer than three points: the truth comes back.
  const Pose2 fit = OracleFit(rack, on, truth);
  EXPECT_EQ(fit.x, truth.x);
  EXPECT_EQ(fit.yaw, truth.yaw);
}

}  // namespace
}  // namespace rackdet
