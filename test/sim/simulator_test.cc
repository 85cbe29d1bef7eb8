#include "rackdet/sim/simulator.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <stdexcept>

namespace rackdet {
namespace {

// The shipped models (models/rack-a.rack, rack-b.rack), built here so the test does not
// depend on the model loader.
RackModel RackA() {
  RackModel m;
  m.name = "rack-a";
  m.symmetry = 2;
  for (const double x : {0.55, -0.55})
    for (const double y : {0.45, -0.45})
      m.legs.push_back({RackLeg::Shape::kSquare, Point2(x, y), 0.05});
  return m;
}
RackModel RackB() {
  RackModel m;
  m.name = "rack-b";
  m.symmetry = 2;
  for (const double x : {0.4, -0.4})
    for (const double y : {0.3, -0.3})
      m.legs.push_back({RackLeg::Shape::kRound, Point2(x, y), 0.04});
  return m;
}

SensorSpec Tim571() { return *SensorPreset("tim571"); }

ScenarioConfig Config(const std::string& scenario, int scans, std::uint64_t seed = 1) {
  ScenarioConfig c;
  c.scenario = scenario;
  c.sensor = Tim571();
  c.racks = {RackA(), RackB()};
  c.seed = seed;
  c.scans = scans;
  return c;
}

// A wall across the x axis at x = d.
RaycastScene Wall(double d) {
  RaycastScene s;
  s.AddSegment(Point2(d, -100.0), Point2(d, 100.0));
  return s;
}

TEST(SensorPreset, Geometry) {
  const SensorSpec t = Tim571();
  EXPECT_EQ(t.beam_count, 811);
  EXPECT_NEAR(t.angle_min, DegToRad(-135.0), 1e-12);
  EXPECT_NEAR(t.angle_min + 810 * t.angle_increment, DegToRad(135.0), 1e-9);
  EXPECT_NEAR(t.scan_period, 1.0 / 15.0, 1e-12);
  EXPECT_DOUBLE_EQ(t.range_min, 0.05);
  EXPECT_DOUBLE_EQ(t.range_max, 25.0);
  const SensorSpec u = *SensorPreset("ust10lx");
  EXPECT_EQ(u.beam_count, 1081);
  EXPECT_NEAR(u.angle_min + 1080 * u.angle_increment, DegToRad(135.0), 1e-9);
  EXPECT_NEAR(u.scan_period, 0.025, 1e-12);
  const SensorSpec r = *SensorPreset("r2000");
  EXPECT_EQ(r.beam_count, 3600);
  EXPECT_NEAR(r.angle_min, -kPi, 1e-12);
  EXPECT_NEAR(r.angle_increment, DegToRad(0.1), 1e-15);
  EXPECT_FALSE(SensorPreset("lms100").has_value());
  for (const auto& name : SensorPresetNames()) EXPECT_TRUE(SensorPreset(name).has_value()) << name;
}

TEST(ParseSensor, PresetsAndCustom) {
  EXPECT_EQ(ParseSensor("ust10lx").beam_count, 1081);
  const SensorSpec c = ParseSensor("custom:180,0.5,361,0.1,12,20");
  EXPECT_EQ(c.name, "custom");
  EXPECT_EQ(c.beam_count, 361);
  EXPECT_NEAR(c.angle_min, -kPi / 2.0, 1e-12);
  EXPECT_NEAR(c.angle_increment, DegToRad(0.5), 1e-15);
  EXPECT_DOUBLE_EQ(c.range_max, 12.0);
  EXPECT_NEAR(c.scan_period, 0.05, 1e-12);
  EXPECT_THROW(ParseSensor("nope"), std::invalid_argument);
  EXPECT_THROW(ParseSensor("custom:180,0.5,361"), std::invalid_argument);
  EXPECT_THROW(ParseSensor("custom:180,0.5,36x,0.1,12,20"), std::invalid_argument);
  EXPECT_THROW(ParseSensor("custom:180,0.5,361,12,0.1,20"), std::invalid_argument);
}

TEST(SimulateScan, ExactRangesOnAWall) {
  const SensorSpec s = Tim571();
  std::vector<int> objects;
  const Scan scan = SimulateScanExact(s, Wall(2.0), Pose2(0.0, 0.0, 0.0), 0.5, &objects);
  ASSERT_EQ(scan.ranges.size(), 811u);
  EXPECT_DOUBLE_EQ(scan.stamp, 0.5);
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    const double a = scan.Angle(i);
    if (std::cos(a) > 2.0 / 25.0) {
      EXPECT_NEAR(scan.ranges[i], 2.0 / std::cos(a), 1e-5) << "beam " << i;
      EXPECT_EQ(objects[i], kBeamClutter);
    } else {
      // Beyond range_max or looking away: no echo.
      EXPECT_TRUE(std::isinf(scan.ranges[i])) << "beam " << i << " range " << scan.ranges[i];
      EXPECT_EQ(objects[i], kBeamNoReturn);
    }
  }
}

TEST(SimulateScan, SensorPoseMovesTheScan) {
  // The sensor 1 m before the wall, turned 90 deg left: the wall is now on its right.
  const Scan scan = SimulateScanExact(Tim571(), Wall(2.0), Pose2(1.0, 0.0, kPi / 2.0));
  const std::size_t right = 45 * 3;  // beam at -90 deg in the sensor frame
  EXPECT_NEAR(scan.Angle(right), -kPi / 2.0, 1e-9);
  EXPECT_NEAR(scan.ranges[right], 1.0, 1e-6);
}

TEST(SimulateScan, TooCloseIsInvalidNotAPoint) {
  SensorSpec s = Tim571();
  s.range_min = 0.5;
  const Scan scan = SimulateScanExact(s, Wall(0.3), Pose2());
  int too_close = 0;
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    if (std::cos(scan.Angle(i)) > 0.3 / 0.5) {  // true range < range_min
      EXPECT_TRUE(std::isnan(scan.ranges[i])) << "beam " << i << " range " << scan.ranges[i];
      ++too_close;
    }
  }
  EXPECT_GT(too_close, 250);
  for (const Point2& p : ScanToPoints(scan)) EXPECT_GE(p.norm(), 0.5);
}

