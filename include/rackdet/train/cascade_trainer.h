// Training the 2nd classifier's cascade (paper II.B.2, Fig. 3; Viola-Jones with Gentle
// AdaBoost): stage after stage, each on the positives that still pass and on negatives
// bootstrapped from a source so that stage k only sees negatives that pass stages 0..k-1.
// Pure computation: the windows come from the caller.
//
// Boosting (Gentle AdaBoost, Friedman et al. 2000): weights start at 1/(2P) per positive
// and 1/(2N) per negative; each round fits, among `features_per_round` features drawn at
// random (with replacement) from all 141 796, the regression stump with the least weighted
// squared error (outputs: the weighted mean label on each side of the threshold), adds it
// to the stage and reweights w *= exp(-y f(x)). After each round the stage threshold is
// set to the largest value that keeps >= stage_hit_rate of the stage's positives; the
// stage is done when its false-alarm rate on its negatives is <= stage_false_alarm or it
// has max_weak_per_stage stumps.
//
// Determinism: one std::mt19937_64 seeded with `seed` draws every feature subset; results
// are identical for any thread count (each feature is scored in its own slot, ties go to
// the lowest draw). The negative source is called from the calling thread only, in order.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "rackdet/detect/haar_cascade.h"

namespace rackdet {

class ThreadPool;

struct CascadeTrainerConfig {
  int max_stages = 16;
  double stage_hit_rate = 0.995;     ///< per stage, on the stage's training positives
  double stage_false_alarm = 0.5;    ///< per stage, on the stage's training negatives
  double target_false_alarm = 1e-4;  ///< overall: stop once mined negatives pass this rarely
  int max_weak_per_stage = 60;
  int features_per_round = 1500;     ///< random feature subsample per boosting round
  int negatives_per_stage = 10000;
  /// Draws from the negative source per stage before giving up on filling it; the stage
  /// then trains on what was found if at least min_negatives_per_stage.
  long max_negative_draws_per_stage = 5000000;
  int min_negatives_per_stage = 50;
  std::uint64_t seed = 1000;
  double resolution = 0.0528;  ///< [m/cell] stored in the cascade
  std::string rack;            ///< stored in the cascade
};

/// Produces the next candidate negative window into *out; returns false when exhausted.
using NegativeSource = std::function<bool(Window* out)>;

struct StageReport {
  int stage = 0;
  int weak_count = 0;
  int positives = 0;            ///< positives the stage trained on (those passing 0..k-1)
  int negatives = 0;            ///< negatives the stage trained on
  long negatives_drawn = 0;     ///< draws from the source to find them
  /// negatives / negatives_drawn: the false-alarm rate of stages 0..k-1 on the source.
  double input_false_alarm = 1.0;
  double hit_rate = 0.0;        ///< of this stage on its positives
  double false_alarm = 0.0;     ///< of this stage on its negatives
  double threshold = 0.0;
  double seconds = 0.0;         ///< wall time of mining and boosting this stage (diagnostic only)
};

struct CascadeTrainingResult {
  HaarCascade cascade;
  std::vector<StageReport> stages;
  std::string stop_reason;
  /// Overall training estimates: the product of the stages' hit rates and false alarms.
  double hit_rate = 1.0;
  double false_alarm = 1.0;
};

/// Trains a cascade. Throws std::invalid_argument for an empty positive set or bad config.
/// `on_stage`, if given, is called after each stage (progress printing).
CascadeTrainingResult TrainCascade(const std::vector<Window>& positives, const NegativeSource& negatives,
                                   const CascadeTrainerConfig& config, ThreadPool* pool = nullptr,
                                   const std::function<void(const StageReport&)>& on_stage = {});

/// Rates of a cascade on labelled windows.
struct CascadeRates {
  int positives = 0, negatives = 0;
  int true_positives = 0, false_positives = 0;
  double hit_rate() const { return positives ? static_cast<double>(true_positives) / positives : 0.0; }
  double false_alarm() const { return negatives ? static_cast<double>(false_positives) / negatives : 0.0; }
};
CascadeRates MeasureRates(const HaarCascade& cascade, const std::vector<Window>& positives,
                          const std::vector<Window>& negatives);

}  // namespace rackdet
