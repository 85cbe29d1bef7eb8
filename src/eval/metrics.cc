#include "rackdet/eval/metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <numeric>

namespace rackdet {

const char* BandName(Band b) {
  switch (b) {
    case Band::k0to1: return "0-1 m";
    case Band::k1to2: return "1-2 m";
    case Band::k2to3: return "2-3 m";
    case Band::kUnder: return "under";
    case Band::kFar: return ">3 m";
  }
  return "?";
}

bool FootprintContains(const RackModel& rack, const Point2& p_rack) {
  double hx = 0.0, hy = 0.0;  // half extents: the bounding box of the legs
  for (const RackLeg& leg : rack.legs) {
    hx = std::max(hx, std::abs(leg.center.x()) + leg.size / 2);
    hy = std::max(hy, std::abs(leg.center.y()) + leg.size / 2);
  }
  return std::abs(p_rack.x()) < hx && std::abs(p_rack.y()) < hy;
}

Band BandOf(const RackModel& rack, const Pose2& T_sensor_rack) {
  if (FootprintContains(rack, T_sensor_rack.Inverse() * Point2(0, 0))) return Band::kUnder;
  const double d = std::hypot(T_sensor_rack.x, T_sensor_rack.y);
  if (d < 1.0) return Band::k0to1;
  if (d < 2.0) return Band::k1to2;
  if (d < 3.0) return Band::k2to3;
  return Band::kFar;
}

int VisibleLegs(const RackModel& rack, const Pose2& T_sensor_rack, const Points2& points_sensor,
                double max_distance, int min_points) {
  const Pose2 T_rack_sensor = T_sensor_rack.Inverse();
  std::vector<int> hits(rack.legs.size(), 0);
  for (const Point2& p : points_sensor) {
    const Point2 q = T_rack_sensor * p;
    for (std::size_t i = 0; i < rack.legs.size(); ++i) {
      if (std::abs(SignedDistanceToLeg(rack.legs[i], q)) <= max_distance) ++hits[i];
    }
  }
  return static_cast<int>(std::count_if(hits.begin(), hits.end(), [&](int h) { return h >= min_points; }));
}

double Rmse(const std::vector<double>& v) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  double s = 0.0;
  for (double e : v) s += e * e;
  return std::sqrt(s / static_cast<double>(v.size()));
}

double AbsPercentile(std::vector<double> v, double p) {
  if (v.empty()) return std::numeric_limits<double>::quiet_NaN();
  for (double& e : v) e = std::abs(e);
  std::sort(v.begin(), v.end());
  const double pos = p * static_cast<double>(v.size() - 1);
  const auto lo = static_cast<std::size_t>(std::floor(pos));
  const std::size_t hi = std::min(lo + 1, v.size() - 1);
  const double f = pos - static_cast<double>(lo);
  return v[lo] * (1 - f) + v[hi] * f;
}

void PoseErrorStats::Add(double ex, double ey, double eyaw) {
  dx.push_back(ex);
  dy.push_back(ey);
  dyaw.push_back(eyaw);
}
double PoseErrorStats::RmseX() const { return Rmse(dx); }
double PoseErrorStats::RmseY() const { return Rmse(dy); }
double PoseErrorStats::RmseYaw() const { return Rmse(dyaw); }
double PoseErrorStats::P95X() const { return AbsPercentile(dx, 0.95); }
double PoseErrorStats::P95Y() const { return AbsPercentile(dy, 0.95); }
double PoseErrorStats::P95Yaw() const { return AbsPercentile(dyaw, 0.95); }

ConfusionMatrix Confusion(const std::vector<ScoredLabel>& labels) {
  ConfusionMatrix m;
  for (const ScoredLabel& l : labels) {
    if (l.positive) (l.accepted ? m.tp : m.fn)++;
    else (l.accepted ? m.fp : m.tn)++;
  }
  return m;
}

namespace {

// Sorts by score, high first; labels with equal scores are taken as one threshold step.
template <typename Emit>
void SweepThreshold(std::vector<ScoredLabel> labels, Emit emit) {
  std::stable_sort(labels.begin(), labels.end(),
                   [](const ScoredLabel& a, const ScoredLabel& b) { return a.score > b.score; });
  long tp = 0, fp = 0;
  for (std::size_t i = 0; i < labels.size();) {
    std::size_t j = i;
    while (j < labels.size() && labels[j].score == labels[i].score) {
      (labels[j].positive ? tp : fp)++;
      ++j;
    }
    emit(tp, fp);
    i = j;
  }
}

}  // namespace