TEST(SimulateScan, RangeNoiseStatistics) {
  // Only Gaussian range noise: over 20 scans of 811 beams the error has mean ~0 and the
  // configured sigma (constant plus proportional part) within 20 %.
  for (const double prop : {0.0, 0.004}) {
    NoiseModel noise = NoiseModel::None();
    noise.range_sigma = 0.01;
    noise.range_sigma_proportional = prop;
    const SensorSpec s = ParseSensor("custom:60,0.1,601,0.05,25,15");
    std::mt19937_64 rng(7);
    double sum = 0.0, sum2 = 0.0, expected_var = 0.0;
    int n = 0;
    for (int k = 0; k < 20; ++k) {
      const Scan scan = SimulateScan(s, Wall(3.0), Pose2(), noise, rng, 0.0);
      for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
        ASSERT_TRUE(scan.IsValid(i));
        const double truth = 3.0 / std::cos(scan.Angle(i));
        const double e = scan.ranges[i] - truth;
        sum += e;
        sum2 += e * e;
        expected_var += 0.01 * 0.01 + prop * truth * prop * truth;
        ++n;
      }
    }
    const double mean = sum / n;
    const double std = std::sqrt(sum2 / n - mean * mean);
    const double expected_std = std::sqrt(expected_var / n);
    EXPECT_NEAR(mean, 0.0, 4.0 * expected_std / std::sqrt(n)) << "prop " << prop;
    EXPECT_NEAR(std, expected_std, 0.2 * expected_std) << "prop " << prop;
  }
}

TEST(SimulateScan, DefaultNoiseIsCloseToTruth) {
  // The default model: almost every beam within 5 sigma of the wall; a few artifacts.
  std::mt19937_64 rng(3);
  std::vector<int> objects;
  const SensorSpec s = Tim571();
  const Scan scan = SimulateScan(s, Wall(2.0), Pose2(), NoiseModel(), rng, 0.0, &objects);
  int valid = 0, close = 0;
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    if (!scan.IsValid(i)) continue;
    ++valid;
    const double truth = 2.0 / std::cos(scan.Angle(i));
    const double sigma = std::hypot(0.01, 0.002 * truth);
    if (std::abs(scan.ranges[i] - truth) < 5.0 * sigma + 0.001) ++close;
  }
  EXPECT_GT(valid, 500);
  EXPECT_GE(close, valid - 10) << "valid " << valid;
}

