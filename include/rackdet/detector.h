// The whole pipeline of the paper's Fig. 1 for one scan: raster (eq. 4), 1st classifier
// (rotation template matching, eq. 5), ROI merge, 2nd classifier (Haar cascade, eq. 6),
// multi-reference ICP (eqs. 7-9).
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "rackdet/types.h"

namespace rackdet {

class ThreadPool;

/// Optional prior for one scan: restrict the search to one rack type and/or a window
/// around a prior pose (the daemon's `set_target`).
struct SearchHint {
  std::string rack;                 ///< empty: every rack type
  std::optional<Pose2> T_sensor_rack;  ///< prior pose
  double radius = 0.5;              ///< [m] search window half-size around the prior
  double yaw_window = 0.35;         ///< [rad] heading window half-size around the prior
};

}  // namespace rackdet
