// In progress: the tracker's filter lands in the next commit.
#include "rackdet/track/tracker.h"

namespace rackdet {

const char* TrackStateName(TrackState state) {
  switch (state) {
    case TrackState::kTracking: return "tracking";
    case TrackState::kCoasting: return "coasting";
    case TrackState::kLost: return "lost";
  }
  return "lost";
}

struct Tracker::Impl {};

Tracker::Tracker(const Detector& detector, const TrackingConfig& config, const Pose2& T_base_sensor)
    : detector_(&detector), config_(config), T_base_sensor_(T_base_sensor),
      impl_(std::make_unique<Impl>()) {}
Tracker::~Tracker() = default;
Tracker::Tracker(Tracker&&) noexcept = default;
Tracker& Tracker::operator=(Tracker&&) noexcept = default;

}  // namespace rackdet