TEST(SimulateScan, DropoutsAreInfNotPoints) {
  NoiseModel noise = NoiseModel::None();
  noise.dropout_probability = 0.5;
  std::mt19937_64 rng(11);
  std::vector<int> objects;
  const Scan scan = SimulateScan(Tim571(), Wall(2.0), Pose2(), noise, rng, 0.0, &objects);
  int dropped = 0, valid = 0;
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    const double a = scan.Angle(i);
    if (std::cos(a) <= 0.1) continue;  // no wall there anyway
    if (std::isinf(scan.ranges[i])) {
      ++dropped;
      EXPECT_EQ(objects[i], kBeamNoReturn);
    } else {
      ++valid;
      EXPECT_NEAR(scan.ranges[i], 2.0 / std::cos(a), 1e-5);
    }
  }
  const int total = dropped + valid;
  EXPECT_NEAR(dropped, total / 2, 4 * std::sqrt(total / 4.0)) << dropped << " of " << total;
  std::size_t finite = 0;
  for (const float r : scan.ranges) finite += std::isfinite(r) ? 1 : 0;
  EXPECT_EQ(ScanToPoints(scan).size(), finite);
  EXPECT_EQ(PointObjects(scan, objects).size(), finite);
}

TEST(SimulateScan, MixedPixelsLieBetweenForegroundAndBackground) {
  // A post at 1 m in front of a wall at 3 m; every edge beam mixes.
  RaycastScene scene = Wall(3.0);
  scene.AddCircle(Point2(1.0, 0.0), 0.1, 5);
  NoiseModel noise = NoiseModel::None();
  noise.mixed_pixel_probability = 1.0;
  std::mt19937_64 rng(5);
  std::vector<int> objects;
  const Scan scan = SimulateScan(Tim571(), scene, Pose2(), noise, rng, 0.0, &objects);
  int mixed = 0;
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    if (objects[i] != kBeamArtifact) continue;
    ++mixed;
    EXPECT_GT(scan.ranges[i], 0.9 - 1e-6) << "beam " << i;
    EXPECT_LT(scan.ranges[i], 3.0 / std::cos(scan.Angle(i)) + 1e-6) << "beam " << i;
    // Only next to the post's silhouette (+-5.7 deg).
    EXPECT_NEAR(std::abs(scan.Angle(i)), std::asin(0.1), 2.0 * scan.angle_increment)
        << "beam " << i;
  }
  EXPECT_GE(mixed, 2);
  EXPECT_LE(mixed, 4);
  int post = 0;
  for (const int id : objects) post += id == 5 ? 1 : 0;
  EXPECT_GT(post, 25);  // the post spans ~34 beams
}

TEST(SimulateScan, SpuriousReturnsAreShort) {
  NoiseModel noise = NoiseModel::None();
  noise.spurious_probability = 1.0;
  std::mt19937_64 rng(9);
  std::vector<int> objects;
  const Scan scan = SimulateScan(Tim571(), Wall(2.0), Pose2(), noise, rng, 0.0, &objects);
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    ASSERT_TRUE(scan.IsValid(i)) << "beam " << i;
    EXPECT_EQ(objects[i], kBeamArtifact);
    if (std::cos(scan.Angle(i)) > 0.1) {
      EXPECT_LE(scan.ranges[i], 2.0 / std::cos(scan.Angle(i)) + 1e-6);
    }
  }
}

TEST(SimulateScan, RangesAreQuantized) {
  NoiseModel noise;  // defaults: 1 mm steps
  std::mt19937_64 rng(2);
  const Scan scan = SimulateScan(Tim571(), Wall(2.0), Pose2(), noise, rng, 0.0);
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    if (!scan.IsValid(i)) continue;
    const double mm = scan.ranges[i] * 1000.0;
    EXPECT_NEAR(mm, std::round(mm), 1e-3) << "beam " << i;
  }
}

