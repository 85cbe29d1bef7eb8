#include "rackdet/detect/arbitration.h"

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace rackdet {
namespace {

using Matrix = std::vector<std::vector<char>>;

double CentreDistance(const Hypothesis& a, const Hypothesis& b) {
  const Pose2& ta = a.refined.T_sensor_rack;
  const Pose2& tb = b.refined.T_sensor_rack;
  return std::hypot(ta.x - tb.x, ta.y - tb.y);
}

// Two legs stand in one place: their centres closer than coincident_leg of their half
// sizes summed.
bool LegsCoincide(const LegDiscs& a, const LegDiscs& b, const DetectorConfig& config) {
  for (const LegDisc& la : a) {
    for (const LegDisc& lb : b) {
      if ((la.center - lb.center).norm() < config.coincident_leg * (la.half + lb.half)) return true;
    }
  }
  return false;
}

// Two legs are one: closer than their half sizes plus leg_clearance.
bool ShareLeg(const LegDiscs& a, const LegDiscs& b, const DetectorConfig& config) {
  for (const LegDisc& la : a) {
    for (const LegDisc& lb : b) {
      if ((la.center - lb.center).norm() < la.half + lb.half + config.leg_clearance) return true;
    }
  }
  return false;
}

// How well a hypothesis (or, summed, a set of them) explains the scan: more legs standing
// free, then fewer flush with a wall, then the smaller relative fit error.
struct ExplainKey {
  int present = -1, flush = 0;
  double fit = 0.0;
  bool operator>(const ExplainKey& o) const {
    if (present != o.present) return present > o.present;
    if (flush != o.flush) return flush < o.flush;
    return fit < o.fit;
  }
};

ExplainKey KeyOf(const Hypothesis& h, const DetectorConfig& config) {
  const Pose2& t = h.refined.T_sensor_rack;
  const double relative_fit =
      h.refined.fit_error /
      (config.max_fit_error + config.max_fit_error_per_m * std::hypot(t.x, t.y));
  return ExplainKey{h.evidence.present, h.evidence.flush, relative_fit};
}

// The members of `group` (indices into the representatives) to keep: the consistent subset
// (no two excluding each other) with the best summed key, exhaustively for small groups,
// else greedily, best key first.
std::vector<char> SolveGroup(const std::vector<std::size_t>& group, const Matrix& excludes,
                             const std::vector<ExplainKey>& keys) {
  std::vector<char> choice(group.size(), 0);
  constexpr std::size_t kExhaustive = 16;  // groups are 2-4 hypotheses in practice
  if (group.size() <= kExhaustive) {
    ExplainKey best;
    std::uint32_t best_mask = 0;
    for (std::uint32_t mask = 1; mask < (1u << group.size()); ++mask) {
      ExplainKey key{0, 0, 0.0};
      bool consistent = true;
      for (std::size_t a = 0; a < group.size() && consistent; ++a) {
        if (!(mask >> a & 1u)) continue;
        for (std::size_t b = a + 1; b < group.size(); ++b) {
          if ((mask >> b & 1u) && excludes[group[a]][group[b]]) consistent = false;
        }
        const ExplainKey& member = keys[group[a]];
        key.present += member.present;
        key.flush += member.flush;
        key.fit += member.fit;
      }
      if (consistent && key > best) best = key, best_mask = mask;
    }
    for (std::size_t a = 0; a < group.size(); ++a) choice[a] = (best_mask >> a & 1u) ? 1 : 0;
    return choice;
  }
  std::vector<std::size_t> by_evidence(group.size());
  for (std::size_t a = 0; a < group.size(); ++a) by_evidence[a] = a;
  std::stable_sort(by_evidence.begin(), by_evidence.end(),
                   [&](std::size_t a, std::size_t b) { return keys[group[a]] > keys[group[b]]; });
  for (const std::size_t a : by_evidence) {
    bool free = true;
    for (std::size_t b = 0; b < group.size(); ++b)
      free = free && !(choice[b] && excludes[group[a]][group[b]]);
    choice[a] = free;
  }
  return choice;
}

// Which representatives survive: each connected component of the exclusion graph is
// solved alone.
std::vector<char> KeptRepresentatives(const Matrix& excludes, const std::vector<ExplainKey>& keys) {
  const std::size_t n = excludes.size();
  std::vector<char> kept(n, 1), seen(n, 0);
  for (std::size_t start = 0; start < n; ++start) {
    if (seen[start]) continue;
    std::vector<std::size_t> group{start};
    seen[start] = 1;
    for (std::size_t g = 0; g < group.size(); ++g) {
      for (std::size_t o = 0; o < n; ++o) {
        if (!seen[o] && excludes[group[g]][o]) seen[o] = 1, group.push_back(o);
      }
    }
    if (group.size() == 1) continue;
    std::sort(group.begin(), group.end());
    const std::vector<char> choice = SolveGroup(group, excludes, keys);
    for (std::size_t a = 0; a < group.size(); ++a) kept[group[a]] = choice[a];
  }
  return kept;
}

// Step 1 of Arbitrate. `order` holds the ok hypotheses in ROI order; those excluded are
// removed from it and marked explained away.
void ExcludeCoincidentRacks(std::vector<int>& order, std::vector<Hypothesis>& h,
                            const DetectorConfig& config) {
  const auto at = [&h](int i) -> Hypothesis& { return h[static_cast<std::size_t>(i)]; };
  // One hypothesis per rack: the first ROI (in ROI order) of each duplicate group.
  std::vector<int> reps, rep_of;
  for (const int i : order) {
    int r = -1;
    for (std::size_t k = 0; k < reps.size() && r < 0; ++k) {
      if (CentreDistance(at(reps[k]), at(i)) < config.duplicate_radius) r = static_cast<int>(k);
    }
    if (r < 0) {
      r = static_cast<int>(reps.size());
      reps.push_back(i);
    }
    rep_of.push_back(r);
  }
  const std::size_t n = reps.size();
  Matrix excludes(n, std::vector<char>(n, 0));
  std::vector<ExplainKey> keys;
  for (std::size_t a = 0; a < n; ++a) {
    keys.push_back(KeyOf(at(reps[a]), config));
    for (std::size_t b = a + 1; b < n; ++b) {
      excludes[a][b] = excludes[b][a] = LegsCoincide(at(reps[a]).legs, at(reps[b]).legs, config);
    }
  }
  const std::vector<char> kept = KeptRepresentatives(excludes, keys);
  std::vector<int> remaining;
  for (std::size_t k = 0; k < order.size(); ++k) {
    if (kept[static_cast<std::size_t>(rep_of[k])])
      remaining.push_back(order[k]);
    else
      at(order[k]).outcome.verdict = RoiVerdict::kExplainedAway;
  }
  order.swap(remaining);
}

// Step 2: per hypothesis, the racks it shares a leg with. Several ROIs on one rack are
// one conflict.
std::vector<int> CountConflicts(const std::vector<int>& order, const std::vector<Hypothesis>& h,
                                const DetectorConfig& config) {
  const auto at = [&h](int i) -> const Hypothesis& { return h[static_cast<std::size_t>(i)]; };
  std::vector<int> conflicts(h.size(), 0);
  for (const int i : order) {
    std::vector<int> counted;
    for (const int j : order) {
      if (i == j || CentreDistance(at(i), at(j)) < config.duplicate_radius ||
          !ShareLeg(at(i).legs, at(j).legs, config)) {
        continue;
      }
      bool same_rack = false;
      for (const int c : counted)
        same_rack = same_rack || CentreDistance(at(c), at(j)) < config.duplicate_radius;
      if (!same_rack) counted.push_back(j);
    }
    conflicts[static_cast<std::size_t>(i)] = static_cast<int>(counted.size());
  }
  return conflicts;
}

}  // namespace

double CanonicalYaw(double yaw, double period, const std::optional<double>& prior) {
  if (prior) return *prior + AngleDiff(yaw, *prior, period);
  // (-period/2, period/2]; for an asymmetric rack that is WrapAngle's (-pi, pi].
  return AngleDiff(yaw, 0.0, period);
}

std::vector<Detection> Arbitrate(std::vector<Hypothesis>& h, const DetectorConfig& config,
                                 const std::vector<double>& yaw_period_by_rack,
                                 const std::optional<double>& prior_yaw) {
  std::vector<int> order;
  for (int i = 0; i < static_cast<int>(h.size()); ++i) {
    if (h[static_cast<std::size_t>(i)].ok) order.push_back(i);
  }
  ExcludeCoincidentRacks(order, h, config);
  const std::vector<int> conflicts = CountConflicts(order, h, config);
  const auto conflicts_of = [&](int i) { return conflicts[static_cast<std::size_t>(i)]; };
  const auto at = [&h](int i) -> Hypothesis& { return h[static_cast<std::size_t>(i)]; };
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    const Hypothesis &ha = at(a), &hb = at(b);
    if (conflicts_of(a) != conflicts_of(b)) return conflicts_of(a) < conflicts_of(b);
    if (ha.evidence.flush != hb.evidence.flush) return ha.evidence.flush < hb.evidence.flush;
    if (ha.evidence.present != hb.evidence.present)
      return ha.evidence.present > hb.evidence.present;
    if (ha.refined.score != hb.refined.score) return ha.refined.score > hb.refined.score;
    return ha.refined.fit_error < hb.refined.fit_error;
  });
  std::vector<Detection> detections;
  std::vector<int> kept;
  for (const int i : order) {
    Detection d = at(i).refined;
    bool duplicate = false;
    for (const Detection& k : detections) {
      if (std::hypot(k.T_sensor_rack.x - d.T_sensor_rack.x, k.T_sensor_rack.y - d.T_sensor_rack.y) <
          config.duplicate_radius) {
        duplicate = true;
        break;
      }
    }
    bool explained_away = false;
    for (const int k : kept) {
      if ((conflicts_of(k) < conflicts_of(i) || at(k).evidence.flush < at(i).evidence.flush) &&
          ShareLeg(at(i).legs, at(k).legs, config)) {
        explained_away = true;
      }
    }
    if (duplicate || explained_away) {
      at(i).outcome.verdict = duplicate ? RoiVerdict::kDuplicate : RoiVerdict::kExplainedAway;
      continue;
    }
    kept.push_back(i);
    const double period = yaw_period_by_rack[static_cast<std::size_t>(at(i).outcome.rack_index)];
    d.T_sensor_rack.yaw = CanonicalYaw(d.T_sensor_rack.yaw, period, prior_yaw);
    detections.push_back(d);
  }
  return detections;
}

}  // namespace rackdet
