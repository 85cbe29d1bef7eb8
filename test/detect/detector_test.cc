// The whole pipeline on synthetic scenes with known answers, with the shipped models.
#include <cmath>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <limits>
#include <random>
#include <sstream>

#include <gtest/gtest.h>

#include "rackdet/core/thread_pool.h"
#include "rackdet/detect/detector.h"
#include "rackdet/eval/metrics.h"
#include "rackdet/formats/detector_io.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/sim/raycast.h"
#include "rackdet/sim/simulator.h"

namespace rackdet {
namespace {

const std::string kModels = std::string(RACKDET_SOURCE_DIR) + "/models";

class DetectorTest : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    detector_ = LoadDetector(kModels, {"rack-a", "rack-b"}, DetectorConfig{}).release();
  }
  static void TearDownTestSuite() {
    delete detector_;
    detector_ = nullptr;
  }
  static const RackModel& Model(const std::string& name) {
    return *FindRack(detector_->models(), name);
  }
  static Detector* detector_;
};
Detector* DetectorTest::detector_ = nullptr;

// What each ROI went through, for failure messages.
std::string DescribeRois(const DetectionResult& r, const Pose2& truth) {
  std::string out = "\n  candidates " + std::to_string(r.candidates) + ", ROIs:";
  for (const RoiOutcome& o : r.rois) {
    char line[300];
    std::snprintf(line, sizeof line,
                  "\n    rack %d (%.3f, %.3f, %.3f) match %.2f cascade %.3f %s, refined (%.3f, %.3f, %.3f) "
                  "fit %.4f: %s  [%.3f m from truth]",
                  o.rack_index, o.T_sensor_rack.x, o.T_sensor_rack.y, o.T_sensor_rack.yaw, o.match_score,
                  o.cascade_score, o.accepted ? "accepted" : "rejected", o.T_refined.x, o.T_refined.y,
                  o.T_refined.yaw, o.fit_error, VerdictName(o.verdict),
                  std::hypot(o.T_sensor_rack.x - truth.x, o.T_sensor_rack.y - truth.y));
    out += line;
  }
  return out;
}

// A scan of one rack at T_sensor_rack, with a wall behind it, from a TiM571 at the origin.
Scan ScanOfRack(const RackModel& rack, const Pose2& T_sensor_rack, std::mt19937_64& rng) {
  RaycastScene scene;
  scene.AddRack(rack, T_sensor_rack, 0);
  scene.AddSegment({6.0, -6.0}, {6.0, 6.0});
  return SimulateScan(*SensorPreset("tim571"), scene, Pose2(), NoiseModel{}, rng, 0.0);
}

TEST_F(DetectorTest, FindsRacksAtFiftySeededPoses) {
  ThreadPool pool(1);
  std::mt19937 rng(42);
  std::mt19937_64 noise_rng(42);
  std::uniform_real_distribution<double> dist(0.8, 3.0), bearing(-0.6, 0.6), yaw(-kPi, kPi);
  int found = 0, total = 0, polished = 0;
  std::ostringstream misses;
  for (const char* name : {"rack-a", "rack-b"}) {
    const RackModel& rack = Model(name);
    for (int i = 0; i < 25; ++i) {
      const double d = dist(rng), b = bearing(rng);
      const Pose2 truth(d * std::cos(b), d * std::sin(b), yaw(rng));
      const DetectionResult r = detector_->Detect(ScanOfRack(rack, truth, noise_rng), pool);
      ++total;
      bool hit = false;
      for (const Detection& det : r.detections) {
        if (det.rack != rack.name) continue;
        const double ex = det.T_sensor_rack.x - truth.x, ey = det.T_sensor_rack.y - truth.y;
        const double eyaw = AngleDiff(det.T_sensor_rack.yaw, truth.yaw, rack.YawPeriod());
        // Single noisy scans (sigma 10 mm + 0.2 % of range): a few points per leg at 3 m.
        if (std::hypot(ex, ey) < 0.03 && std::abs(eyaw) < DegToRad(2.0)) {
          hit = true;
          polished += det.leg_fit ? 1 : 0;
        }
      }
      found += hit ? 1 : 0;
      if (!hit) misses << "\nmissed " << name << " at (" << truth.x << ", " << truth.y << ", " << truth.yaw << "): "
                       << r.detections.size() << " detections"
                       << (r.detections.empty() ? std::string()
                                                : ", best " + r.detections[0].rack + " (" +
                                                      std::to_string(r.detections[0].T_sensor_rack.x) + ", " +
                                                      std::to_string(r.detections[0].T_sensor_rack.y) + ", " +
                                                      std::to_string(r.detections[0].T_sensor_rack.yaw) + ")")
                       << DescribeRois(r, truth);
    }
  }
  // At most one miss in fifty (98 %): single noisy scans, some at close range.
  EXPECT_GE(found, total - 1) << misses.str();
  // The last stage polishes almost every pose (not: fewer than 6 points on 2 legs, far off).
  EXPECT_GE(polished, found - 3);
  std::cout << "found " << found << " of " << total << ", " << polished << " polished by the leg fit"
            << misses.str() << "\n";
}