TEST(CountVisibleLegs, CountsLegsWithEnoughReturns) {
  const std::vector<int> objects = {RackPartObject(0, 0),
                                    RackPartObject(0, 0),
                                    RackPartObject(0, 1),
                                    RackPartObject(1, 2),
                                    RackPartObject(1, 2),
                                    RackPartObject(0, kRackPanelPart),
                                    RackPartObject(0, kRackPanelPart),
                                    kBeamClutter,
                                    kBeamArtifact,
                                    kBeamNoReturn};
  EXPECT_EQ(CountVisibleLegs(objects, 0, 1), 2);
  EXPECT_EQ(CountVisibleLegs(objects, 0, 2), 1);
  EXPECT_EQ(CountVisibleLegs(objects, 1, 2), 1);
  EXPECT_EQ(CountVisibleLegs(objects, 2, 1), 0);
  EXPECT_EQ(CountVisibleLegs({}, 0, 1), 0);
}

bool SameScans(const std::vector<SimFrame>& a, const std::vector<SimFrame>& b) {
  if (a.size() != b.size()) return false;
  for (std::size_t k = 0; k < a.size(); ++k) {
    const auto& ra = a[k].scan.ranges;
    const auto& rb = b[k].scan.ranges;
    if (ra.size() != rb.size()) return false;
    for (std::size_t i = 0; i < ra.size(); ++i) {
      const bool both_nan = std::isnan(ra[i]) && std::isnan(rb[i]);
      if (!both_nan && ra[i] != rb[i]) return false;
    }
  }
  return true;
}

TEST(SimulateScenario, SameSeedSameScansOtherSeedOthers) {
  for (const auto& name : ScenarioNames()) {
    const auto a = SimulateScenario(Config(name, 20, 4));
    const auto b = SimulateScenario(Config(name, 20, 4));
    const auto c = SimulateScenario(Config(name, 20, 5));
    EXPECT_TRUE(SameScans(a, b)) << name;
    EXPECT_FALSE(SameScans(a, c)) << name;
  }
}

TEST(SimulateScenario, UnknownNamesThrow) {
  EXPECT_THROW(SimulateScenario(Config("moon-landing", 3)), std::invalid_argument);
  ScenarioConfig c = Config("dock-approach", 3);
  c.target_rack = "rack-z";
  EXPECT_THROW(SimulateScenario(c), std::invalid_argument);
}

// Points tagged as a rack's legs lie on those legs (at the truth pose, within the noise).
void ExpectLegPointsOnLegs(const SimFrame& f, const std::vector<RackModel>& racks,
                           const std::string& what) {
  const Points2 points = ScanToPoints(f.scan);
  const std::vector<int> objects = PointObjects(f.scan, f.beam_objects);
  ASSERT_EQ(points.size(), objects.size());
  for (std::size_t t = 0; t < f.truth.size(); ++t) {
    const RackModel* model = nullptr;
    for (const auto& r : racks) model = r.name == f.truth[t].rack ? &r : model;
    ASSERT_NE(model, nullptr);
    const Pose2 T_rack_sensor = f.truth[t].T_sensor_rack.Inverse();
    for (std::size_t k = 0; k < points.size(); ++k) {
      if (ObjectRackIndex(objects[k]) != f.truth_rack_index[t] || ObjectLegIndex(objects[k]) < 0)
        continue;
      const RackLeg& leg = model->legs[static_cast<std::size_t>(ObjectLegIndex(objects[k]))];
      const Point2 p_rack = T_rack_sensor * points[k];
      const double range = points[k].norm();
      const double slack = 6.0 * std::hypot(0.01, 0.002 * range) + 0.002 + 0.0005 * range;
      EXPECT_LT((p_rack - leg.center).norm(), leg.size * 0.71 + slack) << what << " point " << k;
    }
  }
}

