#include "cli/regression.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <map>
#include <ostream>
#include <tuple>

#include "cli/options.h"

namespace rackdet::cli {

namespace {

/// [s] Stamps are copied from the log, so the same recording gives the same stamps; this only
/// absorbs a conversion's rounding (a bag converted to a scan log).
constexpr double kStampTolerance = 1e-6;
constexpr double kPi = 3.14159265358979323846;

/// One log's scans in a replay, in index order.
struct LogRun {
  std::string name;  ///< "x.log", or "x.log#2" for the second run of a log of that name
  std::vector<const ReplayScan*> scans;
};

/// Replay prints each log's scans from index 0 up, so a run ends where the source changes or
/// the index does not grow.
std::vector<LogRun> SplitIntoLogs(const std::vector<ReplayScan>& scans) {
  std::vector<LogRun> runs;
  std::map<std::string, int> seen;
  const ReplayScan* previous = nullptr;
  for (const ReplayScan& s : scans) {
    if (previous == nullptr || s.source != previous->source || s.index <= previous->index) {
      const int k = ++seen[s.log];
      runs.push_back({k == 1 ? s.log : s.log + "#" + std::to_string(k), {}});
    }
    runs.back().scans.push_back(&s);
    previous = &s;
  }
  return runs;
}

std::string Fixed(double value, int digits) {
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.*f", digits, value);
  return buf;
}

/// As Fixed, unless that shows fewer than two significant figures: then as "1.2e-05"
/// (differences between builds are often far below the tolerance, yet not zero).
std::string Difference(double value, int digits) {
  if (value == 0.0 || value >= std::pow(10.0, 1 - digits)) return Fixed(value, digits);
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.1e", value);
  return buf;
}

std::string PoseText(const ReplayDetection& d) {
  return d.rack + " at (" + Fixed(d.x, 4) + ", " + Fixed(d.y, 4) + ") m, " +
         Fixed(d.yaw * 180.0 / kPi, 3) + " deg";
}

struct Pair {
  double xy_mm = 0.0;
  double yaw_deg = 0.0;
  std::size_t golden = 0, replayed = 0;  ///< indices into the scans' detections
};

/// Same-type detections within kPairingRadius, nearest first (ties: smaller yaw difference,
/// then file order), each detection in at most one pair.
std::vector<Pair> PairDetections(const ReplayScan& g, const ReplayScan& r) {
  std::vector<Pair> candidates;
  for (std::size_t i = 0; i < g.detections.size(); ++i) {
    for (std::size_t j = 0; j < r.detections.size(); ++j) {
      const ReplayDetection& a = g.detections[i];
      const ReplayDetection& b = r.detections[j];
      if (a.rack != b.rack) continue;
      const double xy = std::hypot(a.x - b.x, a.y - b.y);
      if (!(xy <= kPairingRadius)) continue;
      const double yaw = std::fabs(std::remainder(a.yaw - b.yaw, 2.0 * kPi));
      candidates.push_back({1000.0 * xy, yaw * 180.0 / kPi, i, j});
    }
  }
  std::sort(candidates.begin(), candidates.end(), [](const Pair& p, const Pair& q) {
    return std::tie(p.xy_mm, p.yaw_deg, p.golden, p.replayed) <
           std::tie(q.xy_mm, q.yaw_deg, q.golden, q.replayed);
  });
  std::vector<bool> g_used(g.detections.size()), r_used(r.detections.size());
  std::vector<Pair> pairs;
  for (const Pair& p : candidates) {
    if (g_used[p.golden] || r_used[p.replayed]) continue;
    g_used[p.golden] = r_used[p.replayed] = true;
    pairs.push_back(p);
  }
  return pairs;
}

void Track(LargestDifference* largest, double value, const std::string& where) {
  if (largest->where.empty() || value > largest->value) *largest = {value, where};
}

/// Compares a scan both have, adding to the report; returns what differs ("" if nothing).
std::string CompareScan(const ReplayScan& g, const ReplayScan& r, const std::string& where,
                        const RegressTolerance& tolerance, RegressReport* report) {
  std::string problems;
  const auto note = [&problems](const std::string& p) {
    problems += (problems.empty() ? "" : "; ") + p;
  };
  if (std::fabs(g.stamp - r.stamp) > kStampTolerance) {
    note("stamp " + FormatNumber(r.stamp) + " s, golden " + FormatNumber(g.stamp) +
         " s (another recording?)");
  }
  std::vector<bool> g_paired(g.detections.size()), r_paired(r.detections.size());
  for (const Pair& p : PairDetections(g, r)) {
    g_paired[p.golden] = r_paired[p.replayed] = true;
    ++report->matched;
    const std::string& rack = g.detections[p.golden].rack;
    Track(&report->largest_xy, p.xy_mm, where + " " + rack);
    Track(&report->largest_yaw, p.yaw_deg, where + " " + rack);
    if (p.xy_mm > tolerance.xy_mm || p.yaw_deg > tolerance.yaw_deg) {
      ++report->out_of_tolerance;
      note(rack + " moved " + Fixed(p.xy_mm, 4) + " mm, " + Fixed(p.yaw_deg, 5) + " deg: now " +
           PoseText(r.detections[p.replayed]));
    }
  }
  for (std::size_t i = 0; i < g.detections.size(); ++i) {
    if (g_paired[i]) continue;
    ++report->lost;
    note("lost " + PoseText(g.detections[i]));
  }
  for (std::size_t j = 0; j < r.detections.size(); ++j) {
    if (r_paired[j]) continue;
    ++report->added;
    note("added " + PoseText(r.detections[j]));
  }
  return problems;
}

void NoteDifference(const std::string& where, const std::string& what, RegressReport* report) {
  ++report->scans_differing;
  if (report->first_difference.empty()) report->first_difference = where + ": " + what;
}

/// One log's scans, merged by index; `g` or `r` is null for a log only the other has.
void CompareLog(const LogRun* g, const LogRun* r, const RegressTolerance& tolerance,
                RegressReport* report) {
  const std::vector<const ReplayScan*> none;
  const auto& gs = g != nullptr ? g->scans : none;
  const auto& rs = r != nullptr ? r->scans : none;
  const std::string& name = g != nullptr ? g->name : r->name;
  const std::string counts = "golden has " + std::to_string(gs.size()) + " scans of " + name +
                             ", the replay " + std::to_string(rs.size());
  std::size_t i = 0, j = 0;
  while (i < gs.size() || j < rs.size()) {
    if (j == rs.size() || (i < gs.size() && gs[i]->index < rs[j]->index)) {
      ++report->only_golden;
      NoteDifference(name + " scan " + std::to_string(gs[i++]->index),
                     "in golden, not in the replay (" + counts + ")", report);
    } else if (i == gs.size() || rs[j]->index < gs[i]->index) {
      ++report->only_replayed;
      NoteDifference(name + " scan " + std::to_string(rs[j++]->index),
                     "in the replay, not in golden (" + counts + ")", report);
    } else {
      ++report->scans_compared;
      const std::string where = name + " scan " + std::to_string(gs[i]->index);
      const std::string what = CompareScan(*gs[i++], *rs[j++], where, tolerance, report);
      if (!what.empty()) NoteDifference(where, what, report);
    }
  }
}

}  // namespace

RegressReport CompareReplays(const std::vector<ReplayScan>& golden,
                             const std::vector<ReplayScan>& replayed,
                             const RegressTolerance& tolerance) {
  RegressReport report;
  report.golden_scans = golden.size();
  report.replayed_scans = replayed.size();
  const std::vector<LogRun> g_runs = SplitIntoLogs(golden);
  const std::vector<LogRun> r_runs = SplitIntoLogs(replayed);
  std::map<std::string, std::size_t> r_by_name;
  for (std::size_t k = 0; k < r_runs.size(); ++k) r_by_name[r_runs[k].name] = k;
  std::vector<bool> r_done(r_runs.size());
  for (const LogRun& g : g_runs) {
    const auto it = r_by_name.find(g.name);
    const LogRun* r = it != r_by_name.end() ? &r_runs[it->second] : nullptr;
    if (r != nullptr) r_done[it->second] = true;
    CompareLog(&g, r, tolerance, &report);
  }
  for (std::size_t k = 0; k < r_runs.size(); ++k) {
    if (!r_done[k]) CompareLog(nullptr, &r_runs[k], tolerance, &report);
  }
  return report;
}

void PrintRegressReport(const RegressReport& r, const RegressTolerance& tolerance,
                        std::ostream& out) {
  const std::string within =
      FormatNumber(tolerance.xy_mm) + " mm / " + FormatNumber(tolerance.yaw_deg) + " deg";
  out << "scans:       " << r.scans_compared << " compared, " << r.only_golden
      << " only in golden, " << r.only_replayed << " only in the replay; " << r.scans_differing
      << " differ\n";
  out << "detections:  " << r.matched << " matched, " << r.added << " added, " << r.lost
      << " lost, " << r.out_of_tolerance << " matched beyond " << within << "\n";
  if (r.largest_xy.where.empty()) {
    out << "largest:     none (no detections matched)\n";
  } else {
    out << "largest:     " << Difference(r.largest_xy.value, 4) << " mm (" << r.largest_xy.where
        << "), " << Difference(r.largest_yaw.value, 5) << " deg (" << r.largest_yaw.where << ")\n";
  }
  out << "first difference: " << (r.Differs() ? r.first_difference : "none") << "\n";
  if (r.Differs()) {
    out << "DIFFERS from golden: " << r.scans_differing << " scan(s) differ\n";
  } else {
    out << "same as golden within " << within << "\n";
  }
}

}  // namespace rackdet::cli
