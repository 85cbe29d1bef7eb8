// The tracker on synthetic runs with known answers, with the shipped models: the legs' fit
// from two legs, coasting through an occlusion on odometry, jumps rejected, bad odometry.
#include <cmath>
#include <cstdio>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include <Eigen/LU>
#include <gtest/gtest.h>

#include "rackdet/core/thread_pool.h"
#include "rackdet/formats/detector_io.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/sim/raycast.h"
#include "rackdet/sim/simulator.h"
#include "rackdet/track/tracker.h"

namespace rackdet {
namespace {

const std::string kModels = std::string(RACKDET_SOURCE_DIR) + "/models";

class TrackerTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    detector_ = LoadDetector(kModels, {"rack-a", "rack-b"}, DetectorConfig{}).release();
  }
  static void TearDownTestSuite() {
    delete detector_;
    detector_ = nullptr;
  }
  static const RackModel& Model(const std::string& name) {
    return *FindRackModel(detector_->models(), name);
  }
  static Detector* detector_;
};
Detector* TrackerTest::detector_ = nullptr;

const Pose2 kMounting(0.25, 0.0, 0.0);  // T_base_sensor: the sensor at the base's front

// A straight run of the base along the world's x axis towards and under a rack at
// (3, 0.05, 0.02): the base from x = 0 to the rack's centre at `speed`, then standing still.
struct BaseRun {
  std::vector<Pose2> T_world_base;
  std::vector<double> stamps;
};
BaseRun StraightRun(double speed, double period, int scans) {
  BaseRun run;
  const Pose2 rack(3.0, 0.05, 0.02);
  for (int k = 0; k < scans; ++k) {
    const double t = k * period;
    const double x = std::min(speed * t, rack.x);
    run.T_world_base.emplace_back(x, rack.y * x / rack.x, rack.yaw * x / rack.x);
    run.stamps.push_back(t);
  }
  return run;
}

// The scene: the rack at T_world_rack (absent when `with_rack` is false) and a wall behind.
Scan ScanAt(const RackModel& rack, const Pose2& T_world_rack, const Pose2& T_world_sensor,
            double stamp, bool with_rack, std::mt19937_64& rng) {
  RaycastScene scene;
  if (with_rack) scene.AddRack(rack, T_world_rack, 0);
  scene.AddSegment({7.0, -6.0}, {7.0, 6.0});
  scene.AddSegment({-3.0, 2.5}, {7.0, 2.5});
  return SimulateScan(*SensorPreset("tim571"), scene, T_world_sensor, NoiseModel{}, rng, stamp);
}

double PositionError(const Pose2& a, const Pose2& b) { return std::hypot(a.x - b.x, a.y - b.y); }

TEST_F(TrackerTest, TwoLegFitRecoversThePoseFromNoiseFreeLegs) {
  for (const char* name : {"rack-a", "rack-b"}) {
    const RackModel& rack = Model(name);
    // Under the rack with the sensor 0.25 m ahead of its centre: only the two front legs are
    // within the 270 degree field of view.
    const Pose2 truth(0.0 - 0.25, 0.01, 0.03);
    RaycastScene scene;
    scene.AddRackParts(rack, truth, 0);
    std::vector<int> objects;
    const Scan scan = SimulateScanExact(*SensorPreset("tim571"), scene, Pose2(), 0.0, &objects);
    ASSERT_EQ(CountVisibleLegs(objects, 0, 2), 2) << name;
    const Points2 points = ScanToPoints(scan);
    const Pose2 prior(truth.x + 0.04, truth.y - 0.03, truth.yaw + 0.04);
    const auto fit = FitRackToLegs(rack, points, prior, 2, 0.15, 0.15, 0.01);
    ASSERT_TRUE(fit.has_value()) << name;
    EXPECT_EQ(fit->legs, 2) << name;
    EXPECT_LT(PositionError(fit->T_sensor_rack, truth), 0.001) << name;
    EXPECT_LT(std::abs(AngleDiff(fit->T_sensor_rack.yaw, truth.yaw, rack.YawPeriod())), 0.002)
        << name;
    // A covariance that is one: positive definite.
    EXPECT_GT(fit->covariance.determinant(), 0.0) << name;
    EXPECT_GT(fit->covariance(0, 0), 0.0) << name;
  }
}