TEST(SimulateScenario, DockApproachDrivesUnderTheTarget) {
  for (const std::string rack : {"rack-a", "rack-b"}) {
    ScenarioConfig c = Config("dock-approach", 200, 3);
    c.target_rack = rack;
    const auto frames = SimulateScenario(c);
    ASSERT_EQ(frames.size(), 200u);
    double closest = 1e9;
    for (std::size_t k = 0; k < frames.size(); ++k) {
      const SimFrame& f = frames[k];
      EXPECT_NEAR(f.scan.stamp, static_cast<double>(k) / 15.0, 1e-9);
      ASSERT_FALSE(f.truth.empty()) << rack << " frame " << k;
      ASSERT_EQ(f.truth.size(), f.truth_rack_index.size());
      ASSERT_EQ(f.truth.size(), f.legs_visible.size());
      EXPECT_EQ(f.truth[0].rack, rack);
      EXPECT_EQ(f.truth_rack_index[0], 0);
      // The target sits at the world origin.
      const Pose2 T_world_rack = f.T_world_sensor * f.truth[0].T_sensor_rack;
      EXPECT_NEAR(T_world_rack.x, 0.0, 1e-9);
      EXPECT_NEAR(T_world_rack.y, 0.0, 1e-9);
      EXPECT_NEAR(AngleDiff(T_world_rack.yaw, 0.0), 0.0, 1e-9);
      for (const auto& t : f.truth) {
        EXPECT_GT(t.T_sensor_rack.yaw, -kPi);
        EXPECT_LE(t.T_sensor_rack.yaw, kPi);
        EXPECT_LE(std::hypot(t.T_sensor_rack.x, t.T_sensor_rack.y), c.sensor.range_max);
      }
      const double d = std::hypot(f.truth[0].T_sensor_rack.x, f.truth[0].T_sensor_rack.y);
      closest = std::min(closest, d);
      if (k == 0) {
        EXPECT_GT(d, 2.9);
        EXPECT_LT(d, 4.2);
        // A 4 cm leg at 4 m gets one or two beams of a TiM571 (0.23 m apart at 4 m).
        EXPECT_GE(CountVisibleLegs(f.beam_objects, 0, 1), 2)
            << "the target's legs should be in view";
      }
      if (k > 0) {
        const Pose2& p = frames[k - 1].T_world_sensor;
        const double step = std::hypot(f.T_world_sensor.x - p.x, f.T_world_sensor.y - p.y);
        // <= 0.5 m/s while driving; a jump only when a new approach starts.
        if (step > 0.5 / 15.0 + 1e-9) {
          EXPECT_GT(step, 1.5) << rack << " frame " << k;
        }
      }
      ExpectLegPointsOnLegs(f, c.racks, rack + " frame " + std::to_string(k));
    }
    EXPECT_LT(closest, 0.05) << rack << ": the robot should end under the rack";
  }
}

TEST(SimulateScenario, UnderRackStaysUnder) {
  const auto frames = SimulateScenario(Config("under-rack", 60, 2));
  for (const SimFrame& f : frames) {
    ASSERT_FALSE(f.truth.empty());
    EXPECT_EQ(f.truth[0].rack, "rack-a");
    EXPECT_LT(std::hypot(f.truth[0].T_sensor_rack.x, f.truth[0].T_sensor_rack.y), 0.15);
    EXPECT_GE(f.legs_visible[0], 2);
    ExpectLegPointsOnLegs(f, Config("under-rack", 0).racks, "under-rack");
  }
}

// Between a rack's legs, under its lowest shelf, nothing stands at scan height: clutter is
// placed clear of the racks and people walk around them (they once walked through them, and
// a true rack with a person's legs inside looked occupied).
TEST(SimulateScenario, NothingStandsBetweenARacksLegs) {
  int clutter_points = 0;
  for (const std::string scenario : {"dock-approach", "under-rack", "aisle", "look-alike"}) {
    for (std::uint64_t seed = 1; seed <= 12; ++seed) {
      const ScenarioConfig c = Config(scenario, 150, seed);
      for (const SimFrame& f : SimulateScenario(c)) {
        const Points2 points = ScanToPoints(f.scan);
        const std::vector<int> objects = PointObjects(f.scan, f.beam_objects);
        for (const TruthRack& t : f.truth) {
          const RackModel* model = nullptr;
          for (const auto& r : c.racks) model = r.name == t.rack ? &r : model;
          ASSERT_NE(model, nullptr);
          double hx = 0.0, hy = 0.0;  // the legs' extent, less 5 cm for the range noise
          for (const RackLeg& leg : model->legs) {
            hx = std::max(hx, std::abs(leg.center.x()) + leg.size / 2.0 - 0.05);
            hy = std::max(hy, std::abs(leg.center.y()) + leg.size / 2.0 - 0.05);
          }
          const Pose2 T_rack_sensor = t.T_sensor_rack.Inverse();
          for (std::size_t k = 0; k < points.size(); ++k) {
            if (objects[k] != kBeamClutter && ObjectLookAlikeKind(objects[k]) < 0) continue;
            ++clutter_points;
            const Point2 q = T_rack_sensor * points[k];
            EXPECT_FALSE(std::abs(q.x()) < hx && std::abs(q.y()) < hy)
                << scenario << " seed " << seed << " t " << f.scan.stamp << ": a return of clutter at ("
                << q.x() << ", " << q.y() << ") inside " << t.rack;
          }
        }
      }
    }
  }
  EXPECT_GT(clutter_points, 100000);
}

