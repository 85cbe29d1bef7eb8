#include "rackdet/detect/roi_merge.h"

#include <algorithm>
#include <random>

#include <gtest/gtest.h>

namespace rackdet {
namespace {

Candidate Make(double x, double y, double yaw, double score, int heading = 0, int rack = 0) {
  Candidate c;
  c.T_sensor_rack = Pose2(x, y, yaw);
  c.score = score;
  c.heading_index = heading;
  c.rack_index = rack;
  c.col = static_cast<int>(std::lround(x / 0.0528));
  c.row = static_cast<int>(std::lround(y / 0.0528));
  return c;
}

TEST(RoiMerge, EmptyGivesEmpty) { EXPECT_TRUE(MergeCandidates({}, RoiMergeConfig{}, kPi).empty()); }

TEST(RoiMerge, DuplicatesMergeIntoTheBest) {
  // One rack seen as a blob of shifted copies in neighbouring headings.
  std::vector<Candidate> c = {Make(1.00, 2.00, 0.50, 3.4, 10), Make(1.05, 2.00, 0.53, 4.2, 11),
                              Make(0.95, 1.95, 0.47, 3.9, 9), Make(1.00, 2.05, 0.57, 3.1, 12)};
  const auto rois = MergeCandidates(c, RoiMergeConfig{}, kPi);
  ASSERT_EQ(rois.size(), 1u);
  EXPECT_DOUBLE_EQ(rois[0].score, 4.2);
  EXPECT_DOUBLE_EQ(rois[0].T_sensor_rack.x, 1.05);
  EXPECT_EQ(rois[0].heading_index, 11);
}

TEST(RoiMerge, DistinctRacksAreKeptBestFirst) {
  std::vector<Candidate> c = {Make(1.0, 2.0, 0.5, 3.5), Make(-1.0, -2.0, 1.5, 4.5), Make(2.5, 0.0, 0.0, 4.0)};
  const auto rois = MergeCandidates(c, RoiMergeConfig{}, kPi);
  ASSERT_EQ(rois.size(), 3u);
  EXPECT_DOUBLE_EQ(rois[0].score, 4.5);
  EXPECT_DOUBLE_EQ(rois[1].score, 4.0);
  EXPECT_DOUBLE_EQ(rois[2].score, 3.5);
}

TEST(RoiMerge, SamePlaceOtherHeadingStaysApart) {
  std::vector<Candidate> c = {Make(1.0, 2.0, 0.0, 4.0), Make(1.0, 2.0, kPi / 2, 3.5)};
  EXPECT_EQ(MergeCandidates(c, RoiMergeConfig{}, kPi).size(), 2u);
}

TEST(RoiMerge, YawWrapsAtThePeriodBoundary) {
  // 179 deg and 1 deg are 2 deg apart for a half-turn-symmetric rack (period pi) ...
  std::vector<Candidate> c = {Make(1.0, 2.0, DegToRad(179.0), 4.0, 89), Make(1.02, 2.0, DegToRad(1.0), 3.8, 0)};
  EXPECT_EQ(MergeCandidates(c, RoiMergeConfig{}, kPi).size(), 1u);
  // ... and -179 / 179 deg for any rack (period 2 pi), but not 179 / 1 deg then.
  std::vector<Candidate> d = {Make(1.0, 2.0, DegToRad(179.0), 4.0), Make(1.0, 2.0, DegToRad(-179.0), 3.8)};
  EXPECT_EQ(MergeCandidates(d, RoiMergeConfig{}, 2.0 * kPi).size(), 1u);
  EXPECT_EQ(MergeCandidates(c, RoiMergeConfig{}, 2.0 * kPi).size(), 2u);
  // A quarter-turn-symmetric rack: 89 deg and -1 deg are 90 deg apart, the same modulo pi/2.
  std::vector<Candidate> e = {Make(1.0, 2.0, DegToRad(89.0), 4.0), Make(1.0, 2.0, DegToRad(-1.0), 3.8)};
  EXPECT_EQ(MergeCandidates(e, RoiMergeConfig{}, kPi / 2).size(), 1u);
}

TEST(RoiMerge, TwoRacksTouchingStayTwo) {
  // Rack-a (1.1 m x 0.9 m footprint) side by side, long sides touching: origins 0.95 m apart.
  std::vector<Candidate> c = {Make(2.0, 0.0, 0.0, 4.3), Make(2.0, 0.95, 0.0, 4.1), Make(2.03, 0.05, 0.03, 3.9),
                              Make(2.0, 0.90, 0.0, 3.7)};
  const auto rois = MergeCandidates(c, RoiMergeConfig{}, kPi);
  ASSERT_EQ(rois.size(), 2u);
  EXPECT_DOUBLE_EQ(rois[0].T_sensor_rack.y, 0.0);
  EXPECT_DOUBLE_EQ(rois[1].T_sensor_rack.y, 0.95);
}

TEST(RoiMerge, RackTypesNeverMerge) {
  std::vector<Candidate> c = {Make(1.0, 2.0, 0.5, 4.0, 0, 0), Make(1.0, 2.0, 0.5, 3.0, 0, 1)};
  const auto rois = MergeCandidates(c, RoiMergeConfig{}, kPi);
  ASSERT_EQ(rois.size(), 2u);
  EXPECT_EQ(rois[0].rack_index, 0);
  EXPECT_EQ(rois[1].rack_index, 1);
  // Periods per rack type: rack 1 asymmetric, so 179 / 1 deg are two ROIs there only.
  std::vector<Candidate> d = {Make(1.0, 2.0, DegToRad(179.0), 4.0, 0, 0), Make(1.0, 2.0, DegToRad(1.0), 3.0, 1, 0),
                              Make(-1.0, 2.0, DegToRad(179.0), 4.0, 0, 1), Make(-1.0, 2.0, DegToRad(1.0), 3.0, 1, 1)};
  EXPECT_EQ(MergeCandidates(d, RoiMergeConfig{}, std::vector<double>{kPi, 2.0 * kPi}).size(), 3u);
  EXPECT_THROW(MergeCandidates(d, RoiMergeConfig{}, std::vector<double>{kPi}), std::invalid_argument);
}

TEST(RoiMerge, MaxRoisKeepsTheBest) {
  std::vector<Candidate> c;
  for (int i = 0; i < 30; ++i) c.push_back(Make(0.5 * i - 7.0, 0.0, 0.0, i, 0));
  RoiMergeConfig config;
  config.max_rois = 5;
  const auto rois = MergeCandidates(c, config, kPi);
  ASSERT_EQ(rois.size(), 5u);
  for (int i = 0; i < 5; ++i) EXPECT_DOUBLE_EQ(rois[static_cast<std::size_t>(i)].score, 29 - i);
}

TEST(RoiMerge, DeterministicUnderInputOrder) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> xy(-3.0, 3.0), yaw(-kPi, kPi);
  std::uniform_int_distribution<int> score(0, 4), heading(0, 89), rack(0, 1);
  std::vector<Candidate> c;
  for (int i = 0; i < 300; ++i) {
    c.push_back(Make(xy(rng), xy(rng), yaw(rng), score(rng), heading(rng), rack(rng)));  // many ties
  }
  const auto reference = MergeCandidates(c, RoiMergeConfig{}, kPi);
  ASSERT_GT(reference.size(), 5u);
  for (int trial = 0; trial < 5; ++trial) {
    std::shuffle(c.begin(), c.end(), rng);
    const auto rois = MergeCandidates(c, RoiMergeConfig{}, kPi);
    ASSERT_EQ(rois.size(), reference.size());
    for (std::size_t i = 0; i < rois.size(); ++i) {
      EXPECT_EQ(rois[i].T_sensor_rack.x, reference[i].T_sensor_rack.x) << i;
      EXPECT_EQ(rois[i].T_sensor_rack.y, reference[i].T_sensor_rack.y) << i;
      EXPECT_EQ(rois[i].rack_index, reference[i].rack_index) << i;
    }
  }
  // No two kept ROIs of one rack type are within the radius and yaw tolerance.
  const RoiMergeConfig config;
  for (std::size_t i = 0; i < reference.size(); ++i) {
    for (std::size_t j = i + 1; j < reference.size(); ++j) {
      const Candidate &a = reference[i], &b = reference[j];
      if (a.rack_index != b.rack_index) continue;
      const bool close = std::hypot(a.T_sensor_rack.x - b.T_sensor_rack.x, a.T_sensor_rack.y - b.T_sensor_rack.y) <=
                             config.radius &&
                         std::fabs(AngleDiff(a.T_sensor_rack.yaw, b.T_sensor_rack.yaw, kPi)) <= config.yaw_tolerance;
      EXPECT_FALSE(close) << i << " and " << j;
    }
  }
}

}  // namespace
}  // namespace rackdet
