// The tracker's checks of an odometry sample (Tracker::AddOdometry), made again on the loop's
// thread so that the `odometry` reply can say at once whether the sample is used and why
// not. The tracker runs on the detection worker and takes the samples later, with the next
// scan; the loop never waits for it. Both see the same samples in the same order and judge
// each against the last sample accepted, with the same limits, so they agree.
//
// Contract: a value owned by the scan pipeline, used on the loop's thread only; pure
// computation (no clock: time is the samples' stamps).
#pragma once

#include <optional>
#include <string>

#include "rackdet/core/types.h"
#include "rackdet/track/tracker.h"

namespace rackdet::daemon {

class OdometryGate {
 public:
  /// Tracker.cc's kJumpsToReanchor: this many jumps in a row are an odometry reset, and the
  /// last of them becomes the sample the next ones are judged against.
  static constexpr int kJumpsToReanchor = 5;

  /// Empty when the tracker will use `odom` (it is then the last accepted), else the reason
  /// it will ignore it: a value not finite, a stamp before the last accepted sample's, or a
  /// motion from it faster than `limits`' odom_max_speed or odom_max_yaw_rate (over at least
  /// 1 ms, as the tracker has it).
  std::string Check(const OdomSample& odom, const TrackingConfig& limits);
  /// Forgets the last accepted sample: a new tracker starts afresh.
  void Reset() {
    last_.reset();
    consecutive_jumps_ = 0;
  }

 private:
  std::optional<OdomSample> last_;
  int consecutive_jumps_ = 0;
};

}  // namespace rackdet::daemon