TEST(SimulateScenario, AisleShowsBothRackTypes) {
  const auto frames = SimulateScenario(Config("aisle", 300, 6));
  std::set<std::string> seen_visible;
  std::set<int> racks_seen;
  for (const SimFrame& f : frames) {
    for (std::size_t t = 0; t < f.truth.size(); ++t) {
      racks_seen.insert(f.truth_rack_index[t]);
      if (f.legs_visible[t] >= 2) seen_visible.insert(f.truth[t].rack);
    }
    ExpectLegPointsOnLegs(f, Config("aisle", 0).racks, "aisle");
  }
  EXPECT_EQ(seen_visible.size(), 2u);
  EXPECT_GE(racks_seen.size(), 6u);
}

TEST(SimulateScenario, ClutterNegativeHasNoRack) {
  const auto frames = SimulateScenario(Config("clutter-negative", 60, 8));
  ASSERT_EQ(frames.size(), 60u);
  for (const SimFrame& f : frames) {
    EXPECT_TRUE(f.truth.empty());
    int clutter = 0;
    for (std::size_t i = 0; i < f.beam_objects.size(); ++i) {
      EXPECT_LT(f.beam_objects[i], 0) << "no beam may hit a rack part";
      clutter += f.beam_objects[i] == kBeamClutter ? 1 : 0;
    }
    EXPECT_GT(clutter, 100);  // a room full of things
  }
}

// The worst case of the detector's cost: a grid of free-standing posts with the racks (only
// they are truth) among them, which the robot approaches, into the target.
TEST(SimulateScenario, ForestIsAGridOfPostsAroundTheRacks) {
  ScenarioConfig config = Config("forest", 400, 3);
  config.noise = NoiseModel{};
  config.noise.range_sigma = config.noise.range_sigma_proportional = 0.0;
  const auto frames = SimulateScenario(config);
  ASSERT_EQ(frames.size(), 400u);
  std::set<int> racks;
  double nearest = 1e9;  // the sensor's closest approach to the target's centre
  for (const SimFrame& f : frames) {
    for (std::size_t t = 0; t < f.truth.size(); ++t) racks.insert(f.truth_rack_index[t]);
    for (std::size_t t = 0; t < f.truth.size(); ++t) {
      if (f.truth_rack_index[t] == 0)
        nearest = std::min(nearest, std::hypot(f.truth[t].T_sensor_rack.x, f.truth[t].T_sensor_rack.y));
    }
  }
  EXPECT_GE(racks.size(), 2u);
  EXPECT_LE(racks.size(), 3u);
  EXPECT_LT(nearest, 0.3) << "the robot drives in under the target";
  // The posts: runs of two or more consecutive clutter returns within a leg's width (6 cm),
  // standing free (the points before and after them 20 cm away or more; not a wall's). Where
  // the robot looks across the grid, many of them in one scan.
  const auto posts_in = [](const SimFrame& f) {
    const Points2 points = ScanToPoints(f.scan);
    const std::vector<int> objects = PointObjects(f.scan, f.beam_objects);
    int posts = 0;
    for (std::size_t i = 0; i < points.size();) {
      std::size_t j = i;
      while (j + 1 < points.size() && (points[j + 1] - points[j]).norm() < 0.03) ++j;
      const bool clutter = std::all_of(objects.begin() + static_cast<long>(i),
                                       objects.begin() + static_cast<long>(j) + 1,
                                       [](int o) { return o == kBeamClutter; });
      const bool apart = (i == 0 || (points[i - 1] - points[i]).norm() > 0.2) &&
                         (j + 1 == points.size() || (points[j + 1] - points[j]).norm() > 0.2);
      if (clutter && apart && j > i && (points[j] - points[i]).norm() <= 0.06) ++posts;
      i = j + 1;
    }
    return posts;
  };
  int most = 0;
  for (const SimFrame& f : frames) most = std::max(most, posts_in(f));
  // (34-72 on seeds 1-12 here; the other scenes have at most 12: walls, clutter, racks.)
  EXPECT_GE(most, 25) << "free-standing posts in one scan, at most";
  std::printf("[          ] at most %d posts in a scan\n", most);
}

