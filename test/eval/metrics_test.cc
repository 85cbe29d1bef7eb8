#include <gtest/gtest.h>

#include "rackdet/eval/metrics.h"

namespace rackdet {
namespace {

RackModel RackA() {
  RackModel r;
  r.name = "rack-a";
  r.symmetry = 2;
  for (double sx : {-1.0, 1.0})
    for (double sy : {-1.0, 1.0}) r.legs.push_back({RackLeg::Shape::kSquare, {0.55 * sx, 0.45 * sy}, 0.05});
  return r;
}

Detection Det(const std::string& rack, Pose2 p) {
  Detection d;
  d.rack = rack;
  d.T_sensor_rack = p;
  return d;
}

TEST(Metrics, RmseAndPercentile) {
  EXPECT_NEAR(Rmse({3.0, -4.0}), std::sqrt(12.5), 1e-12);
  EXPECT_NEAR(AbsPercentile({-1, 2, 3, -4, 5}, 0.5), 3.0, 1e-12);
  EXPECT_NEAR(AbsPercentile({0, 10}, 0.95), 9.5, 1e-12);
  EXPECT_TRUE(std::isnan(Rmse({})));
}

TEST(Metrics, MatchesByTypePositionAndYawModuloSymmetry) {
  const std::vector<RackModel> racks{RackA()};
  const std::vector<TruthRack> truth{{"rack-a", {2.0, 0.5, 0.1}}, {"rack-a", {-1.0, 2.0, 0.0}}};
  // The first detection is the first truth turned by half a turn: the same rack.
  const std::vector<Detection> dets{Det("rack-a", {2.01, 0.49, 0.1 + kPi}), Det("rack-b", {-1.0, 2.0, 0.0}),
                                    Det("rack-a", {5.0, 5.0, 0.0})};
  const ScanMatch m = MatchScan(truth, {true, true}, dets, racks, MatchConfig{});
  ASSERT_EQ(m.matched.size(), 1u);
  EXPECT_EQ(m.matched[0].truth, 0);
  EXPECT_NEAR(m.matched[0].ex, 0.01, 1e-9);
  EXPECT_NEAR(m.matched[0].ey, -0.01, 1e-9);
  EXPECT_NEAR(m.matched[0].eyaw, 0.0, 1e-9);
  EXPECT_EQ(m.missed_truth, std::vector<int>{1});
  EXPECT_EQ(m.false_detections, (std::vector<int>{1, 2}));
}

TEST(Metrics, OneDetectionMatchesOneTruth) {
  const std::vector<RackModel> racks{RackA()};
  const std::vector<TruthRack> truth{{"rack-a", {2.0, 0.0, 0.0}}};
  const std::vector<Detection> dets{Det("rack-a", {2.05, 0, 0}), Det("rack-a", {2.01, 0, 0})};
  const ScanMatch m = MatchScan(truth, {true}, dets, racks, MatchConfig{});
  ASSERT_EQ(m.matched.size(), 1u);
  EXPECT_EQ(m.matched[0].detection, 1);  // the closer one
  EXPECT_EQ(m.false_detections, std::vector<int>{0});
}

TEST(Metrics, BandsAndUnderTheRack) {
  const RackModel r = RackA();
  EXPECT_EQ(BandOf(r, {0.1, -0.2, 0.3}), Band::kUnder);
  EXPECT_EQ(BandOf(r, {0.9, 0.0, kPi / 2}), Band::k0to1);  // turned: the sensor is outside
  EXPECT_EQ(BandOf(r, {1.5, 0.0, 0.0}), Band::k1to2);
  EXPECT_EQ(BandOf(r, {0.0, 2.5, 0.0}), Band::k2to3);
  EXPECT_EQ(BandOf(r, {3.5, 0.0, 0.0}), Band::kFar);
}

TEST(Metrics, LegDistancesAndVisibility) {
  const RackModel r = RackA();
  EXPECT_NEAR(DistanceToLegs(r, {0.55 - 0.025, 0.45}), 0.0, 1e-12);  // on a face
  EXPECT_NEAR(DistanceToLegs(r, {0.55, 0.45}), 0.025, 1e-12);         // leg centre
  EXPECT_NEAR(DistanceToLegs(r, {0.0, 0.0}), std::hypot(0.525, 0.425), 1e-12);
  const Pose2 T_sensor_rack(2.0, 0.0, 0.0);
  Points2 pts{T_sensor_rack * Point2(-0.575, 0.45), T_sensor_rack * Point2(-0.575, 0.44),
              T_sensor_rack * Point2(-0.575, -0.45), T_sensor_rack * Point2(0.0, 0.0)};
  EXPECT_EQ(VisibleLegs(r, T_sensor_rack, pts, 0.01, 2), 1);
  EXPECT_EQ(VisibleLegs(r, T_sensor_rack, pts, 0.01, 1), 2);
  EXPECT_EQ(SelectPointsOnLegs(r, pts, T_sensor_rack, 0.01).size(), 3u);
}

TEST(Metrics, ConfusionPrRocAuc) {
  // A perfect ranking gives AUC 1; a reversed one 0.
  std::vector<ScoredLabel> perfect{{0.9, true, true}, {0.8, true, true}, {0.3, false, false}, {0.1, false, true}};
  EXPECT_NEAR(AreaUnder(RocCurve(perfect)), 1.0, 1e-12);
  const ConfusionMatrix m = Confusion(perfect);
  EXPECT_EQ(m.tp, 2);
  EXPECT_EQ(m.fp, 1);
  EXPECT_EQ(m.tn, 1);
  EXPECT_EQ(m.fn, 0);
  EXPECT_NEAR(m.Precision(), 2.0 / 3.0, 1e-12);
  EXPECT_NEAR(m.F1(), 0.8, 1e-12);
  std::vector<ScoredLabel> reversed{{0.1, true, false}, {0.9, false, true}};
  EXPECT_NEAR(AreaUnder(RocCurve(reversed)), 0.0, 1e-12);
  const auto pr = PrCurve(perfect);
  ASSERT_FALSE(pr.empty());
  EXPECT_NEAR(pr.front().second, 1.0, 1e-12);  // the top-scored is a positive
  EXPECT_NEAR(pr.back().first, 1.0, 1e-12);    // the sweep ends at full recall
  // Ties are one threshold step: (tp, fp) move together.
  std::vector<ScoredLabel> tied{{0.5, true, true}, {0.5, false, true}};
  const auto roc = RocCurve(tied);
  ASSERT_EQ(roc.size(), 2u);
  EXPECT_NEAR(AreaUnder(roc), 0.5, 1e-12);
}

}  // namespace
}  // namespace rackdet
