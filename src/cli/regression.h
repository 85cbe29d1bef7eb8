// Regression replay: a replay's output compared with a stored (golden) one, scan by scan.
//
// Scans are matched by their log's file name (not its path, which differs between machines
// and build trees) and their index in that log; a log given twice is told apart by its
// order ("x.log", "x.log#2"). In a matched scan the stamps must agree within 1 us, and the
// detections are paired per rack type, nearest position first, within kPairingRadius; an
// unpaired golden detection is lost, an unpaired new one added, and a pair is out of
// tolerance when its position or yaw differs by more than the tolerance. A scan in only one
// of the two is a difference too (a log shorter or longer than when the golden was made).
//
// Contract: pure functions of their arguments.
#pragma once

#include <cstddef>
#include <iosfwd>
#include <string>
#include <vector>

#include "cli/replay_jsonl.h"

namespace rackdet::cli {

/// [m] Same-type detections farther apart than this are not paired (they are one lost and
/// one added): a pose that jumps this far is another rack, not a less accurate one.
inline constexpr double kPairingRadius = 0.5;

struct RegressTolerance {
  double xy_mm = 0.1;     ///< [mm] position difference allowed
  double yaw_deg = 0.01;  ///< [deg] yaw difference allowed
};

/// The largest difference of a pair of detections, and which one.
struct LargestDifference {
  double value = 0.0;  ///< [mm] or [deg]
  std::string where;   ///< "LOG scan I rack-a"; empty while no pair was compared
};

struct RegressReport {
  std::size_t golden_scans = 0;
  std::size_t replayed_scans = 0;
  std::size_t scans_compared = 0;   ///< in both
  std::size_t only_golden = 0;      ///< scans of the golden file the replay does not have
  std::size_t only_replayed = 0;    ///< scans of the replay the golden file does not have
  std::size_t scans_differing = 0;  ///< compared scans that differ, plus the two above
  std::size_t matched = 0;          ///< detection pairs
  std::size_t added = 0;
  std::size_t lost = 0;
  std::size_t out_of_tolerance = 0;  ///< pairs beyond the tolerance
  LargestDifference largest_xy;      ///< [mm] over every pair
  LargestDifference largest_yaw;     ///< [deg] over every pair
  std::string first_difference;      ///< "LOG scan I: what differs"; empty: none

  bool Differs() const { return scans_differing > 0; }
};

/// Compares `replayed` with `golden` (both in file order) as described above.
RegressReport CompareReplays(const std::vector<ReplayScan>& golden,
                             const std::vector<ReplayScan>& replayed,
                             const RegressTolerance& tolerance);

/// The summary `rackdet regress` prints: the counts, the largest differences and where, the
/// first differing scan, and a last line "same as golden ..." or "DIFFERS from golden ...".
void PrintRegressReport(const RegressReport& report, const RegressTolerance& tolerance,
                        std::ostream& out);

}  // namespace rackdet::cli