// Things that look like racks, every kind of them in view, and real racks of both types
// among them; only the real racks are truth, and the robot comes close to the look-alikes.
TEST(SimulateScenario, LookAlikeShowsEveryKindBesideRealRacks) {
  for (const std::uint64_t seed : {3u, 9u}) {
    const ScenarioConfig c = Config("look-alike", 300, seed);
    const auto frames = SimulateScenario(c);
    ASSERT_EQ(frames.size(), 300u);
    std::vector<int> returns(kLookAlikeKinds, 0);
    std::set<std::string> types;
    int visible = 0;  // truth racks with 3 legs or more in view
    double closest_look_alike = 1e9;
    for (const SimFrame& f : frames) {
      ASSERT_FALSE(f.truth.empty()) << "seed " << seed << " t " << f.scan.stamp;
      for (std::size_t t = 0; t < f.truth.size(); ++t) {
        types.insert(f.truth[t].rack);
        visible += f.legs_visible[t] >= 3 ? 1 : 0;
      }
      const Points2 points = ScanToPoints(f.scan);
      const std::vector<int> objects = PointObjects(f.scan, f.beam_objects);
      for (std::size_t k = 0; k < points.size(); ++k) {
        const int kind = ObjectLookAlikeKind(objects[k]);
        if (kind < 0) continue;
        ++returns[static_cast<std::size_t>(kind)];
        if (kind != static_cast<int>(LookAlike::kPerson))
          closest_look_alike = std::min(closest_look_alike, points[k].norm());
      }
      ExpectLegPointsOnLegs(f, c.racks, "look-alike seed " + std::to_string(seed));
    }
    for (int kind = 0; kind < kLookAlikeKinds; ++kind)
      EXPECT_GT(returns[static_cast<std::size_t>(kind)], 100) << "seed " << seed << " kind " << kind;
    EXPECT_EQ(types.size(), 2u) << "seed " << seed << ": every rack type is placed";
    EXPECT_GT(visible, 20) << "seed " << seed;
    // The first episode approaches a look-alike head-on, up to under it or 0.3-0.6 m before it.
    EXPECT_LT(closest_look_alike, 1.2) << "seed " << seed;
  }
}

TEST(SimulateScenario, LookAlikeObjectIds) {
  std::set<int> ids;
  for (int kind = 0; kind < kLookAlikeKinds; ++kind) {
    const int id = LookAlikeObject(static_cast<LookAlike>(kind));
    ids.insert(id);
    EXPECT_EQ(ObjectLookAlikeKind(id), kind);
    EXPECT_EQ(ObjectRackIndex(id), -1);
    EXPECT_EQ(ObjectLegIndex(id), -1);
  }
  EXPECT_EQ(ids.size(), static_cast<std::size_t>(kLookAlikeKinds));
  for (const int id : {kBeamClutter, kBeamNoReturn, kBeamArtifact, 0, RackPartObject(3, 2)})
    EXPECT_EQ(ObjectLookAlikeKind(id), -1) << id;
}

TEST(SimulateScenario, InvalidBeamsNeverBecomePoints) {
  ScenarioConfig c = Config("dock-approach", 10, 12);
  c.noise.dropout_probability = 0.2;
  for (const SimFrame& f : SimulateScenario(c)) {
    std::size_t valid = 0;
    for (std::size_t i = 0; i < f.scan.ranges.size(); ++i) valid += f.scan.IsValid(i) ? 1 : 0;
    const Points2 points = ScanToPoints(f.scan);
    ASSERT_EQ(points.size(), valid);
    for (const Point2& p : points) {
      ASSERT_TRUE(std::isfinite(p.x()) && std::isfinite(p.y()));
      EXPECT_GE(p.norm(), c.sensor.range_min - 1e-6);
      EXPECT_LE(p.norm(), c.sensor.range_max + 1e-6);
    }
  }
}

TEST(SimulateScenario, ZeroScans) { EXPECT_TRUE(SimulateScenario(Config("aisle", 0)).empty()); }

}  // namespace
}  // namespace rackdet
