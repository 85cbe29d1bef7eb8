// A 2-D k-d tree for nearest-neighbour queries: the correspondence search of the ICP
// (paper eq. (7): "the closest reference point ... using a k-d tree search").
//
// Backed by FLANN's single k-d tree (flann::KDTreeSingleIndex, exact search); FLANN stays
// out of this header (pimpl), so only src/kdtree.cc sees it.
#pragma once

#include <cstddef>
#include <limits>
#include <memory>

#include "rackdet/core/types.h"

namespace rackdet {

/// An immutable k-d tree over a 2-D point set, built once (at start-up, per reference view).
///
/// Contract: built in the constructor and never modified afterwards. Nearest() is const and
/// safe to call from any number of threads at once (FLANN's findNeighbors() is const and
/// keeps its scratch on the caller's stack). Copies share the same immutable tree.
/// The search is exact: the result equals a brute-force scan, except that among points at
/// exactly the same distance the one returned is the first the tree visits (not
/// necessarily the lowest index).
class KdTree2 {
 public:
  struct Neighbor {
    int index = -1;  ///< into points(); -1 when the tree is empty
    double squared_distance = std::numeric_limits<double>::infinity();  ///< [m^2]
    bool found() const { return index >= 0; }
  };

  explicit KdTree2(Points2 points);
  KdTree2(const KdTree2&) = default;
  KdTree2(KdTree2&&) noexcept = default;
  KdTree2& operator=(const KdTree2&) = default;
  KdTree2& operator=(KdTree2&&) noexcept = default;
  ~KdTree2();

  /// The nearest point to `query`; {-1, inf} on an empty tree.
  Neighbor Nearest(const Point2& query) const;

  const Points2& points() const;
  std::size_t size() const { return points().size(); }
  bool empty() const { return points().empty(); }

 private:
  struct Impl;
  std::shared_ptr<const Impl> impl_;
};

}  // namespace rackdet
