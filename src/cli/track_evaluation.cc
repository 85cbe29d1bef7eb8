#include "cli/track_evaluation.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <ostream>

#include "cli/evaluation.h"
#include "rackdet/eval/oracle_fit.h"

namespace rackdet::cli {

const char* DockPhaseName(DockPhase phase) {
  switch (phase) {
    case DockPhase::kApproach: return "approach";
    case DockPhase::kFinal: return "final";
    case DockPhase::kUnder: return "under";
    case DockPhase::kStill: return "still";
    case DockPhase::kNoRack: return "no-rack";
  }
  return "?";
}

namespace {

constexpr double kApproachRange = 1.5;  // [m] the boundary of the final phase

bool Near(const Pose2& a, const Pose2& b, double radius) {
  return std::hypot(a.x - b.x, a.y - b.y) <= radius;
}

}  // namespace

TrackEvaluation::TrackEvaluation(std::vector<RackModel> models, double match_radius)
    : models_(std::move(models)), match_radius_(match_radius) {}

void TrackEvaluation::BeginLog(const std::string& scene) {
  scene_ = scene;
  track_gaps_ = {};
  raw_gaps_ = {};
  have_previous_ = false;
}

void TrackEvaluation::Count(PhaseFigures& f, Gap& gap, bool available, double dt,
                            const Pose2* error) {
  ++f.scans;
  if (available) {
    ++f.available;
    f.errors.Add(error->x, error->y, error->yaw);
    gap = {};
    return;
  }
  ++gap.scans;
  gap.seconds += dt;
  if (gap.scans > f.longest_gap_scans) f.longest_gap_scans = gap.scans;
  f.longest_gap_s = std::max(f.longest_gap_s, gap.seconds);
}

void TrackEvaluation::Add(const LogRecord& record, const Pose2& T_base_sensor,
                          const std::vector<Track>& tracks, const std::vector<Detection>& raw,
                          const Points2& points_sensor) {
  if (record.truth.empty()) {
    // No rack here: every track and detection is a false one.
    DockRunFigures& figures = scenes_[scene_];
    const auto i = static_cast<std::size_t>(DockPhase::kNoRack);
    ++figures.tracks[i].scans;
    ++figures.raw[i].scans;
    for (const Track& t : tracks) figures.tracks[i].false_count += t.state != TrackState::kLost;
    figures.raw[i].false_count += static_cast<long>(raw.size());
    have_previous_ = false;
    return;
  }
  const TruthRack& target = record.truth.front();
  const RackModel* model = FindRack(models_, target.rack);
  if (!model) return;
  const Pose2& truth = target.T_sensor_rack;
  const double period = model->YawPeriod();
  const double dt = have_previous_ ? std::max(0.0, record.scan.stamp - previous_stamp_) : 0.0;

  // The phase, from where the base's origin is in the rack's frame.
  const Pose2 T_rack_base = truth.Inverse() * T_base_sensor.Inverse();
  std::vector<DockPhase> phases;
  if (std::hypot(truth.x, truth.y) > kApproachRange) {
    phases.push_back(DockPhase::kApproach);
  } else if (FootprintContains(*model, Point2(T_rack_base.x, T_rack_base.y))) {
    phases.push_back(DockPhase::kUnder);
    const bool still = have_previous_ && Near(truth, previous_truth_, 5e-4) &&
                       std::abs(AngleDiff(truth.yaw, previous_truth_.yaw)) < 1e-3;
    if (still) phases.push_back(DockPhase::kStill);
  } else {
    phases.push_back(DockPhase::kFinal);
  }

  // The best track and detection of the target, and those near no truth rack.
  const auto error_of = [&](const Pose2& p) {
    return Pose2(p.x - truth.x, p.y - truth.y, AngleDiff(p.yaw, truth.yaw, period));
  };
  const auto near_any_truth = [&](const std::string& rack, const Pose2& p) {
    for (const TruthRack& t : record.truth) {
      if (t.rack == rack && Near(p, t.T_sensor_rack, match_radius_)) return true;
    }
    return false;
  };
  std::optional<Pose2> track_error, raw_error;
  long false_tracks = 0, false_raw = 0;
  double best = std::numeric_limits<double>::infinity();
  for (const Track& t : tracks) {
    if (t.state == TrackState::kLost) continue;
    if (!near_any_truth(t.rack, t.T_sensor_rack)) ++false_tracks;
    const double d = std::hypot(t.T_sensor_rack.x - truth.x, t.T_sensor_rack.y - truth.y);
    if (t.rack == target.rack && d <= match_radius_ && d < best) {
      best = d;
      track_error = error_of(t.T_sensor_rack);
    }
  }
  best = std::numeric_limits<double>::infinity();
  for (const Detection& det : raw) {
    if (!near_any_truth(det.rack, det.T_sensor_rack)) ++false_raw;
    const double d = std::hypot(det.T_sensor_rack.x - truth.x, det.T_sensor_rack.y - truth.y);
    if (det.rack == target.rack && d <= match_radius_ && d < best) {
      best = d;
      raw_error = error_of(det.T_sensor_rack);
    }
  }
  // The per-scan floor: least squares on the points on the target's legs, at the truth.
  const Points2 on_legs = SelectPointsOnLegs(*model, points_sensor, truth);
  std::optional<Pose2> oracle_error;
  if (on_legs.size() >= 3) oracle_error = error_of(OracleFit(*model, on_legs, truth));

  DockRunFigures& figures = scenes_[scene_];
  for (const DockPhase phase : phases) {
    const auto i = static_cast<std::size_t>(phase);
    Count(figures.tracks[i], track_gaps_[i], track_error.has_value(), dt,
          track_error ? &*track_error : nullptr);
    Count(figures.raw[i], raw_gaps_[i], raw_error.has_value(), dt, raw_error ? &*raw_error : nullptr);
    figures.tracks[i].false_count += false_tracks;
    figures.raw[i].false_count += false_raw;
    if (oracle_error) figures.oracle[i].Add(oracle_error->x, oracle_error->y, oracle_error->yaw);
  }
  have_previous_ = true;
  previous_stamp_ = record.scan.stamp;
  previous_truth_ = truth;
}

namespace {

void Merge(PhaseFigures& into, const PhaseFigures& f) {
  into.scans += f.scans;
  into.available += f.available;
  into.false_count += f.false_count;
  into.longest_gap_s = std::max(into.longest_gap_s, f.longest_gap_s);
  into.longest_gap_scans = std::max(into.longest_gap_scans, f.longest_gap_scans);
  for (std::size_t k = 0; k < f.errors.count(); ++k) {
    into.errors.Add(f.errors.dx[k], f.errors.dy[k], f.errors.dyaw[k]);
  }
}

void Merge(PoseErrorStats& into, const PoseErrorStats& e) {
  for (std::size_t k = 0; k < e.count(); ++k) into.Add(e.dx[k], e.dy[k], e.dyaw[k]);
}

void PrintRows(std::ostream& out, const std::string& scene, const DockRunFigures& f) {
  char line[512];
  for (int p = 0; p < kDockPhaseCount; ++p) {
    const auto i = static_cast<std::size_t>(p);
    const PhaseFigures& t = f.tracks[i];
    const PhaseFigures& r = f.raw[i];
    const PoseErrorStats& o = f.oracle[i];
    if (t.scans == 0) continue;
    const bool no_rack = p == static_cast<int>(DockPhase::kNoRack);
    const auto cells = [&](const PhaseFigures& x) {
      char b[200];
      if (no_rack) {
        std::snprintf(b, sizeof b, "%8s %6s %6s %6s %6s %6s", "-", "-", "-", "-", "-",
                      Fmt("%.1f", x.FalsePer1000()).c_str());
        return std::string(b);
      }
      std::snprintf(b, sizeof b, "%8s %6s %6s %6s %6s %6s", Fmt("%.2f%%", 100 * x.Availability()).c_str(),
                    Fmt("%.2f", 1000 * x.errors.RmseX()).c_str(), Fmt("%.2f", 1000 * x.errors.RmseY()).c_str(),
                    Fmt("%.3f", RadToDeg(x.errors.RmseYaw())).c_str(), Fmt("%.2f", x.longest_gap_s).c_str(),
                    Fmt("%.1f", x.FalsePer1000()).c_str());
      return std::string(b);
    };
    std::snprintf(line, sizeof line, "%-34s %-8s %6ld  %s  | %s  | %6s %6s %6s  %5s %5s %5s\n",
                  scene.c_str(), DockPhaseName(static_cast<DockPhase>(p)), t.scans, cells(t).c_str(),
                  cells(r).c_str(), Fmt("%.2f", 1000 * o.RmseX()).c_str(),
                  Fmt("%.2f", 1000 * o.RmseY()).c_str(), Fmt("%.3f", RadToDeg(o.RmseYaw())).c_str(),
                  Fmt("%.2f", t.errors.RmseX() / o.RmseX()).c_str(),
                  Fmt("%.2f", t.errors.RmseY() / o.RmseY()).c_str(),
                  Fmt("%.2f", t.errors.RmseYaw() / o.RmseYaw()).c_str());
    out << line;
  }
}

}  // namespace

DockRunFigures TrackEvaluation::Total() const {
  DockRunFigures total;
  for (const auto& [scene, f] : scenes_) {
    for (std::size_t i = 0; i < kDockPhaseCount; ++i) {
      Merge(total.tracks[i], f.tracks[i]);
      Merge(total.raw[i], f.raw[i]);
      Merge(total.oracle[i], f.oracle[i]);
    }
  }
  return total;
}

void PrintTrackEvaluation(std::ostream& out, const TrackEvaluation& eval) {
  out << "Tracking by docking phase (the target: each scan's first truth rack; available: a "
         "track / detection within 0.25 m of it)\n";
  char head[512];
  std::snprintf(head, sizeof head, "%-34s %-8s %6s  %8s %6s %6s %6s %6s %6s  | %8s %6s %6s %6s %6s %6s  | %6s %6s %6s  %5s %5s %5s\n",
                "scene", "phase", "scans", "tracks", "x mm", "y mm", "yaw°", "gap s", "F/1k",
                "raw", "x mm", "y mm", "yaw°", "gap s", "F/1k", "orc x", "orc y", "orc°", "T/Ox",
                "T/Oy", "T/Oψ");
  out << head;
  for (const auto& [scene, f] : eval.scenes()) PrintRows(out, scene, f);
  if (eval.scenes().size() > 1) PrintRows(out, "total", eval.Total());
}

}  // namespace rackdet::cli
