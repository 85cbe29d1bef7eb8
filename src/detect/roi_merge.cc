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

// The merged ROIs as indices into `sorted` (BestFirst order), into *rois; with `beyond`, the
// ROIs the merge would have formed past max_rois into it (the cap's count: the same merge
// continued, each candidate merged into any ROI before it, kept or not).
template <typename PeriodOf>
void Merge(const std::vector<Candidate>& sorted, const RoiMergeConfig& config, PeriodOf period_of,
           std::vector<std::size_t>* out, std::vector<std::size_t>* beyond = nullptr) {
  std::vector<std::size_t>& rois = *out;
  rois.clear();
  std::vector<std::size_t> none;  // without `beyond`: stays empty, the loop ends at the cap
  std::vector<std::size_t>& past = beyond ? *beyond : none;
  past.clear();
  const double radius_sq = config.radius * config.radius;
  auto merges_into = [&](const Candidate& c, double period, const std::vector<std::size_t>& into) {
    for (const std::size_t r : into) {
      const Candidate& roi = sorted[r];
      if (roi.rack_index != c.rack_index) continue;
      const double dx = c.T_sensor_rack.x - roi.T_sensor_rack.x;
      const double dy = c.T_sensor_rack.y - roi.T_sensor_rack.y;
      if (dx * dx + dy * dy > radius_sq) continue;
      if (std::fabs(AngleDiff(c.T_sensor_rack.yaw, roi.T_sensor_rack.yaw, period)) > config.yaw_tolerance) continue;
      return true;  // the ROI already carries the better pose
    }
    return false;
  };
  for (std::size_t k = 0; k < sorted.size(); ++k) {
    const Candidate& c = sorted[k];
    const bool full = static_cast<int>(rois.size()) >= config.max_rois;
    if (full && beyond == nullptr) break;
    const double period = period_of(c.rack_index);
    if (merges_into(c, period, rois)) continue;
    if (!full) {
      rois.push_back(k);
    } else if (!merges_into(c, period, past)) {
      past.push_back(k);
    }
  }
}

template <typename PeriodOf>
std::vector<std::size_t> Merge(const std::vector<Candidate>& sorted, const RoiMergeConfig& config,
                               PeriodOf period_of) {
  std::vector<std::size_t> rois;
  Merge(sorted, config, period_of, &rois);
  return rois;
}

void BestFirstCopy(const std::vector<Candidate>& candidates, std::vector<Candidate>* sorted) {
  sorted->assign(candidates.begin(), candidates.end());
  std::sort(sorted->begin(), sorted->end(), BestFirst);
}

std::vector<Candidate> BestFirstCopy(const std::vector<Candidate>& candidates) {
  std::vector<Candidate> sorted;
  BestFirstCopy(candidates, &sorted);
  return sorted;
}

// Whether c is in the neighbourhood of the ROI `roi` (Roi::members). The distance is
// std::hypot's, as the 2nd classifier has always measured it, not the suppression's
// squared one: the two may disagree within rounding at exactly `radius`.
bool IsMember(const Candidate& c, const Candidate& roi, const RoiMergeConfig& config,
              double period) {
  if (c.rack_index != roi.rack_index) return false;
  // Far outside the radius (by more than any rounding of hypot's): not a member, without
  // the hypot and the fmod of the exact test below.
  const double dx = c.T_sensor_rack.x - roi.T_sensor_rack.x;
  const double dy = c.T_sensor_rack.y - roi.T_sensor_rack.y;
  if (dx * dx + dy * dy > config.radius * config.radius * (1.0 + 1e-6)) return false;
  return std::hypot(dx, dy) <= config.radius &&
         std::abs(AngleDiff(c.T_sensor_rack.yaw, roi.T_sensor_rack.yaw, period)) <=
             config.yaw_tolerance;
}

double YawPeriodOf(const std::vector<double>& yaw_period_by_rack, int rack_index) {
  if (rack_index < 0 || rack_index >= static_cast<int>(yaw_period_by_rack.size())) {
    throw std::invalid_argument("MergeCandidates: no yaw period for rack_index " +
                                std::to_string(rack_index));
  }
  return yaw_period_by_rack[static_cast<std::size_t>(rack_index)];
}

}  // namespace

std::vector<Candidate> MergeCandidates(const std::vector<Candidate>& candidates,
                                       const RoiMergeConfig& config, double yaw_period) {
  const std::vector<Candidate> sorted = BestFirstCopy(candidates);
  std::vector<Candidate> rois;
  for (const std::size_t r : Merge(sorted, config, [yaw_period](int) { return yaw_period; })) {
    rois.push_back(sorted[r]);
  }
  return rois;
}

std::vector<Candidate> MergeCandidates(const std::vector<Candidate>& candidates,
                                       const RoiMergeConfig& config,
                                       const std::vector<double>& yaw_period_by_rack) {
  const std::vector<Candidate> sorted = BestFirstCopy(candidates);
  const auto period_of = [&yaw_period_by_rack](int rack_index) {
    return YawPeriodOf(yaw_period_by_rack, rack_index);
  };
  std::vector<Candidate> rois;
  for (const std::size_t r : Merge(sorted, config, period_of)) rois.push_back(sorted[r]);
  return rois;
}

std::vector<Roi> MergeRois(const std::vector<Candidate>& candidates, const RoiMergeConfig& config,
                           const std::vector<double>& yaw_period_by_rack) {
  std::vector<Roi> rois;
  RoiMergeScratch scratch;
  rois.resize(
      static_cast<std::size_t>(MergeRois(candidates, config, yaw_period_by_rack, &rois, &scratch)));
  return rois;
}

int MergeRois(const std::vector<Candidate>& candidates, const RoiMergeConfig& config,
              const std::vector<double>& yaw_period_by_rack, std::vector<Roi>* out,
              RoiMergeScratch* scratch) {
  const std::vector<Candidate>& sorted = scratch->sorted;
  BestFirstCopy(candidates, &scratch->sorted);
  const auto period_of = [&yaw_period_by_rack](int rack_index) {
    return YawPeriodOf(yaw_period_by_rack, rack_index);
  };
  scratch->kept.reserve(sorted.size());
  scratch->beyond.reserve(sorted.size());
  Merge(sorted, config, period_of, &scratch->kept, &scratch->beyond);
  scratch->left_out = static_cast<int>(scratch->beyond.size());
  const std::size_t n = scratch->kept.size();
  if (out->size() < n) out->resize(n);
  for (std::size_t i = 0; i < n; ++i) {
    Roi& roi = (*out)[i];
    roi.best = sorted[scratch->kept[i]];
    roi.members.clear();
    roi.members.reserve(sorted.size());  // their bound: grown once, not scan after scan
  }
  // Every candidate, also those past max_rois, joins each ROI it lies near.
  for (const Candidate& c : sorted) {
    for (std::size_t i = 0; i < n; ++i) {
      Roi& roi = (*out)[i];
      if (IsMember(c, roi.best, config, period_of(roi.best.rack_index))) roi.members.push_back(c);
    }
  }
  return static_cast<int>(n);
}

}  // namespace rackdet
