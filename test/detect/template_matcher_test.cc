#include "rackdet/detect/template_matcher.h"

#include <algorithm>
#include <cmath>
#include <iostream>
#include <random>
#include <sstream>

#include <gtest/gtest.h>

#include "detect/template_matcher_testing.h"
#include "rackdet/core/thread_pool.h"
#include "rackdet/detect/raster.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/sim/raycast.h"

namespace rackdet {
namespace {

using testing_matcher::ClutterScene;
using testing_matcher::Describe;
using testing_matcher::LoadModel;
using testing_matcher::MakeClutterScene;
using testing_matcher::RandomRackPose;
using testing_matcher::SameCandidates;
using testing_matcher::ScanScene;

/// Within one raster cell plus half a cell of quantisation, and `steps` heading steps.
bool IsNear(const Candidate& c, const Pose2& truth, const TemplateMatcher& m, double steps = 1.0) {
  const double dist = std::hypot(c.T_sensor_rack.x - truth.x, c.T_sensor_rack.y - truth.y);
  const double dyaw = std::fabs(AngleDiff(c.T_sensor_rack.yaw, truth.yaw, m.yaw_period()));
  return dist <= 1.5 * 0.0528 && dyaw <= steps * m.heading_step() + 1e-9;
}

void ExpectNear(const Candidate& c, const Pose2& truth, const TemplateMatcher& m, const std::string& what,
                double steps = 1.0) {
  EXPECT_TRUE(IsNear(c, truth, m, steps)) << what << ": expected " << Describe(truth) << ", got " << Describe(c);
}

TEST(TemplateMatcher, BankCoversTheSymmetryPeriod) {
  const RackModel rack = LoadModel("rack-a");
  const TemplateMatcher m(rack, 0, RasterConfig{}, TemplateMatcherConfig{});
  EXPECT_EQ(m.heading_count(), 90);  // pi / 2 deg for a half-turn-symmetric rack
  EXPECT_NEAR(m.yaw_period(), kPi, 1e-12);
  for (int k = 0; k < m.heading_count(); ++k) {
    EXPECT_EQ(m.heading(k).points.size(), 4u) << "heading " << k;
    EXPECT_EQ(m.heading(k).min_hits, 3);
    EXPECT_EQ(m.heading(k).free_points.size(), 5u) << "heading " << k;
  }
  // Heading 0 is the model itself: legs at (+-0.55, +-0.45) m = (+-10, +-9) cells (rounded).
  for (const CellOffset& o : m.heading(0).points) {
    EXPECT_EQ(std::abs(o.dx), 10);
    EXPECT_EQ(std::abs(o.dy), 9);
  }
  RackModel asymmetric = rack;
  asymmetric.symmetry = 1;
  EXPECT_EQ(TemplateMatcher(asymmetric, 0, RasterConfig{}, TemplateMatcherConfig{}).heading_count(), 180);
}

TEST(TemplateMatcher, RejectsUnusableConfigurations) {
  const RackModel rack = LoadModel("rack-a");
  TemplateMatcherConfig c;
  c.alignment_bonus = 1.0;  // would let a pose with one hit less outrank one with more
  EXPECT_THROW(TemplateMatcher(rack, 0, RasterConfig{}, c), std::invalid_argument);
  RackModel empty;
  EXPECT_THROW(TemplateMatcher(empty, 0, RasterConfig{}, TemplateMatcherConfig{}), std::invalid_argument);
  RasterConfig other;
  other.resolution = 0.05;
  const TemplateMatcher m(rack, 0, RasterConfig{}, TemplateMatcherConfig{});
  ThreadPool pool(1);
  EXPECT_THROW(m.Match(Rasterize({}, other), pool), std::invalid_argument);
}

TEST(TemplateMatcher, AlignmentIsBestOnTheUnroundedTemplate) {
  const RackModel rack = LoadModel("rack-a");
  const TemplateMatcher m(rack, 0, RasterConfig{}, TemplateMatcherConfig{});
  const int col = 70, row = 80, k = 10;
  const HeadingTemplate& h = m.heading(k);
  BinaryImage exact = Rasterize({}, RasterConfig{});
  BinaryImage off_by_one = exact;
  for (const CellOffset& o : h.points) {
    exact.data[static_cast<std::size_t>(row + o.dy) * exact.width + col + o.dx] = 1;
    off_by_one.data[static_cast<std::size_t>(row + o.dy + 1) * exact.width + col + o.dx] = 1;
  }
  const MatchScore a = m.Evaluate(exact, col, row, k);
  const MatchScore b = m.Evaluate(off_by_one, col, row, k);
  EXPECT_EQ(a.hits, 4);
  EXPECT_EQ(b.hits, 4);  // within the one-cell tolerance
  EXPECT_GT(a.alignment, b.alignment);
  EXPECT_GT(a.alignment, 0.5);
  EXPECT_LE(a.alignment, 1.0);
  EXPECT_LT(a.score - b.score, 1.0);  // the bonus never outweighs one hit
}

// The matcher's best candidate is the rack: 50 seeded poses per rack type.
TEST(TemplateMatcher, FindsRackAtFiftyRandomPoses) {
  ThreadPool pool(1);
  for (const char* name : {"rack-a", "rack-b"}) {
    const RackModel rack = LoadModel(name);
    const TemplateMatcher m(rack, 0, RasterConfig{}, TemplateMatcherConfig{});
    std::mt19937 rng(42);
    int tried = 0, four_seen = 0, within_one_step = 0;
    for (int trial = 0; trial < 50; ++trial) {
      const Pose2 truth = RandomRackPose(rack, rng);
      RaycastScene scene;
      scene.AddRackParts(rack, truth, 0);
      std::vector<int> legs_seen;
      const BinaryImage image = Rasterize(ScanScene(scene, rng, 0.01, &legs_seen), RasterConfig{});
      const std::string what = std::string(name) + " trial " + std::to_string(trial);
      if (legs_seen.size() < 3) {  // e.g. behind the sensor, out of its 270 deg view
        std::cout << what << ": " << legs_seen.size() << " legs in view, skipped\n";
        continue;
      }
      ++tried;
      const std::vector<Candidate> c = m.Match(image, pool);
      ASSERT_FALSE(c.empty()) << what << ": no candidate for " << Describe(truth);
      // The heading is quantised to 2 deg, and the legs' cells say little more than a cell
      // (4-6 deg of rotation at the leg radius): within one step nearly always (>= 90 %; 96 %
      // measured), within 1.25 steps always.
      ExpectNear(c[0], truth, m, what, 1.25);
      if (IsNear(c[0], truth, m)) {
        ++within_one_step;
      } else {
        std::cout << what << ": beyond one heading step: expected " << Describe(truth) << ", got "
                  << Describe(c[0]) << "\n";
      }
      const MatchScore s = m.Evaluate(image, c[0].col, c[0].row, c[0].heading_index);
      if (legs_seen.size() == 4) {
        ++four_seen;
        EXPECT_EQ(s.hits, 4) << what << ": all legs seen but not all hit, truth " << Describe(truth);
      }
    }
    EXPECT_GE(tried, 45) << name;
    EXPECT_GE(four_seen, 35) << name;
    EXPECT_GE(within_one_step, tried - tried / 10) << name << ": at least 90 % within one step";
  }
}

// A rack with its legs all visible scores full at the best pose, at any heading and
// sub-cell offset: poses swept on a fine grid around one cell, all headings of a period.
TEST(TemplateMatcher, FullyVisibleRackScoresAllLegs) {
  ThreadPool pool(1);
  const RackModel rack = LoadModel("rack-a");
  const TemplateMatcher m(rack, 0, RasterConfig{}, TemplateMatcherConfig{});
  std::mt19937 rng(42);
  for (int i = 0; i < 50; ++i) {
    // Leg surfaces sampled densely on all sides (as if seen from everywhere), so the test
    // is about quantisation, not about visibility.
    std::uniform_real_distribution<double> sub(0.0, 0.0528), yaw(0.0, kPi);
    const Pose2 truth(1.5 + sub(rng), -0.7 + sub(rng), yaw(rng));
    Points2 points;
    for (const RackLeg& leg : rack.legs) {
      for (int k = 0; k < 8; ++k) {
        const double a = 2.0 * kPi * k / 8.0;
        points.push_back(truth * (leg.center + 0.5 * leg.size * Point2(std::cos(a), std::sin(a))));
      }
    }
    const BinaryImage image = Rasterize(points, RasterConfig{});
    const std::vector<Candidate> c = m.Match(image, pool);
    ASSERT_FALSE(c.empty());
    const MatchScore s = m.Evaluate(image, c[0].col, c[0].row, c[0].heading_index);
    EXPECT_EQ(s.hits, 4) << "truth " << Describe(truth) << " best " << Describe(c[0]);
    ExpectNear(c[0], truth, m, "dense legs " + std::to_string(i));
  }
}

TEST(TemplateMatcher, ThreeVisibleLegsAreStillACandidate) {
  ThreadPool pool(1);
  const RackModel rack = LoadModel("rack-a");
  const TemplateMatcher m(rack, 0, RasterConfig{}, TemplateMatcherConfig{});
  std::mt19937 rng(42);
  for (int trial = 0; trial < 10; ++trial) {
    const Pose2 truth = RandomRackPose(rack, rng);
    RackModel three = rack;
    three.legs.erase(three.legs.begin() + trial % 4);  // e.g. occluded by a person
    RaycastScene scene;
    scene.AddRack(three, truth, 0);
    const BinaryImage image = Rasterize(ScanScene(scene, rng), RasterConfig{});
    const std::vector<Candidate> c = m.Match(image, pool);
    ASSERT_FALSE(c.empty()) << "trial " << trial << " truth " << Describe(truth);
    ExpectNear(c[0], truth, m, "three legs, trial " + std::to_string(trial), 1.25);
  }
}

TEST(TemplateMatcher, BothRacksOfAClutteredSceneAreTheBestCandidates) {
  const RackModel rack = LoadModel("rack-a");
  std::mt19937 rng(42);
  const ClutterScene s = MakeClutterScene(rack, rng);
  const TemplateMatcher m(rack, 0, RasterConfig{}, TemplateMatcherConfig{});
  ThreadPool pool(1);
  const auto c = m.Match(s.image, pool);
  ASSERT_FALSE(c.empty());
  // The best candidate is one of the racks, and both are among the candidates.
  auto near = [&](const Candidate& x, const Pose2& t) {
    return std::hypot(x.T_sensor_rack.x - t.x, x.T_sensor_rack.y - t.y) <= 1.5 * 0.0528 &&
           std::fabs(AngleDiff(x.T_sensor_rack.yaw, t.yaw, kPi)) <= m.heading_step() + 1e-9;
  };
  EXPECT_TRUE(near(c[0], s.rack_pose_a) || near(c[0], s.rack_pose_b)) << "best " << Describe(c[0]);
  bool found_a = false, found_b = false;
  for (const Candidate& x : c) {
    found_a = found_a || near(x, s.rack_pose_a);
    found_b = found_b || near(x, s.rack_pose_b);
  }
  EXPECT_TRUE(found_a);
  EXPECT_TRUE(found_b);
}

TEST(TemplateMatcher, SearchWindowRestrictsResults) {
  const RackModel rack = LoadModel("rack-a");
  std::mt19937 rng(42);
  const ClutterScene s = MakeClutterScene(rack, rng);
  const TemplateMatcher m(rack, 0, RasterConfig{}, TemplateMatcherConfig{});
  ThreadPool pool(1);
  for (const Pose2& target : {s.rack_pose_a, s.rack_pose_b}) {
    SearchHint hint;
    hint.T_sensor_rack = Pose2(target.x + 0.1, target.y - 0.1, target.yaw + 0.1 + kPi);  // yaw mod pi
    const auto c = m.Match(s.image, pool, &hint);
    ASSERT_FALSE(c.empty()) << "target " << Describe(target);
    ExpectNear(c[0], target, m, "hint");
    for (const Candidate& x : c) {
      EXPECT_LE(std::hypot(x.T_sensor_rack.x - hint.T_sensor_rack->x, x.T_sensor_rack.y - hint.T_sensor_rack->y),
                hint.radius + 1e-9) << Describe(x);
      EXPECT_LE(std::fabs(AngleDiff(x.T_sensor_rack.yaw, hint.T_sensor_rack->yaw, kPi)), hint.yaw_window + 1e-9)
          << Describe(x);
    }
  }
  // Nothing there: an empty window; another rack type: nothing at all.
  SearchHint empty_area;
  empty_area.T_sensor_rack = Pose2(-3.0, 2.0, 0.0);
  EXPECT_TRUE(m.Match(s.image, pool, &empty_area).empty());
  SearchHint other_type;
  other_type.rack = "rack-b";
  EXPECT_TRUE(m.Match(s.image, pool, &other_type).empty());
  SearchHint same_type;
  same_type.rack = "rack-a";
  EXPECT_EQ(m.Match(s.image, pool, &same_type).size(), m.Match(s.image, pool).size());
}

TEST(TemplateMatcher, EmptyImageAndOnePointGiveNothing) {
  const RackModel rack = LoadModel("rack-a");
  const TemplateMatcher m(rack, 0, RasterConfig{}, TemplateMatcherConfig{});
  ThreadPool pool(2);
  EXPECT_TRUE(m.Match(Rasterize({}, RasterConfig{}), pool).empty());
  EXPECT_TRUE(m.Match(BinaryImage{}, pool).empty());
  Points2 one{Point2(1.0, 0.5)};
  EXPECT_TRUE(m.Match(Rasterize(one, RasterConfig{}), pool).empty());
  // Even eq. (5) with a one-point threshold finds a single point only as single hits.
  TemplateMatcherConfig c = TemplateMatcherConfig::Eq5Only();
  c.min_hit_fraction = 0.25;
  c.max_candidates = 100000;
  const TemplateMatcher loose(rack, 0, RasterConfig{}, c);
  const auto got = loose.Match(Rasterize(one, RasterConfig{}), pool);
  ASSERT_FALSE(got.empty());
  EXPECT_DOUBLE_EQ(got[0].score, 1.0);  // N (alpha - beta) + beta * 1
}

TEST(TemplateMatcher, RackAtTheImageBorder) {
  const RackModel rack = LoadModel("rack-a");
  const TemplateMatcher m(rack, 0, RasterConfig{}, TemplateMatcherConfig{});
  ThreadPool pool(1);
  auto legs_of = [&](const Pose2& T) {
    Points2 points;
    for (const RackLeg& leg : rack.legs) points.push_back(T * leg.center);
    return points;
  };
  auto outside = [](const Points2& p) {
    int n = 0;
    for (const Point2& q : p) n += (std::fabs(q.x()) >= 4.0 || std::fabs(q.y()) >= 4.0) ? 1 : 0;
    return n;
  };
  // One leg out of the image: still found from the other three.
  const Pose2 one_out(3.55, 1.0, 0.3);
  ASSERT_EQ(outside(legs_of(one_out)), 1);
  auto c = m.Match(Rasterize(legs_of(one_out), RasterConfig{}), pool);
  ASSERT_FALSE(c.empty());
  ExpectNear(c[0], one_out, m, "one leg out");
  // Half the rack out (two legs): not a candidate with 3 of 4 legs required, found with 2.
  const Pose2 half_out(3.8, -1.0, 0.0);
  ASSERT_EQ(outside(legs_of(half_out)), 2);
  const BinaryImage half = Rasterize(legs_of(half_out), RasterConfig{});
  EXPECT_TRUE(m.Match(half, pool).empty());
  TemplateMatcherConfig two;
  two.min_hit_fraction = 0.5;
  two.free_penalty = 0.0;
  const TemplateMatcher m2(rack, 0, RasterConfig{}, two);
  c = m2.Match(half, pool);
  ASSERT_FALSE(c.empty());
  const auto slow = m2.MatchExhaustive(half);
  std::string why;
  EXPECT_TRUE(SameCandidates(c, slow, &why)) << why;
  bool found = false;  // two legs fit several poses; the true one is among them
  for (const Candidate& x : c) {
    found = found || (std::hypot(x.T_sensor_rack.x - half_out.x, x.T_sensor_rack.y - half_out.y) <= 1.5 * 0.0528 &&
                      std::fabs(AngleDiff(x.T_sensor_rack.yaw, half_out.yaw, kPi)) <= m.heading_step() + 1e-9);
  }
  EXPECT_TRUE(found);
}

// A wall corner puts 3 "legs" on occupied cells but also runs through the free side
// midpoints: eq. (5) alone takes it for a rack, the free-zone penalty does not.
TEST(TemplateMatcher, FreeZonePenaltyRejectsAWallCorner) {
  const RackModel rack = LoadModel("rack-a");
  std::mt19937 rng(42);
  RaycastScene scene;
  scene.AddSegment(Point2(1.0, -2.5), Point2(3.0, -2.5));
  scene.AddSegment(Point2(3.0, -2.5), Point2(3.0, 2.5));
  scene.AddSegment(Point2(3.0, 2.5), Point2(1.0, 2.5));
  const BinaryImage image = Rasterize(ScanScene(scene, rng), RasterConfig{});
  ThreadPool pool(1);
  TemplateMatcherConfig no_penalty;
  no_penalty.free_penalty = 0.0;
  EXPECT_FALSE(TemplateMatcher(rack, 0, RasterConfig{}, no_penalty).Match(image, pool).empty());
  EXPECT_FALSE(TemplateMatcher(rack, 0, RasterConfig{}, TemplateMatcherConfig::Eq5Only()).Match(image, pool).empty());
  const auto c = TemplateMatcher(rack, 0, RasterConfig{}, TemplateMatcherConfig{}).Match(image, pool);
  EXPECT_TRUE(c.empty()) << c.size() << " candidates, best " << (c.empty() ? "" : Describe(c[0]));
}

// A rack parked with its back against a wall pays for one occupied side and is kept.
TEST(TemplateMatcher, RackAgainstAWallIsKept) {
  const RackModel rack = LoadModel("rack-a");
  std::mt19937 rng(42);
  const Pose2 truth(2.0, 0.3, 0.0);
  RaycastScene scene;
  scene.AddRack(rack, truth, 0);
  scene.AddSegment(Point2(2.0 + 0.55 + 0.03, -3.0), Point2(2.0 + 0.55 + 0.03, 3.0));  // 3 cm behind
  const BinaryImage image = Rasterize(ScanScene(scene, rng), RasterConfig{});
  ThreadPool pool(1);
  const TemplateMatcher m(rack, 0, RasterConfig{}, TemplateMatcherConfig{});
  const auto c = m.Match(image, pool);
  ASSERT_FALSE(c.empty());
  ExpectNear(c[0], truth, m, "against a wall");
}

TEST(TemplateMatcher, Eq5OnlyScoresAreTheCountOfHits) {
  const RackModel rack = LoadModel("rack-a");
  TemplateMatcherConfig config = TemplateMatcherConfig::Eq5Only();
  config.alpha = 2.0;
  config.beta = 1.5;
  const TemplateMatcher m(rack, 0, RasterConfig{}, config);
  const BinaryImage image = Rasterize({}, RasterConfig{});
  BinaryImage with_legs = image;
  const int col = 70, row = 80, k = 10;
  for (int i = 0; i < 3; ++i) {
    const CellOffset& o = m.heading(k).points[static_cast<std::size_t>(i)];
    with_legs.data[static_cast<std::size_t>(row + o.dy) * with_legs.width + col + o.dx] = 1;
  }
  const MatchScore s = m.Evaluate(with_legs, col, row, k);
  EXPECT_EQ(s.hits, 3);
  EXPECT_DOUBLE_EQ(s.score, 4 * (2.0 - 1.5) + 1.5 * 3);  // N (alpha - beta) + beta hits
  EXPECT_TRUE(s.candidate);
  // One cell off is a miss without tolerance.
  EXPECT_EQ(m.Evaluate(with_legs, col + 1, row, k).hits, 0);
}

}  // namespace
}  // namespace rackdet
