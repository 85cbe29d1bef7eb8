// NearestGrid2 against brute force (and the k-d tree) on fixed seeds: the ICP's reference
// views of both shipped racks, the same views rounded as a .refs file stores them, a rack
// with slanted panels, random clouds, and the edge cases.
#include "rackdet/core/nearest_grid.h"

#include <cmath>
#include <random>
#include <string>
#include <vector>

#include <gtest/gtest.h>

#include "rackdet/core/kdtree.h"
#include "rackdet/detect/reference_view.h"
#include "rackdet/train/reference_views.h"
#include "support/test_racks.h"

namespace rackdet {
namespace {

KdTree2::Neighbor BruteForce(const Points2& points, const Point2& q) {
  KdTree2::Neighbor best;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const double dx = q.x() - points[i].x(), dy = q.y() - points[i].y();
    const double d2 = dx * dx + dy * dy;
    if (d2 < best.squared_distance) best = {static_cast<int>(i), d2};
  }
  return best;
}

// Queries around a point set: uniform over its box grown by 0.3 m, and near the points
// themselves (a sample moved by up to 6 cm, the ICP's usual case), which also lands inside
// legs and next to their centres.
Points2 Queries(const Points2& points, std::mt19937& rng, int n) {
  double x0 = points[0].x(), x1 = x0, y0 = points[0].y(), y1 = y0;
  for (const Point2& p : points) {
    x0 = std::min(x0, p.x()), x1 = std::max(x1, p.x());
    y0 = std::min(y0, p.y()), y1 = std::max(y1, p.y());
  }
  std::uniform_real_distribution<double> ux(x0 - 0.3, x1 + 0.3), uy(y0 - 0.3, y1 + 0.3);
  std::uniform_real_distribution<double> near(-0.06, 0.06);
  std::uniform_int_distribution<std::size_t> pick(0, points.size() - 1);
  Points2 out;
  for (int i = 0; i < n; ++i) {
    if (i % 2) {
      out.emplace_back(ux(rng), uy(rng));
    } else {
      out.push_back(points[pick(rng)] + Point2(near(rng), near(rng)));
    }
  }
  return out;
}

// Every query and bound: the brute-force nearest point when it is within the bound, with
// the same squared distance (and index, unless another point is exactly as near); nothing
// otherwise.
void ExpectExact(const Points2& points, const std::string& what, int queries = 4000) {
  const double kMax = 0.15;
  const NearestGrid2 grid(points, kMax);
  std::mt19937 rng(42);
  int within = 0;
  for (const Point2& q : Queries(points, rng, queries)) {
    const KdTree2::Neighbor expected = BruteForce(points, q);
    for (const double r : {0.005, 0.03, 0.05, kMax}) {
      const KdTree2::Neighbor actual = grid.Nearest(q, r);
      if (expected.squared_distance <= r * r) {
        ++within;
        ASSERT_TRUE(actual.found()) << what << " query (" << q.x() << ", " << q.y() << ") r " << r;
        ASSERT_EQ(actual.squared_distance, expected.squared_distance)
            << what << " query (" << q.x() << ", " << q.y() << ") r " << r << " index "
            << actual.index << " expected " << expected.index;
        if (actual.index != expected.index) {
          const Point2& p = points[static_cast<std::size_t>(actual.index)];
          ASSERT_EQ((q - p).squaredNorm(), expected.squared_distance) << what;
        }
      } else if (actual.found()) {
        ASSERT_LE(actual.squared_distance, r * r * (1.0 + 1e-9)) << what;
      }
    }
  }
  EXPECT_GT(within, queries) << what << ": too few queries had a point within the bound";
}

// The views as a .refs file stores them: coordinates rounded to 1e-6 m.
Points2 Rounded(const Points2& points) {
  Points2 out;
  for (const Point2& p : points) {
    out.emplace_back(std::round(p.x() * 1e6) / 1e6, std::round(p.y() * 1e6) / 1e6);
  }
  return out;
}

std::vector<ReferenceView> AllViews(const RackModel& rack) {
  std::vector<ReferenceView> views = BuildReferenceViews(rack, {});
  views.push_back(BuildOutlineReference(rack));
  return views;
}

TEST(NearestGrid2, SquareLegViewsMatchBruteForce) {
  for (const ReferenceView& view : AllViews(testing::SquareRack())) {
    ExpectExact(view.points_rack, "rack-a " + view.name);
    ExpectExact(Rounded(view.points_rack), "rack-a rounded " + view.name);
  }
}

TEST(NearestGrid2, RoundLegViewsMatchBruteForce) {
  for (const ReferenceView& view : AllViews(testing::RoundRack())) {
    ExpectExact(view.points_rack, "rack-b " + view.name);
    ExpectExact(Rounded(view.points_rack), "rack-b rounded " + view.name);
  }
}

TEST(NearestGrid2, SlantedPanelsAndMixedLegsMatchBruteForce) {
  RackModel rack = testing::SquareRack();
  rack.legs[1].shape = RackLeg::Shape::kRound;
  rack.legs[1].size = 0.06;
  rack.panels.push_back({Point2(-0.55, 0.45), Point2(0.55, -0.45)});  // a diagonal brace
  rack.panels.push_back({Point2(0.3, 0.2), Point2(0.31, 0.4)});       // nearly along y
  const ReferenceView outline = BuildOutlineReference(rack);
  ExpectExact(outline.points_rack, "mixed outline");
  ExpectExact(Rounded(outline.points_rack), "mixed outline rounded");
  // Coarser sampling: fewer, longer steps per run.
  ExpectExact(BuildOutlineReference(rack, 0.01).points_rack, "mixed outline 1 cm");
}

TEST(NearestGrid2, ViewsAreCutIntoRuns) {
  // A square leg's faces are line runs, a round leg's arcs are arc runs: no reference point
  // is left to the slow single-point path.
  const std::vector<ReferenceView> a = BuildReferenceViews(testing::SquareRack(), {});
  const NearestGrid2 front(a.front().points_rack, 0.15);
  EXPECT_EQ(front.single_points(), 0);
  EXPECT_EQ(front.arc_runs(), 0);
  EXPECT_EQ(front.line_runs(), 8);  // four legs, two faces each
  const std::vector<ReferenceView> b = BuildReferenceViews(testing::RoundRack(), {});
  for (const ReferenceView& view : b) {
    const NearestGrid2 grid(Rounded(view.points_rack), 0.15);
    EXPECT_EQ(grid.single_points(), 0) << view.name;
    EXPECT_GE(grid.arc_runs(), 4) << view.name;
  }
}

TEST(NearestGrid2, QueriesNearAnArcsCentreMatchBruteForce) {
  // A round leg's visible half (160 degrees, a sample a millimetre) is one arc run. Its
  // window is proven down to a distance from the centre that grows with the samples'
  // deviation from the ideal circle; nearer, every sample is compared. Queries from 10 nm to
  // 3 cm from the centre, at every angle, on exact and on perturbed samples.
  std::mt19937 rng(7);
  // (1-3 um is what a .refs file's rounding leaves: arc runs with a wide near-centre zone;
  // 0.2 mm breaks them into single points.)
  for (const double noise : {0.0, 1e-6, 3e-6, 2e-4}) {
    std::uniform_real_distribution<double> jitter(-noise, noise);
    const double radius = 0.02, extent = DegToRad(160.0);
    const int n = static_cast<int>(extent * radius / 0.001) + 1;
    const Point2 centre(0.3, -0.2);
    Points2 points;
    for (int j = 0; j < n; ++j) {
      const double a = -0.5 * extent + extent * j / (n - 1);
      points.push_back(centre + radius * Point2(std::cos(a), std::sin(a)) +
                       Point2(jitter(rng), jitter(rng)));
    }
    const NearestGrid2 grid(points, 0.15);
    if (noise == 0.0) {
      EXPECT_EQ(grid.arc_runs(), 1);
      EXPECT_EQ(grid.single_points(), 0);
    } else if (noise < 1e-5) {
      EXPECT_GE(grid.arc_runs(), 1) << "noise " << noise;
    }
    std::uniform_real_distribution<double> angle(-kPi, kPi);
    for (int k = 0; k <= 120; ++k) {
      const double d = 1e-8 * std::pow(3e6, k / 120.0);  // 1e-8 .. 0.03 m
      for (int i = 0; i < 24; ++i) {
        const double a = angle(rng);
        const Point2 q = centre + d * Point2(std::cos(a), std::sin(a));
        const KdTree2::Neighbor expected = BruteForce(points, q);
        const KdTree2::Neighbor actual = grid.Nearest(q);
        ASSERT_TRUE(actual.found()) << "noise " << noise << " d " << d;
        ASSERT_EQ(actual.squared_distance, expected.squared_distance)
            << "noise " << noise << " d " << d << " angle " << a << " index " << actual.index
            << " expected " << expected.index;
      }
    }
  }
}

TEST(NearestGrid2, RandomCloudsMatchBruteForceAndTheKdTree) {
  // No structure: every point is its own run, the grid still answers exactly.
  std::mt19937 rng(42);
  for (const int n : {1, 2, 7, 100, 1000}) {
    std::uniform_real_distribution<double> u(-0.5, 0.5);
    Points2 points;
    for (int i = 0; i < n; ++i) points.emplace_back(u(rng), u(rng));
    ExpectExact(points, "random " + std::to_string(n), 1000);
    const NearestGrid2 grid(points, 0.15);
    const KdTree2 tree(points);
    for (int i = 0; i < 500; ++i) {
      const Point2 q(1.5 * u(rng), 1.5 * u(rng));
      const KdTree2::Neighbor t = tree.Nearest(q), g = grid.Nearest(q);
      if (t.squared_distance <= 0.15 * 0.15) {
        ASSERT_EQ(g.index, t.index);
        ASSERT_EQ(g.squared_distance, t.squared_distance);
      }
    }
  }
}

TEST(NearestGrid2, EdgeCases) {
  const NearestGrid2 empty(Points2{}, 0.1);
  EXPECT_FALSE(empty.Nearest(Point2(0.0, 0.0)).found());

  const NearestGrid2 one(Points2{Point2(1.0, 2.0)}, 0.1);
  const KdTree2::Neighbor hit = one.Nearest(Point2(1.03, 2.04));
  EXPECT_EQ(hit.index, 0);
  EXPECT_NEAR(hit.squared_distance, 0.0025, 1e-15);
  EXPECT_FALSE(one.Nearest(Point2(1.03, 2.04), 0.04).found());  // 5 cm away, bound 4 cm
  EXPECT_FALSE(one.Nearest(Point2(1.2, 2.0)).found());          // beyond the built bound
  EXPECT_FALSE(one.Nearest(Point2(50.0, -50.0)).found());       // outside the grid
  EXPECT_FALSE(one.Nearest(Point2(std::nan(""), 2.0)).found());

  // Duplicates and a zero-length step do not make a run.
  const NearestGrid2 dup(Points2(20, Point2(0.5, 0.5)), 0.1);
  const KdTree2::Neighbor d = dup.Nearest(Point2(0.5, 0.55));
  EXPECT_GE(d.index, 0);
  EXPECT_NEAR(d.squared_distance, 0.0025, 1e-15);

  EXPECT_THROW(NearestGrid2(Points2{Point2(0, 0)}, 0.0), std::invalid_argument);
  EXPECT_THROW(NearestGrid2(Points2{Point2(0, 0)}, 0.1, -1.0), std::invalid_argument);
  EXPECT_THROW(NearestGrid2(Points2{Point2(std::nan(""), 0)}, 0.1), std::invalid_argument);
}

}  // namespace
}  // namespace rackdet