TEST_F(TrackerTest, TwoLegFitRefusesAPriorBeyondItsReach) {
  const RackModel& rack = Model("rack-a");
  const Pose2 truth(-0.25, 0.0, 0.0);
  RaycastScene scene;
  scene.AddRack(rack, truth, 0);
  const Points2 points = ScanToPoints(SimulateScanExact(*SensorPreset("tim571"), scene, Pose2()));
  // 0.4 m off, with a 0.15 m reach: the points near the predicted legs are not its legs.
  EXPECT_FALSE(FitRackToLegs(rack, points, Pose2(0.15, 0.0, 0.0), 2, 0.15, 0.15, 0.01).has_value());
}

// Drives the run through the tracker with exact odometry; the rack is hidden in scans
// [hide_from, hide_to). Returns the tracks of each scan.
std::vector<std::vector<Track>> TrackRun(const Detector& detector, const RackModel& rack,
                                         const BaseRun& run, int hide_from, int hide_to,
                                         TrackerStats* stats) {
  const Pose2 T_world_rack(3.0, 0.05, 0.02);
  ThreadPool pool(1);
  Tracker tracker(detector, TrackingConfig{}, kMounting);
  std::mt19937_64 rng(7);
  std::vector<std::vector<Track>> out;
  DetectionResult detections;
  for (std::size_t k = 0; k < run.stamps.size(); ++k) {
    tracker.AddOdometry({run.stamps[k], run.T_world_base[k]});
    const bool hidden = static_cast<int>(k) >= hide_from && static_cast<int>(k) < hide_to;
    const Scan scan = ScanAt(rack, T_world_rack, run.T_world_base[k] * kMounting, run.stamps[k],
                             !hidden, rng);
    tracker.Process(scan, pool, &detections);
    out.push_back(tracker.tracks());
  }
  *stats = tracker.stats();
  return out;
}

TEST_F(TrackerTest, HoldsTheRackUnderItAndCoastsThroughAnOcclusion) {
  const RackModel& rack = Model("rack-a");
  const double period = 1.0 / 15.0;
  const BaseRun run = StraightRun(0.3, period, 200);  // 10 s to the centre, then 3.3 s still
  const Pose2 T_world_rack(3.0, 0.05, 0.02);
  // 1 s (15 scans) with the rack gone, on the approach at about 1.5 m from it.
  const int hide_from = 85, hide_to = 100;
  TrackerStats stats;
  const auto tracks = TrackRun(*detector_, rack, run, hide_from, hide_to, &stats);
  int id = 0, measured_under = 0, under = 0;
  for (std::size_t k = 0; k < tracks.size(); ++k) {
    const Pose2 truth = (run.T_world_base[k] * kMounting).Inverse() * T_world_rack;
    if (k < 10) continue;  // the first detections confirm a track
    ASSERT_EQ(tracks[k].size(), 1u) << "scan " << k;
    const Track& t = tracks[k][0];
    if (id == 0) id = t.id;
    EXPECT_EQ(t.id, id) << "scan " << k << ": the track was lost and started again";
    const bool hidden = static_cast<int>(k) >= hide_from && static_cast<int>(k) < hide_to;
    if (hidden) {
      EXPECT_EQ(t.state, TrackState::kCoasting) << "scan " << k;
    } else if (static_cast<int>(k) >= hide_to + 2) {
      EXPECT_EQ(t.state, TrackState::kTracking) << "scan " << k;
    }
    // Exact odometry: coasting keeps the pose too.
    EXPECT_LT(PositionError(t.T_sensor_rack, truth), 0.02) << "scan " << k;
    EXPECT_LT(std::abs(AngleDiff(t.T_sensor_rack.yaw, truth.yaw, rack.YawPeriod())), 0.02)
        << "scan " << k;
    if (run.T_world_base[k].x > 2.6) {  // the base inside the footprint
      ++under;
      if (t.state == TrackState::kTracking) ++measured_under;
      EXPECT_LT(PositionError(t.T_sensor_rack, truth), 0.005) << "scan " << k;
    }
  }
  EXPECT_GT(under, 50);
  EXPECT_EQ(measured_under, under) << "under the rack, two legs must measure every scan";
  EXPECT_GT(stats.leg_fits_used, 0u) << "the two-leg fit never measured";
  // A track measured in the last scan is measured by the range fit from its prediction; after
  // the occlusion (and at the first measurement) the legs' fit takes over.
  EXPECT_GT(stats.range_fits_at_prediction, stats.leg_fits_used / 2);
  EXPECT_LT(stats.range_fits_at_prediction, stats.leg_fits_used);
  EXPECT_EQ(stats.lost, 0u);
  std::printf("[          ] %llu scans: %llu full searches, %llu windows, %llu detections and %llu "
              "two-leg fits used (%llu range fits at the prediction), %llu gated, %llu coasted\n",
              static_cast<unsigned long long>(stats.scans),
              static_cast<unsigned long long>(stats.full_searches),
              static_cast<unsigned long long>(stats.window_searches),
              static_cast<unsigned long long>(stats.detections_used),
              static_cast<unsigned long long>(stats.leg_fits_used),
              static_cast<unsigned long long>(stats.range_fits_at_prediction),
              static_cast<unsigned long long>(stats.gated),
              static_cast<unsigned long long>(stats.coasted));
}

