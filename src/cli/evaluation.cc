#include "cli/evaluation.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>

#include "rackdet/eval/oracle_fit.h"

namespace rackdet::cli {

namespace {

// A ROI of `rack` at `roi` stands on the truth rack at `truth`: within the match tolerance in
// position and in yaw modulo the rack's symmetry.
bool OnTruth(const RackModel& rack, const Pose2& truth, const Pose2& roi, const MatchConfig& match) {
  return std::hypot(truth.x - roi.x, truth.y - roi.y) <= match.max_position_error &&
         std::abs(AngleDiff(truth.yaw, roi.yaw, rack.YawPeriod())) <= match.max_yaw_error;
}

}  // namespace

void CrbStats::Add(const RackCrb& crb, double ex, double ey, double eyaw) {
  if (!crb.bounded) {
    ++unbounded;
    return;
  }
  ++racks;
  var_x += crb.covariance(0, 0);
  var_y += crb.covariance(1, 1);
  var_yaw += crb.covariance(2, 2);
  errors.Add(ex, ey, eyaw);
}

void CrbStats::Merge(const CrbStats& o) {
  racks += o.racks;
  unbounded += o.unbounded;
  var_x += o.var_x;
  var_y += o.var_y;
  var_yaw += o.var_yaw;
  for (std::size_t i = 0; i < o.errors.count(); ++i)
    errors.Add(o.errors.dx[i], o.errors.dy[i], o.errors.dyaw[i]);
}

double CrbStats::CrbX() const { return racks ? std::sqrt(var_x / double(racks)) : std::nan(""); }
double CrbStats::CrbY() const { return racks ? std::sqrt(var_y / double(racks)) : std::nan(""); }
double CrbStats::CrbYaw() const {
  return racks ? std::sqrt(var_yaw / double(racks)) : std::nan("");
}

std::optional<RangeNoise> SimulatorNoise(const std::string& comment) {
  const std::string key = "noise sigma ";
  const std::size_t at = comment.find(key);
  if (at == std::string::npos) return std::nullopt;
  RangeNoise noise;
  char tail = 0;
  if (std::sscanf(comment.c_str() + at + key.size(), "%lf m + %lf * rang%c", &noise.sigma,
                  &noise.sigma_rel, &tail) != 3 ||
      tail != 'e' || !(noise.sigma >= 0.0) || !(noise.sigma_rel >= 0.0)) {
    return std::nullopt;
  }
  return noise;
}

long SceneStats::found() const {
  long n = 0;
  for (const BandStats& b : bands) n += b.found;
  return n;
}
long SceneStats::counted() const {
  long n = 0;
  for (const BandStats& b : bands) n += b.counted;
  return n;
}
long SceneStats::matched() const {
  long n = 0;
  for (const BandStats& b : bands) n += static_cast<long>(b.errors.count());
  return n;
}
double SceneStats::Recall() const {
  return counted() ? double(found()) / double(counted()) : std::nan("");
}
double SceneStats::Precision() const {
  const long m = matched();
  return m + false_detections ? double(m) / double(m + false_detections) : std::nan("");
}

Evaluation::Evaluation(std::vector<RackModel> models, const MatchConfig& match, bool oracle)
    : models_(std::move(models)), match_(match), oracle_(oracle) {}

void Evaluation::Add(const std::string& scene, const LogRecord& record, const Points2& points,
                     const DetectionResult& result, const RangeNoise* noise) {
  SceneStats& s = scenes_[scene];
  const long scan_index = s.scans++;
  ++caps_.scans;
  if (result.candidate_caps > 0) ++caps_.candidate_scans;
  if (result.rois_left_out > 0) ++caps_.roi_scans, caps_.rois_left_out += result.rois_left_out;
  s.detections += static_cast<long>(result.detections.size());
  s.truth += static_cast<long>(record.truth.size());

  std::vector<bool> counts(record.truth.size(), false);
  std::vector<Band> bands(record.truth.size(), Band::kFar);
  for (std::size_t t = 0; t < record.truth.size(); ++t) {
    const TruthRack& truth = record.truth[t];
    const RackModel* rack = FindRack(models_, truth.rack);
    if (!rack) continue;  // a rack type the detector does not know is never expected
    bands[t] = BandOf(*rack, truth.T_sensor_rack);
    const double range = std::hypot(truth.T_sensor_rack.x, truth.T_sensor_rack.y);
    counts[t] = range <= match_.recall_max_range &&
                VisibleLegs(*rack, truth.T_sensor_rack, points, match_.leg_point_distance,
                            match_.leg_min_points) >= match_.recall_min_legs;
    if (counts[t]) ++s.bands[static_cast<std::size_t>(bands[t])].counted;
  }

  // The bound of every truth rack, each occluded by the others the log knows.
  std::vector<RackCrb> crb;
  if (noise) {
    std::vector<PlacedRack> placed;
    for (const TruthRack& truth : record.truth)
      placed.push_back({FindRack(models_, truth.rack), truth.T_sensor_rack});
    crb = ScanCrb(placed, record.scan, *noise);
  }

  const ScanMatch m = MatchScan(record.truth, counts, result.detections, models_, match_);
  s.false_detections += static_cast<long>(m.false_detections.size());
  for (const ScanMatch::Pair& p : m.matched) {
    BandStats& b = s.bands[static_cast<std::size_t>(bands[static_cast<std::size_t>(p.truth)])];
    if (counts[static_cast<std::size_t>(p.truth)]) ++b.found;
    b.errors.Add(p.ex, p.ey, p.eyaw);
    {
      const TruthRack& truth = record.truth[static_cast<std::size_t>(p.truth)];
      const double range = std::hypot(truth.T_sensor_rack.x, truth.T_sensor_rack.y);
      if (range > 0.0) {
        LineOfSight& los = line_of_sight_[truth.rack];
        los.sum += (p.ex * truth.T_sensor_rack.x + p.ey * truth.T_sensor_rack.y) / range;
        ++los.racks;
      }
    }
    if (noise) b.crb.Add(crb[static_cast<std::size_t>(p.truth)], p.ex, p.ey, p.eyaw);
    if (!oracle_) continue;
    const TruthRack& truth = record.truth[static_cast<std::size_t>(p.truth)];
    const RackModel* rack = FindRack(models_, truth.rack);
    const Points2 on_legs = SelectPointsOnLegs(*rack, points, truth.T_sensor_rack, match_.leg_point_distance);
    const Pose2 fit = OracleFit(*rack, on_legs, truth.T_sensor_rack);
    b.oracle.Add(fit.x - truth.T_sensor_rack.x, fit.y - truth.T_sensor_rack.y,
                 AngleDiff(fit.yaw, truth.T_sensor_rack.yaw, rack->YawPeriod()));
  }

  // Why each missed rack was missed: the ROI near it that got furthest (verdicts are in
  // pipeline order).
  for (const int t : m.missed_truth) {
    const TruthRack& truth = record.truth[static_cast<std::size_t>(t)];
    const RackModel* rack = FindRack(models_, truth.rack);
    Failure miss;
    miss.scene = scene;
    miss.scan = scan_index;
    miss.stamp = record.scan.stamp;
    miss.rack = truth.rack;
    miss.T_sensor_rack = truth.T_sensor_rack;
    miss.stage = "no-roi";
    const RoiOutcome* best = nullptr;
    for (const RoiOutcome& roi : result.rois) {
      if (models_[static_cast<std::size_t>(roi.rack_index)].name != truth.rack ||
          !OnTruth(*rack, truth.T_sensor_rack, roi.T_sensor_rack, match_)) {
        continue;
      }
      if (!best || roi.verdict > best->verdict) best = &roi;
    }
    if (best) {
      miss.stage = best->verdict == RoiVerdict::kDetected ? "pose-off" : VerdictName(best->verdict);
      miss.has_roi = true;
      miss.roi_pose = best->T_sensor_rack;
      miss.refined_pose = best->T_refined;
      miss.cascade_score = best->cascade_score;
      miss.fit_error = best->fit_error;
    }
    failures_.push_back(std::move(miss));
  }

  for (const int d : m.false_detections) {
    const Detection& det = result.detections[static_cast<std::size_t>(d)];
    Failure f;
    f.false_detection = true;
    f.scene = scene;
    f.scan = scan_index;
    f.stamp = record.scan.stamp;
    f.detected_rack = det.rack;
    f.detected_pose = det.T_sensor_rack;
    f.fit_error = det.fit_error;
    f.cascade_score = det.score;
    double nearest = std::numeric_limits<double>::infinity();
    for (const TruthRack& truth : record.truth) {
      const double dist = std::hypot(truth.T_sensor_rack.x - det.T_sensor_rack.x, truth.T_sensor_rack.y - det.T_sensor_rack.y);
      if (dist < nearest) nearest = dist, f.rack = truth.rack, f.T_sensor_rack = truth.T_sensor_rack;
    }
    failures_.push_back(std::move(f));
  }

  // The cascade alone: each ROI it judged, labelled by whether a truth rack is there.
  for (const RoiOutcome& roi : result.rois) {
    const RackModel& rack = models_[static_cast<std::size_t>(roi.rack_index)];
    bool positive = false;
    for (const TruthRack& truth : record.truth) {
      if (truth.rack == rack.name && OnTruth(rack, truth.T_sensor_rack, roi.T_sensor_rack, match_)) positive = true;
    }
    roi_labels_.push_back({roi.cascade_score, positive, roi.accepted});
    if (std::isnan(roi.beam_llr)) continue;
    // The verifier: each hypothesis it judged, labelled by whether its refined pose is on a
    // truth rack of its type.
    bool on_truth = false;
    for (const TruthRack& truth : record.truth) {
      if (truth.rack == rack.name && OnTruth(rack, truth.T_sensor_rack, roi.T_refined, match_))
        on_truth = true;
    }
    verifier_labels_.push_back({roi.beam_llr, on_truth, roi.verdict != RoiVerdict::kBeamEvidence});
  }
}

SceneStats Evaluation::Total() const {
  SceneStats total;
  for (const auto& [name, s] : scenes_) {
    total.scans += s.scans;
    total.detections += s.detections;
    total.false_detections += s.false_detections;
    total.truth += s.truth;
    for (std::size_t b = 0; b < s.bands.size(); ++b) {
      BandStats& t = total.bands[b];
      t.counted += s.bands[b].counted;
      t.found += s.bands[b].found;
      for (std::size_t i = 0; i < s.bands[b].errors.count(); ++i) {
        t.errors.Add(s.bands[b].errors.dx[i], s.bands[b].errors.dy[i], s.bands[b].errors.dyaw[i]);
      }
      for (std::size_t i = 0; i < s.bands[b].oracle.count(); ++i) {
        t.oracle.Add(s.bands[b].oracle.dx[i], s.bands[b].oracle.dy[i], s.bands[b].oracle.dyaw[i]);
      }
      t.crb.Merge(s.bands[b].crb);
    }
  }
  return total;
}

std::string SceneName(const std::string& path) {
  std::string name = std::filesystem::path(path).filename().string();
  for (const char* ext : {".gz", ".scanlog", ".log", ".bag", ".txt"}) {
    const std::string e(ext);
    if (name.size() > e.size() && name.compare(name.size() - e.size(), e.size(), e) == 0) {
      name.resize(name.size() - e.size());
    }
  }
  return name;
}

std::string Fmt(const char* fmt, double v) {
  if (!std::isfinite(v)) return "-";
  char buf[64];
  std::snprintf(buf, sizeof buf, fmt, v);
  return buf;
}

}  // namespace rackdet::cli
