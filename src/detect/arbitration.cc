#include "rackdet/detect/arbitration.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <memory>

namespace rackdet {
namespace {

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

// std::stable_sort's order without its temporary buffer (which it allocates on every
// call): insertion sort, stable, for the few hypotheses of a scan.
template <typename T, typename Less>
void StableSortInPlace(std::vector<T>& v, Less less) {
  for (std::size_t i = 1; i < v.size(); ++i) {
    T x = v[i];
    std::size_t j = i;
    for (; j > 0 && less(x, v[j - 1]); --j) v[j] = v[j - 1];
    v[j] = x;
  }
}

}  // namespace

namespace internal {

// Arbitrate's working memory (ArbitrationScratch). `excludes` is n x n, row-major.
struct ArbitrationBuffers {
  std::vector<int> order, reps, rep_of, remaining, conflicts, counted, kept_hypotheses;
  std::vector<char> excludes, kept, seen, choice;
  std::vector<ExplainKey> keys;
  std::vector<std::size_t> group, by_evidence;
};

}  // namespace internal

namespace {

using Buffers = internal::ArbitrationBuffers;

// The members of `b.group` (indices into the representatives, n of them) to keep, into
// b.choice: the consistent subset (no two excluding each other) with the best summed key,
// exhaustively for small groups, else greedily, best key first.
void SolveGroup(std::size_t n, Buffers& b) {
  const std::vector<std::size_t>& group = b.group;
  const auto excludes = [&](std::size_t x, std::size_t y) { return b.excludes[x * n + y] != 0; };
  const std::vector<ExplainKey>& keys = b.keys;
  std::vector<char>& choice = b.choice;
  choice.assign(group.size(), 0);
  constexpr std::size_t kExhaustive = 16;  // groups are 2-4 hypotheses in practice
  if (group.size() <= kExhaustive) {
    ExplainKey best;
    std::uint32_t best_mask = 0;
    for (std::uint32_t mask = 1; mask < (1u << group.size()); ++mask) {
      ExplainKey key{0, 0, 0.0};
      bool consistent = true;
      for (std::size_t a = 0; a < group.size() && consistent; ++a) {
        if (!(mask >> a & 1u)) continue;
        for (std::size_t c = a + 1; c < group.size(); ++c) {
          if ((mask >> c & 1u) && excludes(group[a], group[c])) consistent = false;
        }
        const ExplainKey& member = keys[group[a]];
        key.present += member.present;
        key.flush += member.flush;
        key.fit += member.fit;
      }
      if (consistent && key > best) best = key, best_mask = mask;
    }
    for (std::size_t a = 0; a < group.size(); ++a) choice[a] = (best_mask >> a & 1u) ? 1 : 0;
    return;
  }
  std::vector<std::size_t>& by_evidence = b.by_evidence;
  by_evidence.resize(group.size());
  for (std::size_t a = 0; a < group.size(); ++a) by_evidence[a] = a;
  StableSortInPlace(by_evidence,
                    [&](std::size_t x, std::size_t y) { return keys[group[x]] > keys[group[y]]; });
  for (const std::size_t a : by_evidence) {
    bool free = true;
    for (std::size_t c = 0; c < group.size(); ++c)
      free = free && !(choice[c] && excludes(group[a], group[c]));
    choice[a] = free;
  }
}

// Which of the n representatives survive, into b.kept: each connected component of the
// exclusion graph is solved alone.
void KeptRepresentatives(std::size_t n, Buffers& b) {
  b.kept.assign(n, 1);
  b.seen.assign(n, 0);
  std::vector<std::size_t>& group = b.group;
  for (std::size_t start = 0; start < n; ++start) {
    if (b.seen[start]) continue;
    group.clear();
    group.push_back(start);
    b.seen[start] = 1;
    for (std::size_t g = 0; g < group.size(); ++g) {
      for (std::size_t o = 0; o < n; ++o) {
        if (!b.seen[o] && b.excludes[group[g] * n + o]) b.seen[o] = 1, group.push_back(o);
      }
    }
    if (group.size() == 1) continue;
    std::sort(group.begin(), group.end());
    SolveGroup(n, b);
    for (std::size_t a = 0; a < group.size(); ++a) b.kept[group[a]] = b.choice[a];
  }
}

// Step 1 of Arbitrate. `b.order` holds the ok hypotheses in ROI order; those excluded are
// removed from it and marked explained away.
void ExcludeCoincidentRacks(Hypothesis* h, const DetectorConfig& config, Buffers& b) {
  const auto at = [h](int i) -> Hypothesis& { return h[i]; };
  std::vector<int>& order = b.order;
  // One hypothesis per rack: the first ROI (in ROI order) of each duplicate group.
  std::vector<int>& reps = b.reps;
  std::vector<int>& rep_of = b.rep_of;
  reps.clear();
  rep_of.clear();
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
  b.excludes.assign(n * n, 0);
  b.keys.clear();
  for (std::size_t a = 0; a < n; ++a) {
    b.keys.push_back(KeyOf(at(reps[a]), config));
    for (std::size_t c = a + 1; c < n; ++c) {
      b.excludes[a * n + c] = b.excludes[c * n + a] =
          LegsCoincide(at(reps[a]).legs, at(reps[c]).legs, config);
    }
  }
  KeptRepresentatives(n, b);
  std::vector<int>& remaining = b.remaining;
  remaining.clear();
  for (std::size_t k = 0; k < order.size(); ++k) {
    if (b.kept[static_cast<std::size_t>(rep_of[k])])
      remaining.push_back(order[k]);
    else
      at(order[k]).outcome.verdict = RoiVerdict::kExplainedAway;
  }
  order.swap(remaining);
}

// Step 2: per hypothesis (count of them), the racks it shares a leg with, into
// b.conflicts. Several ROIs on one rack are one conflict.
void CountConflicts(const Hypothesis* h, int count, const DetectorConfig& config, Buffers& b) {
  const auto at = [h](int i) -> const Hypothesis& { return h[i]; };
  b.conflicts.assign(static_cast<std::size_t>(count), 0);
  std::vector<int>& counted = b.counted;
  for (const int i : b.order) {
    counted.clear();
    for (const int j : b.order) {
      if (i == j || CentreDistance(at(i), at(j)) < config.duplicate_radius ||
          !ShareLeg(at(i).legs, at(j).legs, config)) {
        continue;
      }
      bool same_rack = false;
      for (const int c : counted)
        same_rack = same_rack || CentreDistance(at(c), at(j)) < config.duplicate_radius;
      if (!same_rack) counted.push_back(j);
    }
    b.conflicts[static_cast<std::size_t>(i)] = static_cast<int>(counted.size());
  }
}

}  // namespace

double CanonicalYaw(double yaw, double period, const std::optional<double>& prior) {
  if (prior) return *prior + AngleDiff(yaw, *prior, period);
  // (-period/2, period/2]; for an asymmetric rack that is WrapAngle's (-pi, pi].
  return AngleDiff(yaw, 0.0, period);
}

ArbitrationScratch::ArbitrationScratch()
    : impl_(std::make_unique<internal::ArbitrationBuffers>()) {}
ArbitrationScratch::~ArbitrationScratch() = default;
ArbitrationScratch::ArbitrationScratch(ArbitrationScratch&&) noexcept = default;
ArbitrationScratch& ArbitrationScratch::operator=(ArbitrationScratch&&) noexcept = default;

internal::ArbitrationBuffers& ArbitrationScratch::buffers() {
  if (impl_ == nullptr) impl_ = std::make_unique<internal::ArbitrationBuffers>();  // moved from
  return *impl_;
}

std::vector<Detection> Arbitrate(std::vector<Hypothesis>& h, const DetectorConfig& config,
                                 const std::vector<double>& yaw_period_by_rack,
                                 const std::optional<double>& prior_yaw) {
  std::vector<Detection> detections;
  ArbitrationScratch scratch;
  Arbitrate(h.data(), static_cast<int>(h.size()), config, yaw_period_by_rack, prior_yaw,
            &detections, &scratch);
  return detections;
}

void ArbitrationScratch::Reserve(std::size_t bound) {
  internal::ArbitrationBuffers& b = buffers();
  for (std::vector<int>* v :
       {&b.order, &b.reps, &b.rep_of, &b.remaining, &b.conflicts, &b.counted, &b.kept_hypotheses}) {
    v->reserve(bound);
  }
  for (std::vector<char>* v : {&b.kept, &b.seen, &b.choice}) v->reserve(bound);
  b.excludes.reserve(bound * bound);
  b.keys.reserve(bound);
  b.group.reserve(bound);
  b.by_evidence.reserve(bound);
}

void Arbitrate(Hypothesis* h, int count, const DetectorConfig& config,
               const std::vector<double>& yaw_period_by_rack,
               const std::optional<double>& prior_yaw, std::vector<Detection>* detections,
               ArbitrationScratch* scratch) {
  scratch->Reserve(static_cast<std::size_t>(std::max(0, count)));
  Buffers& b = scratch->buffers();
  std::vector<int>& order = b.order;
  order.clear();
  for (int i = 0; i < count; ++i) {
    if (h[i].ok) order.push_back(i);
  }
  ExcludeCoincidentRacks(h, config, b);
  CountConflicts(h, count, config, b);
  const auto conflicts_of = [&](int i) { return b.conflicts[static_cast<std::size_t>(i)]; };
  const auto at = [h](int i) -> Hypothesis& { return h[i]; };
  StableSortInPlace(order, [&](int x, int y) {
    const Hypothesis &ha = at(x), &hb = at(y);
    if (conflicts_of(x) != conflicts_of(y)) return conflicts_of(x) < conflicts_of(y);
    if (ha.evidence.flush != hb.evidence.flush) return ha.evidence.flush < hb.evidence.flush;
    if (ha.evidence.present != hb.evidence.present)
      return ha.evidence.present > hb.evidence.present;
    if (ha.refined.score != hb.refined.score) return ha.refined.score > hb.refined.score;
    return ha.refined.fit_error < hb.refined.fit_error;
  });
  // Written element by element, so that a reused vector's strings keep their buffers.
  std::size_t reported = 0;
  std::vector<int>& kept = b.kept_hypotheses;
  kept.clear();
  for (const int i : order) {
    const Pose2& pose = at(i).refined.T_sensor_rack;
    bool duplicate = false;
    for (std::size_t k = 0; k < reported; ++k) {
      const Pose2& other = (*detections)[k].T_sensor_rack;
      if (std::hypot(other.x - pose.x, other.y - pose.y) < config.duplicate_radius) {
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
    if (reported < detections->size())
      (*detections)[reported] = at(i).refined;
    else
      detections->push_back(at(i).refined);
    Detection& d = (*detections)[reported++];
    const double period = yaw_period_by_rack[static_cast<std::size_t>(at(i).outcome.rack_index)];
    d.T_sensor_rack.yaw = CanonicalYaw(d.T_sensor_rack.yaw, period, prior_yaw);
  }
  detections->resize(reported);
}

}  // namespace rackdet