// A phantom pieced together from a real rack's far legs and a wall the rack's length
// behind them is never reported (its legs on the wall are flush: leg_checks_test.cc).
TEST_F(DetectorTest, PhantomWithLegsOnAWallIsNotDetected) {
  const RackModel& rack = Model("rack-a");  // legs at x +-0.55, y +-0.45, 50 mm square
  std::mt19937_64 noise_rng(21);
  ThreadPool pool(1);
  for (int i = 0; i < 50; ++i) {
    const double x = 1.2 + 0.03 * i, y = -0.2 + 0.008 * i;
    const Pose2 real(x, y, 0.0), phantom(x + 1.1, y, 0.0);
    RaycastScene scene;
    scene.AddRack(rack, real, 0);
    scene.AddSegment({x + 1.65 + 0.025, -4.0}, {x + 1.65 + 0.025, 4.0});  // the phantom's far legs' faces
    const Scan scan = SimulateScan(*SensorPreset("tim571"), scene, Pose2(), NoiseModel{}, noise_rng, 0.0);
    const DetectionResult r = detector_->Detect(scan, pool);
    for (const Detection& d : r.detections) {
      EXPECT_GT(std::hypot(d.T_sensor_rack.x - phantom.x, d.T_sensor_rack.y - phantom.y), 0.3)
          << "phantom detected as " << d.rack << " at (" << d.T_sensor_rack.x << ", " << d.T_sensor_rack.y << ")";
    }
  }
}

// Four legs in view, three of them standing free where a rack's would: the fourth must
// show too. A board where it should stand (a table against a cupboard), or no return from
// it at all, and there is no rack; the untouched scene is found.
TEST_F(DetectorTest, EveryLegInViewMustShow) {
  const RackModel& rack = Model("rack-b");
  std::mt19937 rng(17);
  std::mt19937_64 noise_rng(17);
  std::uniform_real_distribution<double> dist(1.2, 2.5), bearing(-0.5, 0.5), yaw(-kPi, kPi);
  ThreadPool pool(1);
  const auto found_at = [&](const Scan& scan, const Pose2& pose) {
    for (const Detection& d : detector_->Detect(scan, pool).detections) {
      if (std::hypot(d.T_sensor_rack.x - pose.x, d.T_sensor_rack.y - pose.y) < 0.1) return true;
    }
    return false;
  };
  int checked = 0;
  for (int i = 0; i < 50 && checked < 10; ++i) {
    const double d = dist(rng), b = bearing(rng);
    const Pose2 pose(d * std::cos(b), d * std::sin(b), yaw(rng));
    RaycastScene scene;
    scene.AddRack(rack, pose, 0);
    scene.AddSegment({6.0, -6.0}, {6.0, 6.0});
    const Scan whole = SimulateScan(*SensorPreset("ust10lx"), scene, Pose2(), NoiseModel{}, noise_rng, 0.0);
    if (CheckLegs(whole, rack, pose).in_view != 4 || !found_at(whole, pose)) continue;
    ++checked;
    // The leg nearest the sensor: nothing of the rack hides it.
    Point2 leg = pose * rack.legs[0].center;
    for (const RackLeg& l : rack.legs) {
      if ((pose * l.center).norm() < leg.norm()) leg = pose * l.center;
    }
    const Point2 along = leg.normalized(), across(-along.y(), along.x());
    const Point2 face = leg - along * (rack.legs[0].size / 2);
    RaycastScene board = scene;
    board.AddSegment(face - across * 0.12, face + across * 0.12);
    const Scan with_board = SimulateScan(*SensorPreset("ust10lx"), board, Pose2(), NoiseModel{}, noise_rng, 0.0);
    Scan dropped = whole;
    // Beams within one leg width of its bearing, on each side: the leg and a margin.
    const double blanked = std::asin(rack.legs[0].size / leg.norm());
    for (std::size_t k = 0; k < dropped.ranges.size(); ++k) {
      if (std::abs(AngleDiff(dropped.Angle(k), std::atan2(leg.y(), leg.x()))) < blanked) {
        dropped.ranges[k] = std::numeric_limits<float>::quiet_NaN();
      }
    }
    const LegEvidence ev_board = CheckLegs(with_board, rack, pose), ev_dropped = CheckLegs(dropped, rack, pose);
    EXPECT_FALSE(found_at(with_board, pose))
        << "rack-b at (" << pose.x << ", " << pose.y << ", " << pose.yaw << ") with a board at its nearest leg: present "
        << ev_board.present << ", wide " << ev_board.wide << ", flush " << ev_board.flush;
    EXPECT_FALSE(found_at(dropped, pose))
        << "rack-b at (" << pose.x << ", " << pose.y << ", " << pose.yaw << ") without returns from its nearest leg: present "
        << ev_dropped.present << ", unknown " << ev_dropped.unknown;
  }
  EXPECT_GE(checked, 5) << "too few poses with four legs in view and the rack found";
}