TEST_F(TrackerTest, RejectsAJumpAndBadOdometry) {
  const RackModel& rack = Model("rack-b");
  ThreadPool pool(1);
  Tracker tracker(*detector_, TrackingConfig{}, kMounting);
  std::mt19937_64 rng(11);
  const Pose2 T_world_rack(3.0, 0.05, 0.02);
  const Pose2 T_world_base(1.2, 0.0, 0.0);  // standing still
  DetectionResult detections;
  double t = 0.0;
  for (int k = 0; k < 20; ++k, t += 0.05) {
    ASSERT_TRUE(tracker.AddOdometry({t, T_world_base}));
    tracker.Process(ScanAt(rack, T_world_rack, T_world_base * kMounting, t, true, rng), pool,
                    &detections);
  }
  ASSERT_EQ(tracker.tracks().size(), 1u);
  const int id = tracker.tracks()[0].id;
  const Pose2 held = tracker.tracks()[0].T_sensor_rack;

  // Bad odometry is counted and ignored.
  EXPECT_FALSE(tracker.AddOdometry({std::nan(""), T_world_base}));
  EXPECT_FALSE(tracker.AddOdometry({t, Pose2(std::nan(""), 0.0, 0.0)}));
  EXPECT_FALSE(tracker.AddOdometry({t - 1.0, T_world_base}));                   // back in time
  EXPECT_FALSE(tracker.AddOdometry({t + 0.02, Pose2(11.2, 0.0, 0.0)}));         // 10 m in 20 ms
  EXPECT_EQ(tracker.stats().odom_invalid, 2u);
  EXPECT_EQ(tracker.stats().odom_backwards, 1u);
  EXPECT_EQ(tracker.stats().odom_jumps, 1u);

  // The rack jumps 0.4 m sideways (another rack, a look-alike): the gate keeps the track
  // where it was, coasting, never on the jumped pose.
  const Pose2 jumped(T_world_rack.x, T_world_rack.y + 0.4, T_world_rack.yaw);
  const std::uint64_t gated = tracker.stats().gated;
  for (int k = 0; k < 5; ++k, t += 0.05) {
    ASSERT_TRUE(tracker.AddOdometry({t, T_world_base}));
    tracker.Process(ScanAt(rack, jumped, T_world_base * kMounting, t, true, rng), pool, &detections);
    ASSERT_FALSE(tracker.tracks().empty());
    const Track& track = tracker.tracks()[0];
    EXPECT_EQ(track.id, id);
    EXPECT_EQ(track.state, TrackState::kCoasting) << "scan " << k;
    EXPECT_LT(PositionError(track.T_sensor_rack, held), 0.01) << "scan " << k;
  }
  EXPECT_GT(tracker.stats().gated + tracker.stats().coasted, gated);
  // Back where it was: measured again, the same track.
  for (int k = 0; k < 3; ++k, t += 0.05) {
    ASSERT_TRUE(tracker.AddOdometry({t, T_world_base}));
    tracker.Process(ScanAt(rack, T_world_rack, T_world_base * kMounting, t, true, rng), pool,
                    &detections);
  }
  ASSERT_FALSE(tracker.tracks().empty());
  EXPECT_EQ(tracker.tracks()[0].id, id);
  EXPECT_EQ(tracker.tracks()[0].state, TrackState::kTracking);
}

