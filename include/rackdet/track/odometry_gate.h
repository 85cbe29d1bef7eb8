// The checks of an odometry sample, in one place: Tracker::AddOdometry judges every sample
// with one, and rackdetd's loop keeps another so that the `odometry` reply can say at once
// whether the sample is used and why not (the tracker runs on the detection worker and
// takes the samples later, with the next scan; the loop never waits for it). Both see the
// same samples in the same order and judge each against the last sample accepted, with the
// same limits, so they agree.
//
// Contract: a value, one per stream of samples, not thread-safe; pure computation (no
// clock: time is the samples' stamps).
#pragma once

#include <optional>
#include <string>

#include "rackdet/core/types.h"
namespace rackdet {

struct TrackingConfig;

class OdometryGate {
 public:
  /// This many jumps in a row are an odometry reset, and the last of them becomes the sample
  /// the next ones are judged against.
  static constexpr int kJumpsToReanchor = 5;

  enum class Verdict { kAccepted, kInvalid, kBackwards, kJump };
  /// What becomes of `odom`: accepted (it is then the last accepted), or ignored for a value
  /// not finite, a stamp before the last accepted sample's, or a motion from it faster than
  /// `limits`' odom_max_speed or odom_max_yaw_rate (over at least 1 ms, so that two samples
  /// with one stamp are a jump only when they are far apart). *reanchored is set when this
  /// jump was the kJumpsToReanchor-th in a row; *reason, when given, says why in words.
  Verdict Judge(const OdomSample& odom, const TrackingConfig& limits, bool* reanchored = nullptr,
                std::string* reason = nullptr);
  /// Judge's reason: empty when accepted.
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

}  // namespace rackdet
