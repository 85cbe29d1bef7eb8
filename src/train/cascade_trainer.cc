#include "rackdet/train/cascade_trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>
#include <stdexcept>

#include "rackdet/core/thread_pool.h"

namespace rackdet {
namespace {

constexpr int kCellsII = kIntegralCols * kIntegralRows;

/// The integral images of a stage's samples, stored cell-major (ii[cell][sample]) so one
/// feature streams over all samples with a few sequential reads. int16 suffices: a sum is
/// at most 525.
struct SampleSet {
  int n = 0;
  std::vector<std::int16_t> ii;  // kCellsII * n
  std::vector<double> y;         // +1 positive, -1 negative

  void Build(const std::vector<IntegralImage>& pos, const std::vector<IntegralImage>& neg) {
    n = static_cast<int>(pos.size() + neg.size());
    ii.assign(static_cast<std::size_t>(kCellsII) * n, 0);
    y.assign(static_cast<std::size_t>(n), -1.0);
    for (int s = 0; s < n; ++s) {
      const bool is_pos = s < static_cast<int>(pos.size());
      const IntegralImage& im = is_pos ? pos[static_cast<std::size_t>(s)] : neg[static_cast<std::size_t>(s) - pos.size()];
      if (is_pos) y[static_cast<std::size_t>(s)] = 1.0;
      for (int c = 0; c < kCellsII; ++c) {
        ii[static_cast<std::size_t>(c) * n + s] = static_cast<std::int16_t>(im.sum[static_cast<std::size_t>(c)]);
      }
    }
  }

