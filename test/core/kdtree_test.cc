// KdTree2 against brute force on seeded random clouds, plus its edge cases.
#include "rackdet/core/kdtree.h"

#include <random>
#include <thread>
#include <vector>

#include <gtest/gtest.h>

namespace rackdet {
namespace {

Points2 RandomCloud(std::mt19937& rng, int n, double half_extent) {
  std::uniform_real_distribution<double> u(-half_extent, half_extent);
  Points2 points;
  for (int i = 0; i < n; ++i) points.emplace_back(u(rng), u(rng));
  return points;
}

KdTree2::Neighbor BruteForce(const Points2& points, const Point2& q) {
  KdTree2::Neighbor best;
  for (std::size_t i = 0; i < points.size(); ++i) {
    const double d2 = (points[i] - q).squaredNorm();
    if (d2 < best.squared_distance) best = {static_cast<int>(i), d2};
  }
  return best;
}

TEST(KdTree2, MatchesBruteForceOnRandomClouds) {
  std::mt19937 rng(42);
  for (const int n : {1, 2, 7, 100, 3000}) {
    const Points2 points = RandomCloud(rng, n, 1.0);
    const KdTree2 tree(points);
    ASSERT_EQ(tree.size(), points.size());
    // Queries inside and well outside the cloud's bounding box.
    const Points2 queries = RandomCloud(rng, 500, 2.0);
    for (const Point2& q : queries) {
      const KdTree2::Neighbor expected = BruteForce(points, q);
      const KdTree2::Neighbor actual = tree.Nearest(q);
      ASSERT_TRUE(actual.found());
      // Random doubles: no ties, so the index must agree exactly.
      ASSERT_EQ(actual.index, expected.index)
          << "n=" << n << " query (" << q.x() << ", " << q.y() << ") expected d2 "
          << expected.squared_distance << " actual d2 " << actual.squared_distance;
      ASSERT_DOUBLE_EQ(actual.squared_distance, expected.squared_distance);
    }
  }
}

TEST(KdTree2, DenseFacesLikeAReferenceView) {
  // Points on a few 1-mm-sampled segments (the shape of a reference view): many nearly
  // collinear points, the k-d tree's awkward case.
  Points2 points;
  for (int i = 0; i <= 50; ++i) points.emplace_back(0.5, -0.025 + 0.001 * i);
  for (int i = 0; i <= 50; ++i) points.emplace_back(0.5 + 0.001 * i, 0.025);
  for (int i = 0; i <= 40; ++i) points.emplace_back(-0.4 + 0.001 * i * 0.7, 0.3 + 0.001 * i * 0.7);
  const KdTree2 tree(points);
  std::mt19937 rng(42);
  const Points2 queries = RandomCloud(rng, 2000, 0.8);
  for (const Point2& q : queries) {
    const KdTree2::Neighbor expected = BruteForce(points, q);
    const KdTree2::Neighbor actual = tree.Nearest(q);
    // Ties are possible on such a grid: compare the distance, and the index when unique.
    ASSERT_DOUBLE_EQ(actual.squared_distance, expected.squared_distance);
    ASSERT_DOUBLE_EQ((points[actual.index] - q).squaredNorm(), actual.squared_distance);
  }
}

TEST(KdTree2, EmptyTreeFindsNothing) {
  const KdTree2 tree{Points2{}};
  EXPECT_TRUE(tree.empty());
  const KdTree2::Neighbor n = tree.Nearest(Point2(0.0, 0.0));
  EXPECT_FALSE(n.found());
  EXPECT_EQ(n.index, -1);
}

TEST(KdTree2, SinglePointAndDuplicates) {
  const KdTree2 one(Points2{Point2(1.0, 2.0)});
  const KdTree2::Neighbor n = one.Nearest(Point2(4.0, 6.0));
  EXPECT_EQ(n.index, 0);
  EXPECT_DOUBLE_EQ(n.squared_distance, 25.0);

  const KdTree2 dup(Points2(20, Point2(0.5, 0.5)));
  const KdTree2::Neighbor d = dup.Nearest(Point2(0.5, 1.5));
  EXPECT_GE(d.index, 0);
  EXPECT_LT(d.index, 20);
  EXPECT_DOUBLE_EQ(d.squared_distance, 1.0);
}

TEST(KdTree2, ConcurrentQueriesAgreeWithSerial) {
  std::mt19937 rng(42);
  const KdTree2 tree(RandomCloud(rng, 2000, 1.0));
  const Points2 queries = RandomCloud(rng, 4000, 1.5);
  std::vector<int> serial(queries.size());
  for (std::size_t i = 0; i < queries.size(); ++i) serial[i] = tree.Nearest(queries[i]).index;

  std::vector<int> parallel(queries.size(), -2);
  std::vector<std::thread> threads;
  const std::size_t kThreads = 4;
  for (std::size_t t = 0; t < kThreads; ++t) {
    threads.emplace_back([&, t] {
      for (std::size_t i = t; i < queries.size(); i += kThreads) {
        parallel[i] = tree.Nearest(queries[i]).index;
      }
    });
  }
  for (std::thread& th : threads) th.join();
  EXPECT_EQ(parallel, serial);
}

TEST(KdTree2, CopiesShareTheTree) {
  std::mt19937 rng(42);
  const KdTree2 a(RandomCloud(rng, 100, 1.0));
  const KdTree2 b = a;  // NOLINT(performance-unnecessary-copy-initialization)
  EXPECT_EQ(&a.points(), &b.points());
  EXPECT_EQ(a.Nearest(Point2(0.1, 0.2)).index, b.Nearest(Point2(0.1, 0.2)).index);
}

}  // namespace
}  // namespace rackdet
