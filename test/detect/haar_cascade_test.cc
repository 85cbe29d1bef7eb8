#include "rackdet/detect/haar_cascade.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <limits>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "rackdet/formats/cascade_io.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/sim/raycast.h"
#include "rackdet/sim/simulator.h"
#include "support/synthetic_windows.h"

namespace rackdet {
namespace {

using testing::Uniform;

Window RandomWindow(std::mt19937_64& rng, double density) {
  Window w;
  for (auto& c : w.cells) c = Uniform(rng, 0.0, 1.0) < density ? 1 : 0;
  return w;
}

TEST(ExtractWindowTest, CellMappingIsCentredOnTheRackOrigin) {
  const double res = 0.05;
  const Pose2 T_sensor_rack(2.0, 1.0, 0.0);
  // Cell centres relative to the rack origin: (col - 12) * res, (row - 10) * res.
  const std::vector<std::tuple<double, double, int, int>> cases = {
      {0.0, 0.0, 12, 10}, {0.05, 0.0, 13, 10}, {0.0, 0.05, 12, 11}, {-0.6, -0.5, 0, 0},
      {0.6, 0.5, 24, 20}, {0.024, -0.024, 12, 10}, {-0.026, 0.026, 11, 11}};
  for (const auto& [x, y, col, row] : cases) {
    const Window w = ExtractWindow(Points2{T_sensor_rack * Point2(x, y)}, T_sensor_rack, res);
    EXPECT_EQ(w.Count(), 1) << "point (" << x << ", " << y << ")";
    EXPECT_EQ(w.at(col, row), 1) << "point (" << x << ", " << y << ") expected in cell (" << col << ", " << row << ")";
  }
  // Just outside the window on each side.
  for (const Point2& p : {Point2(0.626, 0.0), Point2(-0.626, 0.0), Point2(0.0, 0.526), Point2(0.0, -0.526)}) {
    EXPECT_EQ(ExtractWindow(Points2{T_sensor_rack * p}, T_sensor_rack, res).Count(), 0) << p.transpose();
  }
}

// The fast cut (the strips of binned points near the pose) against the plain one over every
// point, on random scenes and poses, with points on and just outside the windows' edges,
// duplicates, and non-finite points.
TEST(ExtractWindowTest, BinnedPointsCutTheSameWindows) {
  std::mt19937 rng(20261218);
  std::uniform_real_distribution<double> coord(-4.0, 4.0), yaw(-M_PI, M_PI), unit(0.0, 1.0);
  const double res = 0.0528;
  PointStrips strips;
  int cells = 0;
  for (int trial = 0; trial < 300; ++trial) {
    Points2 points;
    const Pose2 T_sensor_rack(coord(rng), coord(rng), yaw(rng));
    for (int i = 0; i < 400; ++i) points.push_back(Point2(coord(rng), coord(rng)));
    // Points at the window's corners and edges in the rack frame, and a hair outside them.
    for (const double u : {-12.5, -12.5 + 1e-12, 12.5 - 1e-12, 12.5, 0.0}) {
      for (const double v : {-10.5, -10.5 + 1e-12, 10.5 - 1e-12, 10.5, 0.0}) {
        points.push_back(T_sensor_rack * Point2(u * res, v * res));
      }
    }
    for (int i = 0; i < 50; ++i) {  // a cluster around the rack, duplicated
      const Point2 p =
          T_sensor_rack * Point2((unit(rng) - 0.5) * 30 * res, (unit(rng) - 0.5) * 25 * res);
      points.push_back(p);
      points.push_back(p);
    }
    points.push_back(Point2(std::nan(""), 0.0));
    points.push_back(Point2(0.0, std::numeric_limits<double>::infinity()));
    // A far outlier now and then: the strips then widen to keep their count bounded.
    if (trial % 3 == 0) points.push_back(Point2(trial % 2 == 0 ? 1e7 : -1e7, 3.0));
    BinByX(points, &strips);
    const Window slow = ExtractWindow(points, T_sensor_rack, res);
    ASSERT_EQ(ExtractWindow(strips, T_sensor_rack, res), slow) << "trial " << trial;
    cells += slow.Count();
  }
  EXPECT_GT(cells, 300 * 20) << "the windows were not empty";
  BinByX(Points2{}, &strips);
  EXPECT_EQ(ExtractWindow(strips, Pose2(0.0, 0.0, 0.0), res).Count(), 0);
  BinByX(Points2{Point2(1e7, 0.0), Point2(-1e7, 0.0)}, &strips);
  EXPECT_LE(strips.strips(), PointStrips::kMaxStrips);
  // Poses far beyond the strips, either way, and a NaN one: empty windows.
  for (const double x : {1e30, -1e30, std::nan("")}) {
    EXPECT_EQ(ExtractWindow(strips, Pose2(x, 0.0, 0.3), res).Count(), 0) << x;
  }
}

// The jittered windows of the 2nd classifier: moved into one window's cells once, then
// shifted, against a cut at each shifted pose. Random points (none on a cell edge, where
// the two roundings could part) around random poses.
TEST(ExtractWindowTest, ShiftedWindowsAreTheWindowsAtTheShiftedPoses) {
  std::mt19937 rng(20261224);
  std::uniform_real_distribution<double> coord(-4.0, 4.0), yaw(-M_PI, M_PI), unit(0.0, 1.0);
  const double res = 0.0528, jitter = 0.5;
  PointStrips strips;
  std::vector<Point2> uv(2048);
  int cells = 0;
  for (int trial = 0; trial < 200; ++trial) {
    const Pose2 base(coord(rng), coord(rng), yaw(rng));
    Points2 points;
    for (int i = 0; i < 300; ++i) points.push_back(Point2(coord(rng), coord(rng)));
    for (int i = 0; i < 100; ++i) {
      points.push_back(base * Point2((unit(rng) - 0.5) * 27 * res, (unit(rng) - 0.5) * 23 * res));
    }
    BinByX(points, &strips);
    const int n = WindowCoordinates(strips, base, res, jitter, uv.data(), static_cast<int>(uv.size()));
    ASSERT_GE(n, 0);
    const double c = std::cos(base.yaw), s = std::sin(base.yaw), step = jitter * res;
    for (int a = -1; a <= 1; ++a) {
      for (int b = -1; b <= 1; ++b) {
        const Pose2 p(base.x + step * (c * a - s * b), base.y + step * (s * a + c * b), base.yaw);
        const Window direct = ExtractWindow(points, p, res);
        ASSERT_EQ(CutShifted(uv.data(), n, a * jitter, b * jitter), direct)
            << "trial " << trial << " shift " << a << "," << b;
        cells += direct.Count();
      }
    }
    // Too small a buffer is told, not overrun.
    if (n > 0) {
      EXPECT_EQ(WindowCoordinates(strips, base, res, jitter, uv.data(), n - 1), -1);
    }
  }
  EXPECT_GT(cells, 200 * 9 * 20) << "the windows were not empty";
}

TEST(ExtractWindowTest, FollowsTheCandidateHeading) {
  // Rack rotated by 90 degrees: its x axis is the sensor's y axis.
  const Pose2 T_sensor_rack(1.0, 0.0, kPi / 2);
  const Window w = ExtractWindow(Points2{Point2(1.0, 0.2)}, T_sensor_rack, 0.05);  // rack x = +0.2
  EXPECT_EQ(w.at(16, 10), 1);
  EXPECT_EQ(w.Count(), 1);
}

TEST(ExtractWindowTest, HalfTurnIsTheRotatedWindow) {
  std::mt19937_64 rng(7);
  for (int trial = 0; trial < 50; ++trial) {
    Points2 pts;
    for (int i = 0; i < 200; ++i) pts.emplace_back(Uniform(rng, -1.0, 3.0), Uniform(rng, -2.0, 2.0));
    const Pose2 T(Uniform(rng, 0.5, 2.0), Uniform(rng, -1.0, 1.0), Uniform(rng, -kPi, kPi));
    const Pose2 T_flip(T.x, T.y, WrapAngle(T.yaw + kPi));
    const Window a = RotateHalfTurn(ExtractWindow(pts, T, 0.0528));
    const Window b = ExtractWindow(pts, T_flip, 0.0528);
    EXPECT_EQ(a, b) << "trial " << trial;  // random points never sit on a cell border
  }
}

TEST(IntegralImageTest, MatchesBruteForceOnEveryRectangle) {
  std::mt19937_64 rng(1);
  for (double density : {0.0, 0.05, 0.5, 1.0}) {
    const Window w = RandomWindow(rng, density);
    const IntegralImage ii = ComputeIntegralImage(w);
    for (int r0 = 0; r0 < kWindowRows; ++r0) {
      for (int c0 = 0; c0 < kWindowCols; ++c0) {
        for (int h = 1; r0 + h <= kWindowRows; ++h) {
          for (int wd = 1; c0 + wd <= kWindowCols; ++wd) {
            int brute = 0;
            for (int r = r0; r < r0 + h; ++r) {
              for (int c = c0; c < c0 + wd; ++c) brute += w.at(c, r);
            }
            ASSERT_EQ(ii.RectSum(c0, r0, wd, h), brute)
                << "rect (" << c0 << ", " << r0 << ") " << wd << "x" << h << " density " << density;
          }
        }
      }
    }
  }
}

TEST(HaarFeatureTest, EnumerationCoversEveryPositionAndSizeOnce) {
  const std::vector<HaarFeature> features = EnumerateHaarFeatures();
  // Per type: sum over unit sizes of the positions that fit (see the header comment).
  auto count = [](int ux, int uy) {
    long n = 0;
    for (int h = 1; h * uy <= kWindowRows; ++h) {
      for (int w = 1; w * ux <= kWindowCols; ++w) n += (kWindowCols - w * ux + 1) * (kWindowRows - h * uy + 1);
    }
    return n;
  };
  const long expected = count(2, 1) + count(1, 2) + count(3, 1) + count(1, 3) + count(2, 2) + count(3, 3);
  EXPECT_EQ(static_cast<long>(features.size()), expected);
  EXPECT_EQ(expected, 141796);
  std::set<std::tuple<int, int, int, int, int>> unique;
  for (const HaarFeature& f : features) {
    ASSERT_TRUE(f.Valid());
    unique.insert({static_cast<int>(f.type), f.col, f.row, f.cell_w, f.cell_h});
  }
  EXPECT_EQ(unique.size(), features.size());
}

TEST(HaarFeatureTest, IntegralImageValuesMatchDirectSums) {
  std::mt19937_64 rng(2);
  const std::vector<HaarFeature> features = EnumerateHaarFeatures();
  for (double density : {0.03, 0.2, 0.6}) {
    const Window w = RandomWindow(rng, density);
    const IntegralImage ii = ComputeIntegralImage(w);
    for (std::size_t i = 0; i < features.size(); ++i) {
      const HaarFeature& f = features[i];
      const std::int32_t direct = EvaluateFeatureDirect(f, w);
      ASSERT_EQ(EvaluateFeature(f, ii), direct) << HaarTypeName(f.type) << " #" << i;
      ASSERT_EQ(EvaluateTaps(CompileFeature(f), ii.sum.data()), direct) << HaarTypeName(f.type) << " #" << i;
    }
  }
}

TEST(HaarFeatureTest, LayoutsHaveTheDocumentedSigns) {
  Window w;
  w.set(0, 0, 1);  // top-left unit of every feature at (0, 0) with 1x1 units
  for (HaarType t : {HaarType::kEdgeX, HaarType::kEdgeY, HaarType::kLineX, HaarType::kLineY, HaarType::kChecker,
                     HaarType::kCenterSurround}) {
    EXPECT_EQ(EvaluateFeatureDirect({t, 0, 0, 1, 1}, w), t <= HaarType::kEdgeY || t == HaarType::kChecker ? 1 : -1)
        << HaarTypeName(t);
  }
  Window centre;
  centre.set(1, 1, 1);
  EXPECT_EQ(EvaluateFeatureDirect({HaarType::kCenterSurround, 0, 0, 1, 1}, centre), 8);
  Window middle;
  middle.set(1, 0, 1);
  EXPECT_EQ(EvaluateFeatureDirect({HaarType::kLineX, 0, 0, 1, 1}, middle), 2);
}

/// A random cascade whose stage thresholds let about half of the windows through each
/// stage, so deep stages are exercised.
HaarCascade RandomCascade(std::mt19937_64& rng, int stages, int stumps_per_stage) {
  const std::vector<HaarFeature> features = EnumerateHaarFeatures();
  std::vector<Window> calib;
  for (int i = 0; i < 200; ++i) calib.push_back(RandomWindow(rng, Uniform(rng, 0.02, 0.3)));
  std::vector<CascadeStage> out;
  std::vector<Window> alive = calib;
  for (int s = 0; s < stages; ++s) {
    CascadeStage st;
    for (int k = 0; k < stumps_per_stage; ++k) {
      Stump stump;
      stump.feature = features[static_cast<std::size_t>(rng() % features.size())];
      stump.threshold = EvaluateFeatureDirect(stump.feature, calib[static_cast<std::size_t>(rng() % calib.size())]);
      stump.left = Uniform(rng, -1.0, 1.0);
      stump.right = Uniform(rng, -1.0, 1.0);
      st.stumps.push_back(stump);
    }
    std::vector<double> sums;
    for (const Window& w : alive) {
      double sum = 0.0;
      for (const Stump& stump : st.stumps) sum += EvaluateFeatureDirect(stump.feature, w) < stump.threshold ? stump.left : stump.right;
      sums.push_back(sum);
    }
    std::sort(sums.begin(), sums.end());
    st.threshold = sums.empty() ? 0.0 : sums[sums.size() / 4];
    std::vector<Window> next;
    for (std::size_t i = 0; i < alive.size(); ++i) {
      double sum = 0.0;
      for (const Stump& stump : st.stumps) sum += EvaluateFeatureDirect(stump.feature, alive[i]) < stump.threshold ? stump.left : stump.right;
      if (sum >= st.threshold) next.push_back(alive[i]);
    }
    alive = next;
    out.push_back(st);
  }
  return HaarCascade(out, 0.0528, "random");
}

/// The cascade by the obvious evaluation: direct feature sums, no integral image.
CascadeResult DirectEvaluate(const HaarCascade& cascade, const Window& w) {
  CascadeResult r;
  r.accepted = true;
  for (int s = 0; s < cascade.stage_count(); ++s) {
    const CascadeStage& st = cascade.stages()[static_cast<std::size_t>(s)];
    double sum = 0.0;
    for (const Stump& stump : st.stumps) sum += EvaluateFeatureDirect(stump.feature, w) < stump.threshold ? stump.left : stump.right;
    r.last_sum = sum;
    if (sum < st.threshold) {
      r.accepted = false;
      return r;
    }
    r.stages_passed = s + 1;
  }
  return r;
}

TEST(HaarCascadeTest, EvaluatorMatchesDirectFeatureSums) {
  std::mt19937_64 rng(3);
  const HaarCascade cascade = RandomCascade(rng, 6, 8);
  std::vector<int> passed_histogram(7, 0);
  for (int i = 0; i < 2000; ++i) {
    const Window w = RandomWindow(rng, Uniform(rng, 0.02, 0.3));
    const CascadeResult fast = cascade.Evaluate(w);
    const CascadeResult slow = DirectEvaluate(cascade, w);
    ASSERT_EQ(fast.accepted, slow.accepted) << "window " << i;
    ASSERT_EQ(fast.stages_passed, slow.stages_passed) << "window " << i;
    ASSERT_EQ(fast.last_sum, slow.last_sum) << "window " << i;
    double confidence = -1.0;
    ASSERT_EQ(cascade.Classify(w, &confidence), slow.accepted);
    ASSERT_EQ(confidence, fast.score);
    ++passed_histogram[static_cast<std::size_t>(fast.stages_passed)];
  }
  // The test only means something if windows stop at every depth, and some pass.
  for (std::size_t k = 0; k < passed_histogram.size(); ++k) {
    EXPECT_GT(passed_histogram[k], 0) << "no window stopped after " << k << " stages";
  }
}

TEST(HaarCascadeTest, ScoreIsMonotoneInDepthAndMatchesTheDecision) {
  std::mt19937_64 rng(4);
  const HaarCascade cascade = RandomCascade(rng, 5, 6);
  for (int i = 0; i < 1000; ++i) {
    const CascadeResult r = cascade.Evaluate(RandomWindow(rng, Uniform(rng, 0.02, 0.3)));
    ASSERT_EQ(r.accepted, r.score >= cascade.accept_score()) << "score " << r.score;
    const int evaluated = r.accepted ? r.stages_passed - 1 : r.stages_passed;
    ASSERT_GE(r.score, evaluated);
    ASSERT_LE(r.score, evaluated + 1.0);
    ASSERT_EQ(r.accepted, r.last_margin >= 0.0);
  }
}

TEST(HaarCascadeTest, EmptyCascadeAcceptsEverything) {
  const HaarCascade empty;
  EXPECT_EQ(empty.stage_count(), 0);
  EXPECT_TRUE(empty.Classify(Window{}));
}

// --- File format --------------------------------------------------------------------

std::string Serialize(const HaarCascade& c) {
  std::ostringstream os;
  WriteHaarCascade(os, c, "test cascade\nsecond comment line");
  return os.str();
}

TEST(CascadeIoTest, RoundTripGivesIdenticalDecisions) {
  std::mt19937_64 rng(5);
  const HaarCascade cascade = RandomCascade(rng, 4, 7);
  std::istringstream in(Serialize(cascade));
  const HaarCascade loaded = ParseHaarCascade(in, "memory");
  EXPECT_EQ(loaded.stage_count(), cascade.stage_count());
  EXPECT_EQ(loaded.weak_count(), cascade.weak_count());
  EXPECT_EQ(loaded.resolution(), cascade.resolution());
  EXPECT_EQ(loaded.rack(), "random");
  EXPECT_EQ(Serialize(loaded), Serialize(cascade));
  for (int i = 0; i < 1000; ++i) {
    const Window w = RandomWindow(rng, Uniform(rng, 0.02, 0.3));
    const CascadeResult a = cascade.Evaluate(w), b = loaded.Evaluate(w);
    ASSERT_EQ(a.accepted, b.accepted);
    ASSERT_EQ(a.stages_passed, b.stages_passed);
    ASSERT_EQ(a.score, b.score);  // bit for bit: doubles are written with 17 digits
  }
}

/// Parses `text` and returns the FormatError's line and message (line 0: no error).
std::pair<std::uint64_t, std::string> ParseError(const std::string& text) {
  std::istringstream in(text);
  try {
    ParseHaarCascade(in, "bad.cascade");
  } catch (const FormatError& e) {
    EXPECT_EQ(e.file(), "bad.cascade");
    EXPECT_EQ(std::string(e.what()).rfind("bad.cascade:" + std::to_string(e.line()) + ": ", 0), 0u) << e.what();
    return {e.line(), e.what()};
  }
  return {0, ""};
}

const char* kGood =
    "# comment\n"                                         // 1
    "rackdet-cascade 1\n"                                 // 2
    "rack rack-a\n"                                       // 3
    "window 25 21\n"                                      // 4
    "resolution 0.0528\n"                                 // 5
    "stages 2\n"                                          // 6
    "stage 0 2 -0.5\n"                                    // 7
    "weak edge_x 0 0 2 3 1 -0.75 0.5\n"                   // 8
    "\n"                                                  // 9
    "weak center_surround 3 3 2 2 4 -0.25 0.9\n"          // 10
    "stage 1 1 0.0\n"                                     // 11
    "weak checker 10 10 3 2 -1 -1 1\n"                    // 12
    "end\n";                                              // 13

std::string Replace(std::string text, const std::string& from, const std::string& to) {
  const auto pos = text.find(from);
  EXPECT_NE(pos, std::string::npos) << from;
  return text.replace(pos, from.size(), to);
}

TEST(CascadeIoTest, GoodFileParses) {
  std::istringstream in(kGood);
  const HaarCascade c = ParseHaarCascade(in, "good.cascade");
  ASSERT_EQ(c.stage_count(), 2);
  EXPECT_EQ(c.weak_count(), 3);
  EXPECT_EQ(c.stages()[0].stumps[1].feature.type, HaarType::kCenterSurround);
  EXPECT_EQ(c.stages()[0].threshold, -0.5);
  EXPECT_EQ(c.stages()[1].stumps[0].threshold, -1);
}

TEST(CascadeIoTest, CorruptedFilesNameTheLine) {
  struct Case {
    std::string text;
    std::uint64_t line;
    std::string needle;
  };
  const std::string good = kGood;
  const std::vector<Case> cases = {
      {"", 1, "unexpected end of file"},
      {"garbage\x01\x02 here\n", 1, "not a cascade file"},
      {Replace(good, "rackdet-cascade 1", "rackdet-cascade 2"), 2, "unsupported cascade format version"},
      {Replace(good, "window 25 21", "window 24 24"), 4, "is not supported"},
      {Replace(good, "resolution 0.0528", "resolution abc"), 5, "expected a finite number for resolution"},
      {Replace(good, "resolution 0.0528", "resolution -1"), 5, "resolution must be > 0"},
      {Replace(good, "stage 0 2 -0.5", "stage 0 2"), 7, "stage 0 <weak_count> <threshold>"},
      {Replace(good, "stage 1 1 0.0", "stage 2 1 0.0"), 11, "expected stage index 1"},
      {Replace(good, "weak edge_x", "weak edge_z"), 8, "unknown feature type 'edge_z'"},
      {Replace(good, "weak edge_x 0 0 2 3", "weak edge_x 20 0 3 3"), 8, "does not fit"},
      {Replace(good, "1 -0.75 0.5", "1 -0.75 nan"), 8, "expected a finite number for right value"},
      {Replace(good, "1 -0.75 0.5", "1.5 -0.75 0.5"), 8, "expected an integer for stump threshold"},
      {Replace(good, "weak checker 10 10 3 2 -1 -1 1", "stage 2 1 0"), 12, "expected 'weak"},
      {Replace(good, "end\n", "end\nweak\n"), 14, "unexpected content after 'end'"},
      {Replace(good, "end\n", ""), 13, "expected 'end'"},
      // Truncated in the middle of stage 0: names the missing weak classifiers.
      {good.substr(0, good.find("weak center_surround")), 10, "1 more weak classifiers of stage 0"},
  };
  for (const Case& c : cases) {
    const auto [line, what] = ParseError(c.text);
    EXPECT_EQ(line, c.line) << "error: " << what << "\n--- input ---\n" << c.text;
    EXPECT_NE(what.find(c.needle), std::string::npos) << "expected '" << c.needle << "' in: " << what;
  }
}

TEST(CascadeIoTest, MissingFileThrowsNamingIt) {
  try {
    LoadHaarCascade("/nonexistent/dir/x.cascade");
    FAIL() << "no exception";
  } catch (const FormatError&) {
    FAIL() << "a missing file is not a format error";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/nonexistent/dir/x.cascade"), std::string::npos) << e.what();
  }
}

// --- The shipped models ------------------------------------------------------------

/// Windows of the simulator's scans (tim571, default noise) of one scene, cut at a coarse
/// pose near T_sensor_obj; nullopt when `rack` is given and fewer than 3 of its legs are
/// seen (the 1st classifier would not propose it).
std::optional<Window> SimulatedWindow(const RaycastScene& scene, const Pose2& T_sensor_obj, std::mt19937_64& rng,
                                      bool need_rack_legs) {
  std::vector<int> beam_objects;
  const Scan scan = SimulateScan(*SensorPreset("tim571"), scene, Pose2(), NoiseModel{}, rng, 0.0, &beam_objects);
  if (need_rack_legs && CountVisibleLegs(beam_objects, 0, 2) < 3) return std::nullopt;
  return ExtractWindow(ScanToPoints(scan), testing::Quantize(rng, T_sensor_obj), testing::kRes);
}

struct ShippedCase {
  const char* rack;
  const char* other;
};

class ShippedCascadeTest : public ::testing::TestWithParam<ShippedCase> {};

TEST_P(ShippedCascadeTest, AcceptsRacksAndRejectsLookAlikes) {
  const std::string name = GetParam().rack;
  const std::string models = std::string(RACKDET_SOURCE_DIR) + "/models/";
  const std::string cascade_path = models + name + ".cascade";
  if (!std::ifstream(cascade_path)) GTEST_SKIP() << cascade_path << " not trained yet";
  const HaarCascade cascade = LoadHaarCascade(cascade_path);
  const RackModel rack = LoadRackModel(models + name + ".rack");
  const RackModel other = LoadRackModel(models + GetParam().other + ".rack");
  EXPECT_EQ(cascade.rack(), name);
  std::mt19937_64 rng(4242);

  // 50 seeded rack poses (0-3.5 m, any heading, the sensor sometimes under the rack).
  int accepted = 0, poses = 0;
  while (poses < 50) {
    const Pose2 T = testing::RandomRackPose(rng);
    RaycastScene scene;
    scene.AddRackParts(rack, T, 0);
    const auto w = SimulatedWindow(scene, T, rng, true);
    if (!w) continue;
    ++poses;
    accepted += cascade.Classify(*w);
  }
  std::printf("%s: rack windows accepted %d/%d (expected >= 95%%)\n", name.c_str(), accepted, poses);
  EXPECT_GE(accepted, 48) << "expected >= 95% of " << poses << " rack windows, got " << accepted;

  // Look-alikes at the same kind of poses: a 4-leg table of other spacing, the other rack
  // type, a wall (with a corner half the time), random clutter.
  int fp_table = 0, fp_other = 0, fp_wall = 0, fp_clutter = 0;
  const int n = 50;
  for (int i = 0; i < n; ++i) {
    const Pose2 T = testing::RandomRackPose(rng);
    RaycastScene table, other_rack, wall, clutter;
    for (int sx : {-1, 1}) {
      for (int sy : {-1, 1}) table.AddCircle(T * Point2(sx * 0.30, sy * 0.22), 0.02);
    }
    other_rack.AddRackParts(other, T, 0);
    const Point2 t(std::cos(T.yaw), std::sin(T.yaw)), nrm(-t.y(), t.x());
    const Point2 c = Point2(T.x, T.y) + nrm * testing::Uniform(rng, -0.3, 0.3);
    wall.AddSegment(c - 4.0 * t, c + 4.0 * t);
    if (i % 2) wall.AddSegment(c, c + 3.0 * nrm);
    for (int k = 0; k < 6; ++k) {
      const Point2 p = T * Point2(testing::Uniform(rng, -0.7, 0.7), testing::Uniform(rng, -0.6, 0.6));
      if (k % 2) {
        clutter.AddCircle(p, testing::Uniform(rng, 0.01, 0.08));
      } else {
        clutter.AddBox(Pose2(p.x(), p.y(), testing::Uniform(rng, -kPi, kPi)), testing::Uniform(rng, 0.05, 0.3), 0.05);
      }
    }
    fp_table += cascade.Classify(*SimulatedWindow(table, T, rng, false));
    fp_other += cascade.Classify(*SimulatedWindow(other_rack, T, rng, false));
    fp_wall += cascade.Classify(*SimulatedWindow(wall, T, rng, false));
    fp_clutter += cascade.Classify(*SimulatedWindow(clutter, T, rng, false));
  }
  std::printf("%s: look-alikes accepted (expected <= 2 of %d each): table %d, %s %d, wall %d, clutter %d\n",
              name.c_str(), n, fp_table, GetParam().other, fp_other, fp_wall, fp_clutter);
  EXPECT_LE(fp_table, 2);
  EXPECT_LE(fp_other, 2);
  EXPECT_LE(fp_wall, 2);
  EXPECT_LE(fp_clutter, 2);
}

INSTANTIATE_TEST_SUITE_P(Models, ShippedCascadeTest,
                         ::testing::Values(ShippedCase{"rack-a", "rack-b"}, ShippedCase{"rack-b", "rack-a"}),
                         [](const auto& info) { return std::string(info.param.rack) == "rack-a" ? "RackA" : "RackB"; });

}  // namespace
}  // namespace rackdet