std::vector<std::pair<double, double>> PrCurve(std::vector<ScoredLabel> labels) {
  const long positives = std::count_if(labels.begin(), labels.end(), [](auto& l) { return l.positive; });
  std::vector<std::pair<double, double>> curve;
  if (positives == 0) return curve;
  SweepThreshold(std::move(labels), [&](long tp, long fp) {
    curve.emplace_back(double(tp) / double(positives), double(tp) / double(tp + fp));
  });
  return curve;
}

std::vector<std::pair<double, double>> RocCurve(std::vector<ScoredLabel> labels) {
  const long positives = std::count_if(labels.begin(), labels.end(), [](auto& l) { return l.positive; });
  const long negatives = static_cast<long>(labels.size()) - positives;
  std::vector<std::pair<double, double>> curve{{0.0, 0.0}};
  if (positives == 0 || negatives == 0) return curve;
  SweepThreshold(std::move(labels), [&](long tp, long fp) {
    curve.emplace_back(double(fp) / double(negatives), double(tp) / double(positives));
  });
  return curve;
}

double AreaUnder(const std::vector<std::pair<double, double>>& curve) {
  double area = 0.0;
  for (std::size_t i = 1; i < curve.size(); ++i) {
    area += (curve[i].first - curve[i - 1].first) * (curve[i].second + curve[i - 1].second) / 2;
  }
  return area;
}

const RackModel* FindRack(const std::vector<RackModel>& racks, const std::string& name) {
  for (const RackModel& r : racks) {
    if (r.name == name) return &r;
  }
  return nullptr;
}

ScanMatch MatchScan(const std::vector<TruthRack>& truth, const std::vector<bool>& counts_for_recall,
                    const std::vector<Detection>& detections, const std::vector<RackModel>& racks,
                    const MatchConfig& config) {
  struct Option {
    double distance;
    int truth, detection;
  };
  std::vector<Option> options;
  for (int t = 0; t < static_cast<int>(truth.size()); ++t) {
    const RackModel* rack = FindRack(racks, truth[t].rack);
    const double period = rack ? rack->YawPeriod() : 2 * kPi;
    for (int d = 0; d < static_cast<int>(detections.size()); ++d) {
      if (detections[d].rack != truth[t].rack) continue;
      const Pose2& a = detections[d].T_sensor_rack;
      const Pose2& b = truth[t].T_sensor_rack;
      const double dist = std::hypot(a.x - b.x, a.y - b.y);
      if (dist > config.max_position_error) continue;
      if (std::abs(AngleDiff(a.yaw, b.yaw, period)) > config.max_yaw_error) continue;
      options.push_back({dist, t, d});
    }
  }
  std::stable_sort(options.begin(), options.end(),
                   [](const Option& x, const Option& y) { return x.distance < y.distance; });
  std::vector<bool> truth_used(truth.size(), false), det_used(detections.size(), false);
  ScanMatch out;
  for (const Option& o : options) {
    if (truth_used[o.truth] || det_used[o.detection]) continue;
    truth_used[o.truth] = det_used[o.detection] = true;
    const RackModel* rack = FindRack(racks, truth[o.truth].rack);
    const Pose2& a = detections[o.detection].T_sensor_rack;
    const Pose2& b = truth[o.truth].T_sensor_rack;
    out.matched.push_back({o.truth, o.detection, a.x - b.x, a.y - b.y,
                           AngleDiff(a.yaw, b.yaw, rack ? rack->YawPeriod() : 2 * kPi)});
  }
  for (int t = 0; t < static_cast<int>(truth.size()); ++t) {
    if (truth_used[t]) continue;
    const bool counts = t < static_cast<int>(counts_for_recall.size()) && counts_for_recall[t];
    (counts ? out.missed_truth : out.ignored_truth).push_back(t);
  }
  for (int d = 0; d < static_cast<int>(detections.size()); ++d) {
    if (!det_used[d]) out.false_detections.push_back(d);
  }
  return out;
}

}  // namespace rackdet