TEST_F(DetectorTest, ReportsSymmetricYawInHalfRange) {
  ThreadPool pool(1);
  std::mt19937_64 noise_rng(7);
  const RackModel& rack = Model("rack-a");
  const DetectionResult r = detector_->Detect(ScanOfRack(rack, Pose2(2.0, 0.3, 2.8), noise_rng), pool);
  ASSERT_FALSE(r.detections.empty());
  const double yaw = r.detections[0].T_sensor_rack.yaw;
  EXPECT_GT(yaw, -kPi / 2);
  EXPECT_LE(yaw, kPi / 2);
  EXPECT_NEAR(AngleDiff(yaw, 2.8, kPi), 0.0, DegToRad(1.0));
}

TEST_F(DetectorTest, OneThreadAndFourGiveIdenticalResults) {
  ThreadPool one(1), four(4);
  std::mt19937_64 noise_rng(3);
  RaycastScene scene;
  scene.AddRack(Model("rack-a"), Pose2(2.0, 0.5, 0.3), 0);
  scene.AddRack(Model("rack-b"), Pose2(1.5, -1.2, -1.0), 1);
  scene.AddBox(Pose2(3.0, 2.0, 0.2), 0.4, 0.3);
  const Scan scan = SimulateScan(*SensorPreset("ust10lx"), scene, Pose2(), NoiseModel{}, noise_rng, 0.0);
  const DetectionResult a = detector_->Detect(scan, one);
  const DetectionResult b = detector_->Detect(scan, four);
  ASSERT_EQ(a.detections.size(), b.detections.size());
  ASSERT_EQ(a.rois.size(), b.rois.size());
  for (std::size_t i = 0; i < a.detections.size(); ++i) {
    EXPECT_EQ(a.detections[i].rack, b.detections[i].rack);
    EXPECT_EQ(a.detections[i].T_sensor_rack.x, b.detections[i].T_sensor_rack.x);
    EXPECT_EQ(a.detections[i].T_sensor_rack.y, b.detections[i].T_sensor_rack.y);
    EXPECT_EQ(a.detections[i].T_sensor_rack.yaw, b.detections[i].T_sensor_rack.yaw);
    EXPECT_EQ(a.detections[i].score, b.detections[i].score);
  }
  EXPECT_EQ(a.detections.size(), 2u);
}

