#include "rackdet/train/cascade_trainer.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <random>
#include <sstream>
#include <stdexcept>
#include <vector>

#include "rackdet/core/thread_pool.h"
#include "rackdet/formats/cascade_io.h"
#include "support/synthetic_windows.h"

namespace rackdet {
namespace {

std::vector<Window> Positives(std::uint64_t seed, int n) {
  std::mt19937_64 rng(seed);
  std::vector<Window> out;
  for (int i = 0; i < n; ++i) out.push_back(testing::RackWindow(rng));
  return out;
}

/// An endless source of synthetic negatives (tables, walls, clutter, off-pose racks).
NegativeSource Negatives(std::uint64_t seed) {
  auto rng = std::make_shared<std::mt19937_64>(seed);
  auto kind = std::make_shared<int>(0);
  return [rng, kind](Window* out) {
    *out = testing::NegativeWindow(*rng, (*kind)++);
    return true;
  };
}

CascadeTrainerConfig SmallConfig() {
  CascadeTrainerConfig c;
  c.max_stages = 8;
  c.negatives_per_stage = 500;
  c.features_per_round = 300;
  c.max_weak_per_stage = 30;
  c.max_negative_draws_per_stage = 40000;
  c.target_false_alarm = 1e-2;
  c.seed = 1234;
  c.rack = "synthetic";
  return c;
}

std::string Serialize(const HaarCascade& c) {
  std::ostringstream os;
  WriteHaarCascade(os, c);
  return os.str();
}

TEST(CascadeTrainerTest, ReachesStageTargetsAndGeneralizes) {
  const std::vector<Window> train_pos = Positives(100, 500);
  const CascadeTrainerConfig config = SmallConfig();
  ThreadPool pool(2);
  const CascadeTrainingResult r = TrainCascade(train_pos, Negatives(200), config, &pool);
  std::printf("stop: %s; stages %d, weak %d\n", r.stop_reason.c_str(), r.cascade.stage_count(), r.cascade.weak_count());
  ASSERT_GE(r.cascade.stage_count(), 3);
  for (const StageReport& s : r.stages) {
    std::printf("stage %d: weak %d pos %d neg %d (drawn %ld, input FA %.4f) hit %.4f FA %.3f\n", s.stage, s.weak_count,
                s.positives, s.negatives, s.negatives_drawn, s.input_false_alarm, s.hit_rate, s.false_alarm);
    EXPECT_GE(s.hit_rate, config.stage_hit_rate) << "stage " << s.stage;
    if (s.weak_count < config.max_weak_per_stage) {
      EXPECT_LE(s.false_alarm, config.stage_false_alarm) << "stage " << s.stage;
    }
  }
  // On its own training data the cascade keeps at least the product of the stage targets.
  const CascadeRates train = MeasureRates(r.cascade, train_pos, {});
  double expected_hit = 1.0;
  for (int s = 0; s < r.cascade.stage_count(); ++s) expected_hit *= config.stage_hit_rate;
  EXPECT_GE(train.hit_rate(), expected_hit - 1e-12);

  // Held-out synthetic data from other seeds.
  std::vector<Window> test_neg;
  NegativeSource neg = Negatives(300);
  for (int i = 0; i < 2000; ++i) {
    Window w;
    neg(&w);
    test_neg.push_back(w);
  }
  const CascadeRates held_out = MeasureRates(r.cascade, Positives(400, 500), test_neg);
  std::printf("held-out: hit rate %.4f (expected >= 0.93), false alarm %.4f (expected <= 0.03)\n",
              held_out.hit_rate(), held_out.false_alarm());
  EXPECT_GE(held_out.hit_rate(), 0.93);
  EXPECT_LE(held_out.false_alarm(), 0.03);
}

TEST(CascadeTrainerTest, DeterministicForSeedAndThreadCount) {
  const std::vector<Window> pos = Positives(101, 200);
  CascadeTrainerConfig config = SmallConfig();
  config.max_stages = 3;
  config.negatives_per_stage = 300;
  config.features_per_round = 200;
  ThreadPool one(1), two(2);
  const std::string a = Serialize(TrainCascade(pos, Negatives(201), config, &one).cascade);
  const std::string b = Serialize(TrainCascade(pos, Negatives(201), config, &two).cascade);
  const std::string c = Serialize(TrainCascade(pos, Negatives(201), config, nullptr).cascade);
  EXPECT_EQ(a, b) << "1 thread vs 2 threads";
  EXPECT_EQ(a, c) << "1 thread vs no pool";
  config.seed = 99;
  const std::string d = Serialize(TrainCascade(pos, Negatives(201), config, &one).cascade);
  EXPECT_NE(a, d) << "another seed should draw other features";
}

TEST(CascadeTrainerTest, StopsWhenTheSourceRunsDry) {
  const std::vector<Window> pos = Positives(102, 100);
  CascadeTrainerConfig config = SmallConfig();
  config.negatives_per_stage = 100;
  int left = 150;  // enough for stage 0, not for stage 1 after half are rejected
  std::mt19937_64 rng(5);
  int kind = 0;
  NegativeSource finite = [&](Window* out) {
    if (left-- <= 0) return false;
    *out = testing::NegativeWindow(rng, kind++);
    return true;
  };
  config.min_negatives_per_stage = 60;
  const CascadeTrainingResult r = TrainCascade(pos, finite, config);
  EXPECT_EQ(r.cascade.stage_count(), 1);
  EXPECT_NE(r.stop_reason.find("source exhausted"), std::string::npos) << r.stop_reason;
}

TEST(CascadeTrainerTest, StopsAtTheStageLimit) {
  CascadeTrainerConfig config = SmallConfig();
  config.max_stages = 2;
  config.negatives_per_stage = 200;
  const CascadeTrainingResult r = TrainCascade(Positives(103, 100), Negatives(203), config);
  EXPECT_EQ(r.cascade.stage_count(), 2);
  EXPECT_EQ(r.stop_reason, "stage limit reached");
  EXPECT_EQ(r.cascade.rack(), "synthetic");
}

TEST(CascadeTrainerTest, RejectsBadInput) {
  CascadeTrainerConfig config = SmallConfig();
  EXPECT_THROW(TrainCascade({}, Negatives(1), config), std::invalid_argument);
  config.stage_false_alarm = 1.0;
  EXPECT_THROW(TrainCascade(Positives(1, 5), Negatives(1), config), std::invalid_argument);
  config = SmallConfig();
  config.max_stages = 0;
  EXPECT_THROW(TrainCascade(Positives(1, 5), Negatives(1), config), std::invalid_argument);
}

}  // namespace
}  // namespace rackdet
