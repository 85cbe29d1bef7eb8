#include "rackdet/detect/roi_merge.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>

namespace rackdet {
namespace {

/// Candidate::operator<, completed by the rack type and the pose so that candidates of
/// several matchers are in one total order.
bool BestFirst(const Candidate& a, const Candidate& b) {
  if (a < b) return true;
  if (b < a) return false;
  if (a.rack_index != b.rack_index) return a.rack_index < b.rack_index;
  if (a.T_sensor_rack.x != b.T_sensor_rack.x) return a.T_sensor_rack.x < b.T_sensor_rack.x;
  if (a.T_sensor_rack.y != b.T_sensor_rack.y) return a.T_sensor_rack.y < b.T_sensor_rack.y;
  return a.T_sensor_rack.yaw < b.T_sensor_rack.yaw;
}

template <typename PeriodOf>
std::vector<Candidate> Merge(const std::vector<Candidate>& candidates, const RoiMergeConfig& config,
                             PeriodOf period_of) {
  std::vector<Candidate> sorted = candidates;
  std::sort(sorted.begin(), sorted.end(), BestFirst);
  std::vector<Candidate> rois;
  const double radius_sq = config.radius * config.radius;
  for (const Candidate& c : sorted) {
    if (static_cast<int>(rois.size()) >= config.max_rois) break;
    const double period = period_of(c.rack_index);
    bool merged = false;
    for (const Candidate& roi : rois) {
      if (roi.rack_index != c.rack_index) continue;
      const double dx = c.T_sensor_rack.x - roi.T_sensor_rack.x;
      const double dy = c.T_sensor_rack.y - roi.T_sensor_rack.y;
      if (dx * dx + dy * dy > radius_sq) continue;
      if (std::fabs(AngleDiff(c.T_sensor_rack.yaw, roi.T_sensor_rack.yaw, period)) > config.yaw_tolerance) continue;
      merged = true;  // the ROI already carries the better pose
      break;
    }
    if (!merged) rois.push_back(c);
  }
  return rois;
}

}  // namespace

std::vector<Candidate> MergeCandidates(const std::vector<Candidate>& candidates,
                                       const RoiMergeConfig& config, double yaw_period) {
  return Merge(candidates, config, [yaw_period](int) { return yaw_period; });
}

std::vector<Candidate> MergeCandidates(const std::vector<Candidate>& candidates,
                                       const RoiMergeConfig& config,
                                       const std::vector<double>& yaw_period_by_rack) {
  return Merge(candidates, config, [&yaw_period_by_rack](int rack_index) {
    if (rack_index < 0 || rack_index >= static_cast<int>(yaw_period_by_rack.size())) {
      throw std::invalid_argument("MergeCandidates: no yaw period for rack_index " +
                                  std::to_string(rack_index));
    }
    return yaw_period_by_rack[static_cast<std::size_t>(rack_index)];
  });
}

}  // namespace rackdet