// The reusing Detect: one result object and the detector's buffers carried from scan to
// scan (scenes with more, then fewer ROIs, then an empty scan) give what a fresh call gives.
TEST_F(DetectorTest, ReusedResultMatchesAFreshOne) {
  ThreadPool one(1), two(2);
  std::mt19937_64 noise_rng(5);
  std::vector<Scan> scans;
  for (int k = 0; k < 6; ++k) {
    RaycastScene scene;
    scene.AddRack(Model("rack-a"), Pose2(1.5 + 0.3 * k, 0.4 - 0.2 * k, 0.3 * k), 0);
    if (k % 2 == 0) scene.AddRack(Model("rack-b"), Pose2(1.5, -1.2, -1.0 + 0.2 * k), 1);
    if (k % 3 == 0) scene.AddBox(Pose2(3.0, 2.0, 0.2), 0.4, 0.3);
    scans.push_back(
        SimulateScan(*SensorPreset("ust10lx"), scene, Pose2(), NoiseModel{}, noise_rng, 0.0));
  }
  Scan empty = scans[0];
  for (float& r : empty.ranges) r = std::numeric_limits<float>::infinity();
  scans.push_back(empty);
  scans.push_back(scans[0]);
  DetectionResult reused;
  for (std::size_t k = 0; k < scans.size(); ++k) {
    ThreadPool& pool = k % 2 == 0 ? one : two;
    const DetectionResult fresh = detector_->Detect(scans[k], one);
    detector_->Detect(scans[k], pool, {}, &reused);
    ASSERT_EQ(fresh.candidates, reused.candidates) << "scan " << k;
    ASSERT_EQ(fresh.accepted, reused.accepted) << "scan " << k;
    ASSERT_EQ(fresh.rois.size(), reused.rois.size()) << "scan " << k;
    for (std::size_t i = 0; i < fresh.rois.size(); ++i) {
      EXPECT_EQ(fresh.rois[i].verdict, reused.rois[i].verdict) << "scan " << k << " roi " << i;
      EXPECT_EQ(fresh.rois[i].T_refined.x, reused.rois[i].T_refined.x);
      EXPECT_EQ(fresh.rois[i].T_refined.yaw, reused.rois[i].T_refined.yaw);
      EXPECT_EQ(fresh.rois[i].fit_error, reused.rois[i].fit_error);
    }
    ASSERT_EQ(fresh.detections.size(), reused.detections.size()) << "scan " << k;
    for (std::size_t i = 0; i < fresh.detections.size(); ++i) {
      const Detection &a = fresh.detections[i], &b = reused.detections[i];
      EXPECT_EQ(a.rack, b.rack);
      EXPECT_EQ(a.reference, b.reference);
      EXPECT_EQ(a.reference_name, b.reference_name);
      EXPECT_EQ(a.T_sensor_rack.x, b.T_sensor_rack.x);
      EXPECT_EQ(a.T_sensor_rack.y, b.T_sensor_rack.y);
      EXPECT_EQ(a.T_sensor_rack.yaw, b.T_sensor_rack.yaw);
      EXPECT_EQ(a.score, b.score);
      EXPECT_EQ(a.fit_error, b.fit_error);
      EXPECT_EQ(a.icp_iterations, b.icp_iterations);
      EXPECT_EQ(a.leg_fit, b.leg_fit);
    }
  }
}

TEST_F(DetectorTest, EmptyScanAndOnePoint) {
  ThreadPool pool(1);
  Scan empty;
  empty.angle_increment = 0.01;
  empty.range_max = 10;
  EXPECT_TRUE(detector_->Detect(empty, pool).detections.empty());
  EXPECT_TRUE(detector_->DetectPoints(Points2{Point2(1.0, 0.0)}, pool).detections.empty());
}

TEST_F(DetectorTest, RackHalfOutsideTheFieldOfViewIsNotInvented) {
  ThreadPool pool(1);
  std::mt19937_64 noise_rng(5);
  // The TiM571 sees 270 degrees: a rack straight behind is invisible, one at the edge of
  // the field of view shows some legs. Whatever is reported must be the real rack.
  const RackModel& rack = Model("rack-a");
  const Pose2 truth(-1.2, 1.9, 0.4);
  const DetectionResult r = detector_->Detect(ScanOfRack(rack, truth, noise_rng), pool);
  for (const Detection& d : r.detections) {
    EXPECT_LT(std::hypot(d.T_sensor_rack.x - truth.x, d.T_sensor_rack.y - truth.y), 0.1)
        << "a detection away from the only rack: (" << d.T_sensor_rack.x << ", " << d.T_sensor_rack.y << ")";
  }
}