TEST_F(TrackerTest, LosesTheTrackAfterCoastingAndStartsNone) {
  const RackModel& rack = Model("rack-a");
  ThreadPool pool(1);
  TrackingConfig config;
  config.coast_time = 0.5;
  Tracker tracker(*detector_, config, kMounting);
  std::mt19937_64 rng(3);
  const Pose2 T_world_rack(3.0, 0.05, 0.02), T_world_base(1.0, 0.0, 0.0);
  DetectionResult detections;
  double t = 0.0;
  for (int k = 0; k < 5; ++k, t += 0.1) {
    tracker.AddOdometry({t, T_world_base});
    tracker.Process(ScanAt(rack, T_world_rack, T_world_base * kMounting, t, true, rng), pool,
                    &detections);
  }
  ASSERT_EQ(tracker.tracks().size(), 1u);
  bool lost = false;
  for (int k = 0; k < 10; ++k, t += 0.1) {
    tracker.AddOdometry({t, T_world_base});
    tracker.Process(ScanAt(rack, T_world_rack, T_world_base * kMounting, t, false, rng), pool,
                    &detections);
    if (!tracker.tracks().empty() && tracker.tracks()[0].state == TrackState::kLost) lost = true;
  }
  EXPECT_TRUE(lost);
  EXPECT_TRUE(tracker.tracks().empty()) << "a lost track is reported once, then dropped";
  EXPECT_EQ(tracker.stats().lost, 1u);
}

TEST_F(TrackerTest, ASetTargetPriorStartsATrackAtOnce) {
  const RackModel& rack = Model("rack-a");
  ThreadPool pool(1);
  TrackingConfig config;
  config.auto_start = false;
  Tracker tracker(*detector_, config, kMounting);
  std::mt19937_64 rng(5);
  const Pose2 T_world_rack(3.0, 0.05, 0.02), T_world_base(1.0, 0.0, 0.0);
  const Pose2 truth = (T_world_base * kMounting).Inverse() * T_world_rack;
  DetectionResult detections;
  // Without a target and without auto_start, nothing is tracked.
  tracker.Process(ScanAt(rack, T_world_rack, T_world_base * kMounting, 0.0, true, rng), pool,
                  &detections);
  EXPECT_TRUE(tracker.tracks().empty());
  SearchHint target;
  target.rack = "rack-a";
  target.T_sensor_rack = Pose2(truth.x + 0.2, truth.y - 0.1, truth.yaw + 0.1);
  tracker.SetTarget(target);
  tracker.Process(ScanAt(rack, T_world_rack, T_world_base * kMounting, 0.1, true, rng), pool,
                  &detections);
  ASSERT_EQ(tracker.tracks().size(), 1u);
  EXPECT_EQ(tracker.tracks()[0].state, TrackState::kTracking);
  EXPECT_LT(PositionError(tracker.tracks()[0].T_sensor_rack, truth), 0.02);
  // That one rack held, the full detector no longer runs: the windows follow it.
  const std::uint64_t full = tracker.stats().full_searches;
  for (int k = 0; k < 30; ++k) {
    const double t = 0.2 + 0.1 * k;
    tracker.AddOdometry({t, T_world_base});
    tracker.Process(ScanAt(rack, T_world_rack, T_world_base * kMounting, t, true, rng), pool,
                    &detections);
  }
  ASSERT_EQ(tracker.tracks().size(), 1u);
  EXPECT_EQ(tracker.tracks()[0].state, TrackState::kTracking);
  EXPECT_EQ(tracker.stats().full_searches, full);
}

}  // namespace
}  // namespace rackdet