  void Values(const FeatureTaps& t, std::int32_t* out) const {
    std::fill(out, out + n, 0);
    for (int k = 0; k < t.count; ++k) {
      const std::int16_t* col = ii.data() + static_cast<std::size_t>(t.offset[static_cast<std::size_t>(k)]) * n;
      const std::int32_t w = t.weight[static_cast<std::size_t>(k)];
      for (int s = 0; s < n; ++s) out[s] += w * col[s];
    }
  }
};

struct StumpFit {
  double score = -std::numeric_limits<double>::infinity();  // S_L^2/W_L + S_R^2/W_R
  std::int32_t threshold = 0;
  double left = 0.0, right = 0.0;
};

/// Gentle AdaBoost's least-squares stump on one feature's values, by a weighted histogram
/// over the (integer) values. `wp`, `wn` are scratch.
StumpFit FitStump(const std::int32_t* values, const std::vector<double>& weights, const std::vector<double>& y,
                  std::vector<double>* wp, std::vector<double>* wn) {
  const int n = static_cast<int>(y.size());
  std::int32_t vmin = values[0], vmax = values[0];
  for (int s = 1; s < n; ++s) {
    vmin = std::min(vmin, values[s]);
    vmax = std::max(vmax, values[s]);
  }
  StumpFit fit;
  if (vmin == vmax) return fit;
  const std::size_t bins = static_cast<std::size_t>(vmax - vmin) + 1;
  wp->assign(bins, 0.0);
  wn->assign(bins, 0.0);
  double tp = 0.0, tn = 0.0;
  for (int s = 0; s < n; ++s) {
    const std::size_t b = static_cast<std::size_t>(values[s] - vmin);
    if (y[static_cast<std::size_t>(s)] > 0.0) {
      (*wp)[b] += weights[static_cast<std::size_t>(s)];
    } else {
      (*wn)[b] += weights[static_cast<std::size_t>(s)];
    }
  }
  for (std::size_t b = 0; b < bins; ++b) {
    tp += (*wp)[b];
    tn += (*wn)[b];
  }
  constexpr double kEps = 1e-300;
  double lp = 0.0, ln = 0.0;
  std::int32_t prev = vmin;  // the highest occupied value on the left
  for (std::size_t b = 0; b < bins; ++b) {
    const bool occupied = (*wp)[b] > 0.0 || (*wn)[b] > 0.0;
    const std::int32_t v = vmin + static_cast<std::int32_t>(b);
    if (occupied && b > 0) {
      // Split "value < v": everything left has value <= prev.
      const double wl = lp + ln, wr = (tp - lp) + (tn - ln);
      if (wl > kEps && wr > kEps) {
        const double sl = lp - ln, sr = (tp - lp) - (tn - ln);
        const double score = sl * sl / wl + sr * sr / wr;
        if (score > fit.score) {
          fit.score = score;
          // Any threshold in (prev, v] splits the same way; take the middle of the gap.
          fit.threshold = prev + (v - prev + 1) / 2;
          fit.left = sl / wl;
          fit.right = sr / wr;
        }
      }
    }
    lp += (*wp)[b];
    ln += (*wn)[b];
    if (occupied) prev = v;
  }
  return fit;
}

double Seconds(std::chrono::steady_clock::time_point since) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

void ValidateConfig(const CascadeTrainerConfig& c) {
  auto fail = [](const std::string& what) { throw std::invalid_argument("cascade trainer: " + what); };
  if (c.max_stages < 1) fail("max_stages must be >= 1");
  if (!(c.stage_hit_rate > 0.0 && c.stage_hit_rate <= 1.0)) fail("stage_hit_rate must be in (0, 1]");
  if (!(c.stage_false_alarm > 0.0 && c.stage_false_alarm < 1.0)) fail("stage_false_alarm must be in (0, 1)");
  if (!(c.target_false_alarm >= 0.0 && c.target_false_alarm < 1.0)) fail("target_false_alarm must be in [0, 1)");
  if (c.max_weak_per_stage < 1) fail("max_weak_per_stage must be >= 1");
  if (c.features_per_round < 1) fail("features_per_round must be >= 1");
  if (c.negatives_per_stage < 1) fail("negatives_per_stage must be >= 1");
  if (c.min_negatives_per_stage < 1) fail("min_negatives_per_stage must be >= 1");
  if (!(c.resolution > 0.0)) fail("resolution must be > 0");
}

}  // namespace

CascadeTrainingResult TrainCascade(const std::vector<Window>& positives, const NegativeSource& negatives,
                                   const CascadeTrainerConfig& config, ThreadPool* pool,
                                   const std::function<void(const StageReport&)>& on_stage) {
  ValidateConfig(config);
  if (positives.empty()) throw std::invalid_argument("cascade trainer: no positive windows");

  const std::vector<HaarFeature> features = EnumerateHaarFeatures();
  const std::uint64_t n_features = features.size();
  std::mt19937_64 rng(config.seed);

  std::vector<IntegralImage> pos_all;
  pos_all.reserve(positives.size());
  for (const Window& w : positives) pos_all.push_back(ComputeIntegralImage(w));

  CascadeTrainingResult result;
  std::vector<CascadeStage> stages;
  bool source_exhausted = false;

  for (int k = 0; k < config.max_stages; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    const HaarCascade current(stages, config.resolution, config.rack);
    StageReport report;
    report.stage = k;

    // Positives that survive stages 0..k-1.
    std::vector<IntegralImage> pos;
    for (const IntegralImage& ii : pos_all) {
      if (current.Evaluate(ii).accepted) pos.push_back(ii);
    }
    // Bootstrapped negatives: only those the cascade so far still accepts.
    std::vector<IntegralImage> neg;
    Window w;
    long drawn = 0;
    while (static_cast<int>(neg.size()) < config.negatives_per_stage && drawn < config.max_negative_draws_per_stage) {
      if (!negatives(&w)) {
        source_exhausted = true;
        break;
      }
      ++drawn;
      const IntegralImage ii = ComputeIntegralImage(w);
      if (current.Evaluate(ii).accepted) neg.push_back(ii);
    }
    report.positives = static_cast<int>(pos.size());
    report.negatives = static_cast<int>(neg.size());
    report.negatives_drawn = drawn;
    report.input_false_alarm = drawn ? static_cast<double>(neg.size()) / static_cast<double>(drawn) : 0.0;

    if (pos.empty()) {
      result.stop_reason = "no positives left";
      break;
    }
    if (k > 0 && report.input_false_alarm <= config.target_false_alarm) {
      result.stop_reason = "target false alarm reached (" + std::to_string(report.input_false_alarm) + " of mined negatives pass)";
      break;
    }
    if (static_cast<int>(neg.size()) < config.min_negatives_per_stage) {
      result.stop_reason = "too few negatives pass the cascade (" + std::to_string(neg.size()) + " of " +
                           std::to_string(drawn) + " drawn" + (source_exhausted ? ", source exhausted)" : ")");
      break;
    }

    SampleSet set;
    set.Build(pos, neg);
    const int n = set.n;
    const int n_pos = static_cast<int>(pos.size());
    std::vector<double> weights(static_cast<std::size_t>(n));
    for (int s = 0; s < n; ++s) weights[static_cast<std::size_t>(s)] = s < n_pos ? 0.5 / n_pos : 0.5 / (n - n_pos);
    std::vector<double> sums(static_cast<std::size_t>(n), 0.0);
    std::vector<std::int32_t> values(static_cast<std::size_t>(n));

    CascadeStage stage;
    const int chunks = pool ? std::max(1, pool->size()) : 1;
    std::vector<std::size_t> draw(static_cast<std::size_t>(config.features_per_round));
    std::vector<StumpFit> fits(draw.size());
    // Hit rate is met by the threshold; the positive with this rank sets it.
    const int reject_rank = static_cast<int>(std::floor((1.0 - config.stage_hit_rate) * n_pos + 1e-9));
    std::vector<double> pos_sums(static_cast<std::size_t>(n_pos));

    while (static_cast<int>(stage.stumps.size()) < config.max_weak_per_stage) {
      for (auto& d : draw) d = static_cast<std::size_t>(rng() % n_features);
      auto score_chunk = [&](int c) {
        std::vector<std::int32_t> vals(static_cast<std::size_t>(n));
        std::vector<double> wp, wn;
        const std::size_t begin = draw.size() * static_cast<std::size_t>(c) / static_cast<std::size_t>(chunks);
        const std::size_t end = draw.size() * static_cast<std::size_t>(c + 1) / static_cast<std::size_t>(chunks);
        for (std::size_t i = begin; i < end; ++i) {
          set.Values(CompileFeature(features[draw[i]]), vals.data());
          fits[i] = FitStump(vals.data(), weights, set.y, &wp, &wn);
        }
      };
      if (pool && chunks > 1) {
        pool->ParallelFor(chunks, score_chunk);
      } else {
        score_chunk(0);
      }
      std::size_t best = 0;
      for (std::size_t i = 1; i < fits.size(); ++i) {
        if (fits[i].score > fits[best].score) best = i;
      }
      if (!std::isfinite(fits[best].score)) break;  // no feature separates anything
      const Stump stump{features[draw[best]], fits[best].threshold, fits[best].left, fits[best].right};
      stage.stumps.push_back(stump);

      set.Values(CompileFeature(stump.feature), values.data());
      double total = 0.0;
      for (int s = 0; s < n; ++s) {
        const std::size_t i = static_cast<std::size_t>(s);
        const double f = values[i] < stump.threshold ? stump.left : stump.right;
        sums[i] += f;
        weights[i] *= std::exp(-set.y[i] * f);
        total += weights[i];
      }
      for (double& wgt : weights) wgt /= total;

      std::copy(sums.begin(), sums.begin() + n_pos, pos_sums.begin());
      std::nth_element(pos_sums.begin(), pos_sums.begin() + reject_rank, pos_sums.end());
      stage.threshold = pos_sums[static_cast<std::size_t>(std::min(reject_rank, n_pos - 1))];
      int fp = 0;
      for (int s = n_pos; s < n; ++s) fp += sums[static_cast<std::size_t>(s)] >= stage.threshold;
      report.false_alarm = static_cast<double>(fp) / (n - n_pos);
      if (report.false_alarm <= config.stage_false_alarm) break;
    }
    if (stage.stumps.empty()) {
      result.stop_reason = "no feature separates the stage's samples";
      break;
    }
    int tp = 0;
    for (int s = 0; s < n_pos; ++s) tp += sums[static_cast<std::size_t>(s)] >= stage.threshold;
    report.hit_rate = static_cast<double>(tp) / n_pos;
    report.weak_count = static_cast<int>(stage.stumps.size());
    report.threshold = stage.threshold;
    report.seconds = Seconds(t0);
    stages.push_back(std::move(stage));
    result.stages.push_back(report);
    result.hit_rate *= report.hit_rate;
    result.false_alarm *= report.false_alarm;
    if (on_stage) on_stage(report);
  }
  if (result.stop_reason.empty()) result.stop_reason = "stage limit reached";
  result.cascade = HaarCascade(std::move(stages), config.resolution, config.rack);
  return result;
}

CascadeRates MeasureRates(const HaarCascade& cascade, const std::vector<Window>& positives,
                          const std::vector<Window>& negatives) {
  CascadeRates r;
  r.positives = static_cast<int>(positives.size());
  r.negatives = static_cast<int>(negatives.size());
  for (const Window& w : positives) r.true_positives += cascade.Classify(w);
  for (const Window& w : negatives) r.false_positives += cascade.Classify(w);
  return r;
}

}  // namespace rackdet