TEST_F(DetectorTest, TwoRacksTouchingAreTwoDetections) {
  ThreadPool pool(1);
  std::mt19937_64 noise_rng(9);
  const RackModel& rack = Model("rack-a");
  RaycastScene scene;
  // Side by side along y, footprints touching (width 0.95 m).
  const Pose2 left(2.2, 0.5, 0.0), right(2.2, -0.46, 0.0);
  scene.AddRack(rack, left, 0);
  scene.AddRack(rack, right, 1);
  const Scan scan = SimulateScan(*SensorPreset("tim571"), scene, Pose2(), NoiseModel{}, noise_rng, 0.0);
  const DetectionResult r = detector_->Detect(scan, pool);
  int near_left = 0, near_right = 0;
  for (const Detection& d : r.detections) {
    if (std::hypot(d.T_sensor_rack.x - left.x, d.T_sensor_rack.y - left.y) < 0.05) ++near_left;
    if (std::hypot(d.T_sensor_rack.x - right.x, d.T_sensor_rack.y - right.y) < 0.05) ++near_right;
  }
  std::string got;
  for (const Detection& d : r.detections) {
    got += " " + d.rack + "(" + std::to_string(d.T_sensor_rack.x) + ", " + std::to_string(d.T_sensor_rack.y) + ", " +
           std::to_string(d.T_sensor_rack.yaw) + ")";
  }
  EXPECT_EQ(near_left, 1) << got << DescribeRois(r, left);
  EXPECT_EQ(near_right, 1) << got << DescribeRois(r, right);
}

// Two racks side by side with a rack's depth between them (the dock-approach scene of
// data/scans): the inner legs of one and the legs of the other, hidden behind them, make a
// third "rack" in between whose every check passes. It borrows legs that stand where the
// real racks' legs stand, and those two explain more free-standing legs than it does.
TEST_F(DetectorTest, PhantomBorrowingTheLegsOfItsNeighboursIsExplainedAway) {
  ThreadPool pool(1);
  const RackModel& rack = Model("rack-a");
  const Pose2 left(1.08, 0.0, 0.0), right(1.04, -1.65, -3.126);
  RaycastScene scene;
  scene.AddRack(rack, left, 0);
  scene.AddRack(rack, right, 1);
  scene.AddSegment({3.0, -6.0}, {3.0, 6.0});
  DetectorConfig no_rule;
  no_rule.coincident_leg = 0.0;
  const auto without = LoadDetector(kModels, {"rack-a", "rack-b"}, no_rule);
  int phantoms_without = 0, scans = 0;
  for (std::uint64_t seed = 1; seed <= 10; ++seed) {
    std::mt19937_64 rng(seed);
    const Scan scan = SimulateScan(*SensorPreset("ust10lx"), scene, Pose2(), NoiseModel{}, rng, 0.0);
    const auto describe = [&](const DetectionResult& r) {
      std::string got;
      for (const Detection& d : r.detections) {
        got += " " + d.rack + "(" + std::to_string(d.T_sensor_rack.x) + ", " + std::to_string(d.T_sensor_rack.y) +
               ", " + std::to_string(d.T_sensor_rack.yaw) + ")";
      }
      return got + DescribeRois(r, left);
    };
    const auto count = [&](const DetectionResult& r, int* real, int* other) {
      for (const Detection& d : r.detections) {
        const bool on_left = std::hypot(d.T_sensor_rack.x - left.x, d.T_sensor_rack.y - left.y) < 0.05;
        const bool on_right = std::hypot(d.T_sensor_rack.x - right.x, d.T_sensor_rack.y - right.y) < 0.05;
        (on_left || on_right ? *real : *other) += 1;
      }
    };
    const DetectionResult r = detector_->Detect(scan, pool);
    int real = 0, other = 0;
    count(r, &real, &other);
    EXPECT_EQ(real, 2) << "seed " << seed << ":" << describe(r);
    EXPECT_EQ(other, 0) << "seed " << seed << ":" << describe(r);
    int real_without = 0, other_without = 0;
    count(without->Detect(scan, pool), &real_without, &other_without);
    phantoms_without += other_without;
    ++scans;
  }
  // The scene does make the phantom: without the rule it is detected.
  EXPECT_GT(phantoms_without, 0) << "of " << scans << " scans";
  std::cout << "phantoms without the rule: " << phantoms_without << " in " << scans << " scans\n";
}

