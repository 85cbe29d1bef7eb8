// `rackdet eval --track`: the tracker over docking runs against their truth, in the phases
// of a docking run, with the per-scan detector and the per-scan oracle floor beside it.
//
// The target is each scan's first truth rack (the simulator's docking-run and dock-approach
// write it first; a recording of one's own must too). Phases, from the truth and the mounting:
//   approach: the sensor more than 1.5 m from the rack's centre;
//   final:    within 1.5 m, the base's origin still outside the rack's footprint;
//   under:    the base's origin inside the footprint;
//   still:    the scans of `under` where the rack did not move in the sensor frame since the
//             scan before (the robot standing at the lift pose).
// Per phase, for the tracks and for the raw detections alike:
//   availability: the share of scans with a tracking or coasting track (a detection) of the
//                 target's type within `match_radius` of the truth;
//   RMSE x, y, yaw over those scans; the longest run of scans without (in seconds);
//   false per 1000 scans: tracks (detections) near no truth rack of their type.
#pragma once

#include <array>
#include <map>
#include <string>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/eval/metrics.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/track/tracker.h"

namespace rackdet::cli {

enum class DockPhase { kApproach, kFinal, kUnder, kStill };
constexpr int kDockPhaseCount = 4;
const char* DockPhaseName(DockPhase phase);

/// One phase's figures for one estimator (the tracks, or the raw detections).
struct PhaseFigures {
  long scans = 0;
  long available = 0;
  PoseErrorStats errors;  ///< over the available scans
  double longest_gap_s = 0.0;
  long longest_gap_scans = 0;
  long false_count = 0;  ///< tracks (detections) near no truth rack

  double Availability() const { return scans ? double(available) / double(scans) : 0.0; }
  double FalsePer1000() const { return scans ? 1000.0 * double(false_count) / double(scans) : 0.0; }
};

struct DockRunFigures {
  std::array<PhaseFigures, kDockPhaseCount> tracks, raw;
  std::array<PoseErrorStats, kDockPhaseCount> oracle;  ///< the per-scan floor, same scans
};

class TrackEvaluation {
 public:
  TrackEvaluation(std::vector<RackModel> models, double match_radius = 0.25);

  /// A new log: gaps and "still" do not reach across logs.
  void BeginLog(const std::string& scene);
  /// One scan: its truth, the tracker's tracks and the per-scan detector's detections.
  void Add(const LogRecord& record, const Pose2& T_base_sensor, const std::vector<Track>& tracks,
           const std::vector<Detection>& raw, const Points2& points_sensor);

  const std::map<std::string, DockRunFigures>& scenes() const { return scenes_; }
  DockRunFigures Total() const;

 private:
  struct Gap {
    long scans = 0;
    double seconds = 0.0;
  };
  void Count(PhaseFigures& f, Gap& gap, bool available, double dt, const Pose2* error);

  std::vector<RackModel> models_;
  double match_radius_;
  std::map<std::string, DockRunFigures> scenes_;
  std::string scene_;
  std::array<Gap, kDockPhaseCount> track_gaps_, raw_gaps_;
  bool have_previous_ = false;
  double previous_stamp_ = 0.0;
  Pose2 previous_truth_;
};

/// The text tables of `eval --track` (one row per scene and phase, and the total).
void PrintTrackEvaluation(std::ostream& out, const TrackEvaluation& eval);

}  // namespace rackdet::cli
