// FLANN's KDTreeSingleIndex behind KdTree2. Exact search (eps = 0, unlimited checks);
// queries go straight to findNeighbors() with a one-slot result set on the stack, which
// avoids FLANN's Matrix plumbing, its OpenMP pragmas in knnSearch() and a heap allocation
// per query in its KNN result sets.
#include "rackdet/core/kdtree.h"

#include <limits>
#include <utility>

#include <flann/flann.hpp>

namespace rackdet {
namespace {

// The single nearest neighbour. FLANN only offers a point whose distance is strictly below
// worstDist(), so among equidistant points the first visited is kept.
class NearestResultSet final : public flann::ResultSet<double> {
 public:
  bool full() const override { return true; }  // worstDist() is meaningful from the start
  void addPoint(double dist, std::size_t index) override {
    if (dist < best_dist_) {
      best_dist_ = dist;
      best_index_ = index;
    }
  }
  double worstDist() const override { return best_dist_; }
  double best_dist() const { return best_dist_; }
  std::size_t best_index() const { return best_index_; }

 private:
  double best_dist_ = std::numeric_limits<double>::infinity();
  std::size_t best_index_ = 0;
};

}  // namespace

struct KdTree2::Impl {
  Points2 points;  // owns the coordinates FLANN's dataset matrix points into
  std::unique_ptr<flann::KDTreeSingleIndex<flann::L2_Simple<double>>> index;

  explicit Impl(Points2 p) : points(std::move(p)) {
    if (points.empty()) return;  // FLANN cannot build over zero points
    // Point2 is two contiguous doubles with no padding, so the vector is an N x 2 matrix.
    static_assert(sizeof(Point2) == 2 * sizeof(double), "Point2 must be two packed doubles");
    const flann::Matrix<double> dataset(const_cast<double*>(points.front().data()),
                                        points.size(), 2);
    // Leaves of a few points: the trees are small (thousands of points) and queried often.
    index = std::make_unique<flann::KDTreeSingleIndex<flann::L2_Simple<double>>>(
        dataset, flann::KDTreeSingleIndexParams(/*leaf_max_size=*/8, /*reorder=*/true));
    index->buildIndex();
  }
};

KdTree2::KdTree2(Points2 points) : impl_(std::make_shared<const Impl>(std::move(points))) {}

KdTree2::~KdTree2() = default;

const Points2& KdTree2::points() const { return impl_->points; }

KdTree2::Neighbor KdTree2::Nearest(const Point2& query) const {
  Neighbor out;
  if (!impl_->index) return out;
  NearestResultSet result;
  flann::SearchParams params;
  params.eps = 0.0f;  // exact
  params.checks = flann::FLANN_CHECKS_UNLIMITED;
  impl_->index->findNeighbors(result, query.data(), params);
  out.index = static_cast<int>(result.best_index());
  out.squared_distance = result.best_dist();
  return out;
}

}  // namespace rackdet