// The caps that bound a scan's cost say when they bit: the matcher's (a rack type that
// returned max_candidates) and the merge's (ROIs left out beyond max_rois).
TEST_F(DetectorTest, TheCapsSayWhenTheyBite) {
  ThreadPool pool(1);
  const RackModel& rack = Model("rack-a");
  RaycastScene scene;  // two racks apart: two ROIs at least
  scene.AddRack(rack, Pose2(1.8, 1.0, 0.1), 0);
  scene.AddRack(rack, Pose2(1.7, -1.1, -0.2), 1);
  scene.AddSegment({6.0, -6.0}, {6.0, 6.0});
  std::mt19937_64 rng(5);
  const Scan scan = SimulateScan(*SensorPreset("tim571"), scene, Pose2(), NoiseModel{}, rng, 0.0);
  const auto with = [](int max_candidates, int max_rois) {
    DetectorConfig c;
    c.matcher.max_candidates = max_candidates;
    c.merge.max_rois = max_rois;
    return LoadDetector(kModels, {"rack-a", "rack-b"}, c);
  };
  const DetectionResult free = with(1000, 200)->Detect(scan, pool);
  EXPECT_EQ(free.candidate_caps, 0);
  EXPECT_EQ(free.rois_left_out, 0);
  ASSERT_GE(free.rois.size(), 2u);
  ASSERT_GT(free.candidates, 4);

  const DetectionResult few = with(2, 200)->Detect(scan, pool);
  EXPECT_GE(few.candidate_caps, 1) << "rack-a's matcher returns its 2";
  EXPECT_LE(few.candidates, 4);
  EXPECT_EQ(few.rois_left_out, 0);

  const DetectionResult one = with(1000, 1)->Detect(scan, pool);
  EXPECT_EQ(one.candidate_caps, 0);
  EXPECT_EQ(one.rois.size(), 1u);
  EXPECT_EQ(one.rois_left_out, static_cast<int>(free.rois.size()) - 1)
      << "every ROI of the uncapped merge but the best";
}

TEST_F(DetectorTest, SearchHintRestrictsRackTypeAndWindow) {
  ThreadPool pool(1);
  std::mt19937_64 noise_rng(11);
  RaycastScene scene;
  scene.AddRack(Model("rack-a"), Pose2(2.0, 0.8, 0.0), 0);
  scene.AddRack(Model("rack-b"), Pose2(1.8, -1.0, 0.5), 1);
  const Scan scan = SimulateScan(*SensorPreset("tim571"), scene, Pose2(), NoiseModel{}, noise_rng, 0.0);
  SearchHint hint;
  hint.rack = "rack-b";
  const DetectionResult only_b = detector_->Detect(scan, pool, hint);
  ASSERT_EQ(only_b.detections.size(), 1u);
  EXPECT_EQ(only_b.detections[0].rack, "rack-b");
  SearchHint window;
  window.T_sensor_rack = Pose2(2.05, 0.75, 0.05);
  window.radius = 0.3;
  const DetectionResult near = detector_->Detect(scan, pool, window);
  ASSERT_EQ(near.detections.size(), 1u);
  EXPECT_EQ(near.detections[0].rack, "rack-a");
}

TEST(DetectorLoad, CorruptedModelFileIsAClearError) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / "rackdet_detector_test_models";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  for (const char* ext : {".rack", ".cascade", ".refs"}) {
    std::filesystem::copy_file(kModels + "/rack-a" + ext, dir / (std::string("rack-a") + ext));
  }
  {
    std::ofstream f(dir / "rack-a.cascade", std::ios::trunc);
    f << "rackdet-cascade 1\nthis is not a cascade\n";
  }
  try {
    LoadDetector(dir.string(), {"rack-a"}, DetectorConfig{});
    FAIL() << "a corrupted cascade loaded";
  } catch (const std::exception& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("rack-a.cascade"), std::string::npos) << what;
    EXPECT_NE(what.find(":2"), std::string::npos) << "no line number in: " << what;
  }
  std::filesystem::remove_all(dir);
}

TEST(DetectorLoad, MissingRackIsAClearError) {
  try {
    LoadDetector(kModels, {"rack-zz"}, DetectorConfig{});
    FAIL() << "a missing rack loaded";
  } catch (const std::exception& e) {
    EXPECT_NE(std::string(e.what()).find("rack-zz.rack"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace rackdet
