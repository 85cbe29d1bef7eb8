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

// The count of ROIs max_rois leaves out is what the same merge without the cap makes beyond
// it: a candidate past the cap that would merge into a kept ROI, or into one already left
// out, is no further ROI.
TEST(RoiMerge, TheRoisLeftOutAreThoseTheUncappedMergeMakesBeyondTheCap) {
  std::mt19937 rng(9);
  std::uniform_real_distribution<double> xy(-2.0, 2.0), yaw(-0.4, 0.4);
  std::uniform_int_distribution<int> score(0, 40), rack(0, 1);
  std::vector<Candidate> c;
  for (int i = 0; i < 300; ++i) c.push_back(Make(xy(rng), xy(rng), yaw(rng), 0.1 * score(rng), 0, rack(rng)));
  const std::vector<double> periods = {kPi, 2.0 * kPi};
  RoiMergeConfig uncapped;
  uncapped.max_rois = 100000;
  const int all = static_cast<int>(MergeCandidates(c, uncapped, periods).size());
  ASSERT_GT(all, 20);
  for (const int cap : {1, 5, 20, all, all + 5}) {
    RoiMergeConfig config;
    config.max_rois = cap;
    std::vector<Roi> rois;
    RoiMergeScratch scratch;
    const int kept = MergeRois(c, config, periods, &rois, &scratch);
    EXPECT_EQ(kept, std::min(cap, all)) << "cap " << cap;
    EXPECT_EQ(scratch.left_out, std::max(0, all - cap)) << "cap " << cap;
  }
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

// The obvious definition of a ROI's members: every candidate of its rack type within the
// radius and the yaw tolerance of its pose.
bool Near(const Candidate& c, const Candidate& roi, const RoiMergeConfig& config, double period) {
  return c.rack_index == roi.rack_index &&
         std::hypot(c.T_sensor_rack.x - roi.T_sensor_rack.x,
                    c.T_sensor_rack.y - roi.T_sensor_rack.y) <= config.radius &&
         std::fabs(AngleDiff(c.T_sensor_rack.yaw, roi.T_sensor_rack.yaw, period)) <=
             config.yaw_tolerance;
}

TEST(RoiMergeMembers, AreTheCandidatesNearTheRoiBestFirst) {
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> xy(-1.5, 1.5), yaw(-0.4, 0.4);
  std::uniform_int_distribution<int> score(0, 40), heading(0, 89), rack(0, 1);
  std::vector<Candidate> c;
  for (int i = 0; i < 400; ++i)
    c.push_back(Make(xy(rng), xy(rng), yaw(rng), 0.1 * score(rng), heading(rng), rack(rng)));
  RoiMergeConfig config;
  config.max_rois = 12;  // some candidates lie beyond the last ROI
  const std::vector<double> periods = {kPi, 2.0 * kPi};
  const std::vector<Roi> rois = MergeRois(c, config, periods);
  const std::vector<Candidate> bests = MergeCandidates(c, config, periods);
  ASSERT_EQ(rois.size(), bests.size());
  std::vector<Candidate> sorted = c;
  std::sort(sorted.begin(), sorted.end(), [](const Candidate& a, const Candidate& b) {
    if (a < b || b < a) return a < b;
    if (a.rack_index != b.rack_index) return a.rack_index < b.rack_index;
    if (a.T_sensor_rack.x != b.T_sensor_rack.x) return a.T_sensor_rack.x < b.T_sensor_rack.x;
    if (a.T_sensor_rack.y != b.T_sensor_rack.y) return a.T_sensor_rack.y < b.T_sensor_rack.y;
    return a.T_sensor_rack.yaw < b.T_sensor_rack.yaw;
  });
  int shared = 0;
  for (std::size_t r = 0; r < rois.size(); ++r) {
    const Roi& roi = rois[r];
    EXPECT_EQ(roi.best.T_sensor_rack.x, bests[r].T_sensor_rack.x) << r;
    EXPECT_EQ(roi.best.rack_index, bests[r].rack_index) << r;
    const double period = periods[static_cast<std::size_t>(roi.best.rack_index)];
    std::vector<Candidate> expected;
    for (const Candidate& s : sorted) {
      if (Near(s, roi.best, config, period)) expected.push_back(s);
    }
    ASSERT_EQ(roi.members.size(), expected.size()) << "ROI " << r;
    bool has_best = false;
    for (std::size_t k = 0; k < expected.size(); ++k) {
      EXPECT_EQ(roi.members[k].T_sensor_rack.x, expected[k].T_sensor_rack.x)
          << "ROI " << r << " member " << k;
      EXPECT_EQ(roi.members[k].T_sensor_rack.y, expected[k].T_sensor_rack.y)
          << "ROI " << r << " member " << k;
      has_best = has_best || roi.members[k].T_sensor_rack.x == roi.best.T_sensor_rack.x;
      for (std::size_t o = 0; o < rois.size(); ++o) {
        const double po = periods[static_cast<std::size_t>(rois[o].best.rack_index)];
        if (o != r && Near(roi.members[k], rois[o].best, config, po)) ++shared;
      }
    }
    EXPECT_TRUE(has_best) << "ROI " << r << " is not its own member";
  }
  EXPECT_GT(shared, 0) << "the scene has no candidate between two ROIs: the test shows nothing";
}

TEST(RoiMergeMembers, EveryMergedCandidateIsAMemberOfTheRoiThatAbsorbedIt) {
  // One blob of a rack and a second rack: every candidate of a blob is in its ROI.
  std::vector<Candidate> c = {Make(1.00, 2.00, 0.50, 3.4, 10), Make(1.05, 2.00, 0.53, 4.2, 11),
                              Make(0.95, 1.95, 0.47, 3.9, 9), Make(1.00, 2.05, 0.57, 3.1, 12),
                              Make(-1.0, 0.0, 0.0, 2.0, 0)};
  const std::vector<Roi> rois = MergeRois(c, RoiMergeConfig{}, std::vector<double>{kPi});
  ASSERT_EQ(rois.size(), 2u);
  ASSERT_EQ(rois[0].members.size(), 4u);
  EXPECT_DOUBLE_EQ(rois[0].members[0].score, 4.2);  // best first: the ROI itself
  EXPECT_DOUBLE_EQ(rois[0].members[1].score, 3.9);
  EXPECT_DOUBLE_EQ(rois[0].members[3].score, 3.1);
  ASSERT_EQ(rois[1].members.size(), 1u);
  EXPECT_DOUBLE_EQ(rois[1].members[0].score, 2.0);
  EXPECT_TRUE(MergeRois({}, RoiMergeConfig{}, std::vector<double>{kPi}).empty());
}

TEST(RoiMergeMembers, ACandidateBetweenTwoRoisBelongsToBoth) {
  // ROIs at x = 0 and x = 0.5; the candidate at 0.25 (merged into the first, the better)
  // is also the second's neighbour, and the better of the second's members.
  std::vector<Candidate> c = {Make(0.0, 0.0, 0.0, 5.0, 0), Make(0.25, 0.0, 0.0, 4.0, 1),
                              Make(0.5, 0.0, 0.0, 3.0, 2), Make(0.7, 0.0, 0.0, 2.0, 3)};
  const std::vector<Roi> rois = MergeRois(c, RoiMergeConfig{}, std::vector<double>{kPi});
  ASSERT_EQ(rois.size(), 2u);
  EXPECT_DOUBLE_EQ(rois[1].best.T_sensor_rack.x, 0.5);
  ASSERT_EQ(rois[0].members.size(), 2u);
  ASSERT_EQ(rois[1].members.size(), 3u);
  EXPECT_DOUBLE_EQ(rois[1].members[0].T_sensor_rack.x, 0.25);
  EXPECT_DOUBLE_EQ(rois[1].members[1].T_sensor_rack.x, 0.5);
  EXPECT_DOUBLE_EQ(rois[1].members[2].T_sensor_rack.x, 0.7);
}

}  // namespace
}  // namespace rackdet
