// The matcher's branch and bound (Match) against the previous dense search (MatchDense) and
// the obvious pose-by-pose one (MatchExhaustive): the same candidates, bit for bit, on
// fixed seeds, with and without a search window, with 1 and 4 threads, and on every
// recorded scan of data/scans.
#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <memory>
#include <new>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "detect/template_matcher_testing.h"
#include "rackdet/core/thread_pool.h"
#include "rackdet/detect/detector.h"
#include "rackdet/detect/raster.h"
#include "rackdet/detect/template_matcher.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/sim/raycast.h"

// Counts this binary's heap allocations, for NoAllocationOnceWarm.
namespace {
std::atomic<std::int64_t> g_allocations{0};
}  // namespace

// The replacements pair malloc with free; GCC cannot see that they are a pair.
#if defined(__GNUC__) && !defined(__clang__)
#pragma GCC diagnostic ignored "-Wmismatched-new-delete"
#endif
void* operator new(std::size_t size) {
  g_allocations.fetch_add(1, std::memory_order_relaxed);
  if (void* p = std::malloc(size == 0 ? 1 : size)) return p;
  throw std::bad_alloc();
}
void operator delete(void* p) noexcept { std::free(p); }
void operator delete(void* p, std::size_t) noexcept { std::free(p); }

namespace rackdet {
namespace {

using testing_matcher::ClutterScene;
using testing_matcher::Describe;
using testing_matcher::LoadModel;
using testing_matcher::MakeClutterScene;
using testing_matcher::RandomImage;
using testing_matcher::RandomRackPose;
using testing_matcher::SameCandidates;
using testing_matcher::ScanScene;

/// Match with 1 and 4 threads (a fresh and a reused scratch) equals MatchDense, and, when
/// `exhaustive`, MatchExhaustive.
void ExpectSameAsSlow(const TemplateMatcher& m, const BinaryImage& image, const SearchHint* hint,
                      bool exhaustive, const std::string& what) {
  ThreadPool one(1), four(4);
  const std::vector<Candidate> dense = m.MatchDense(image, one, hint);
  std::string why;
  EXPECT_TRUE(SameCandidates(m.Match(image, one, hint), dense, &why))
      << what << ", 1 thread: " << why;
  EXPECT_TRUE(SameCandidates(m.Match(image, four, hint), dense, &why))
      << what << ", 4 threads: " << why;
  TemplateMatcher::Scratch fresh;
  std::vector<Candidate> appended(1);  // what *out held is kept in front
  m.Match(image, four, hint, &appended, &fresh);
  ASSERT_FALSE(appended.empty());
  appended.erase(appended.begin());
  EXPECT_TRUE(SameCandidates(appended, dense, &why)) << what << ", own scratch: " << why;
  if (exhaustive) {
    EXPECT_TRUE(SameCandidates(dense, m.MatchExhaustive(image, hint), &why))
        << what << ", exhaustive: " << why;
  }
}

TEST(TemplateMatcherSearch, EqualsDenseAndExhaustiveOnRandomImages) {
  const RackModel rack = LoadModel("rack-b");
  std::mt19937 rng(42);
  std::vector<TemplateMatcherConfig> configs(6);
  configs[1] = TemplateMatcherConfig::Eq5Only();
  configs[2].nms_radius_cells = 0;
  configs[2].hit_tolerance_cells = 2;
  configs[3].heading_step = DegToRad(7.0);
  configs[3].min_hit_fraction = 0.5;
  configs[3].max_candidates = 100000;
  configs[4].hit_tolerance_cells = 3;  // alignment windows of 9 cells: more than a word
  configs[4].nms_radius_cells = 2;
  configs[5].min_hit_fraction = 0.5;  // many candidates, few kept: the cap prunes
  configs[5].max_candidates = 7;
  for (std::size_t ci = 0; ci < configs.size(); ++ci) {
    configs[ci].heading_step =
        std::max(configs[ci].heading_step, DegToRad(6.0));  // keeps the slow path short
    RasterConfig raster;  // a smaller image keeps the slow path short
    raster.half_extent = 2.5;
    const TemplateMatcher m(rack, 1, raster, configs[ci]);
    for (double density : {0.002, 0.02, 0.08}) {
      const BinaryImage image = RandomImage(rng, density, raster);
      const std::string what =
          "config " + std::to_string(ci) + " density " + std::to_string(density);
      ExpectSameAsSlow(m, image, nullptr, true, what);
      if (density > 0.01) {
        ThreadPool pool(1);
        EXPECT_FALSE(m.Match(image, pool).empty()) << what;
      }
      SearchHint hint;
      hint.T_sensor_rack = Pose2(-2.3, 1.0, 3.0);  // near the border, yaw near the period's end
      ExpectSameAsSlow(m, image, &hint, true, "hint, " + what);
    }
  }
}

// Ray-cast scenes: a rack among walls, boxes and posts, both rack types' matchers, with
// no window, a window around the rack, and one around a random pose.
TEST(TemplateMatcherSearch, EqualsDenseOnSimulatedScans) {
  const RackModel rack_a = LoadModel("rack-a"), rack_b = LoadModel("rack-b");
  const TemplateMatcher a(rack_a, 0, RasterConfig{}, TemplateMatcherConfig{});
  const TemplateMatcher b(rack_b, 1, RasterConfig{}, TemplateMatcherConfig{});
  TemplateMatcherConfig loose;  // hundreds of candidates: the cap of 100 prunes
  loose.min_hit_fraction = 0.5;
  loose.free_penalty = 0.0;
  const TemplateMatcher c(rack_a, 0, RasterConfig{}, loose);
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  for (int trial = 0; trial < 12; ++trial) {
    const RackModel& rack = trial % 2 == 0 ? rack_a : rack_b;
    const Pose2 truth = RandomRackPose(rack, rng);
    RaycastScene scene;
    scene.AddRack(rack, truth, 0);
    scene.AddSegment(Point2(3.5, -3.5), Point2(3.5, 3.5));
    scene.AddSegment(Point2(-3.0, 3.2), Point2(3.5, 3.2));
    scene.AddBox(Pose2(u(rng), u(rng), u(rng)), 0.4, 0.3);
    for (int post = 0; post < 6; ++post) scene.AddCircle(Point2(u(rng), u(rng)), 0.03);
    const BinaryImage image = Rasterize(ScanScene(scene, rng), RasterConfig{});
    const std::string what = "trial " + std::to_string(trial) + " truth " + Describe(truth);
    SearchHint near;
    near.T_sensor_rack = Pose2(truth.x + 0.1, truth.y - 0.15, truth.yaw + 0.1);
    SearchHint elsewhere;
    elsewhere.T_sensor_rack = Pose2(u(rng), u(rng), u(rng));
    elsewhere.radius = 1.0;
    for (const TemplateMatcher* m : {&a, &b, &c}) {
      ExpectSameAsSlow(*m, image, nullptr, trial < 2, what);
      ExpectSameAsSlow(*m, image, &near, true, "near, " + what);
      ExpectSameAsSlow(*m, image, &elsewhere, trial < 4, "elsewhere, " + what);
    }
  }
}

// Many candidates, so that ordering matters.
TEST(TemplateMatcherSearch, ThreadedEqualsOneThread) {
  const RackModel rack = LoadModel("rack-a");
  std::mt19937 rng(42);
  const ClutterScene s = MakeClutterScene(rack, rng);
  TemplateMatcherConfig config;
  config.min_hit_fraction = 0.5;  // many candidates, so that ordering matters
  const TemplateMatcher m(rack, 0, RasterConfig{}, config);
  ThreadPool one(1), four(4);
  const auto a = m.Match(s.image, one);
  ASSERT_GT(a.size(), 20u);
  for (int repeat = 0; repeat < 5; ++repeat) {
    std::string why;
    EXPECT_TRUE(SameCandidates(a, m.Match(s.image, four), &why)) << why;
  }
  const auto slow = m.MatchExhaustive(s.image);
  std::string why;
  EXPECT_TRUE(SameCandidates(a, slow, &why)) << why;
}

// A cap small enough to bite everywhere: the threshold it sets prunes blocks and origins,
// and ties at the threshold are still ordered by Candidate::operator<.
TEST(TemplateMatcherSearch, CandidateCapPrunesExactly) {
  const RackModel rack = LoadModel("rack-a");
  std::mt19937 rng(42);
  const ClutterScene s = MakeClutterScene(rack, rng);
  for (int cap : {1, 2, 5, 17, 60}) {
    for (double fraction : {0.5, 0.75}) {
      TemplateMatcherConfig config;
      config.max_candidates = cap;
      config.min_hit_fraction = fraction;
      const TemplateMatcher m(rack, 0, RasterConfig{}, config);
      ExpectSameAsSlow(m, s.image, nullptr, cap == 5,
                       "cap " + std::to_string(cap) + " fraction " + std::to_string(fraction));
    }
  }
  TemplateMatcherConfig none;
  none.max_candidates = 0;
  ThreadPool pool(1);
  EXPECT_TRUE(TemplateMatcher(rack, 0, RasterConfig{}, none).Match(s.image, pool).empty());
}

// Windows of every size and yaw, at the heading steps' edges too: Match tests only the
// headings near the prior's; they must be exactly those the dense search keeps.
TEST(TemplateMatcherSearch, WindowsKeepTheSameHeadings) {
  const RackModel rack = LoadModel("rack-a");
  std::mt19937 rng(42);
  const ClutterScene s = MakeClutterScene(rack, rng);
  TemplateMatcherConfig config;
  config.min_hit_fraction = 0.5;  // candidates at most headings
  config.max_candidates = 100000;
  const TemplateMatcher m(rack, 0, RasterConfig{}, config);
  ThreadPool pool(1);
  std::uniform_real_distribution<double> yaw(-7.0, 7.0), pos(-1.0, 1.0);
  const double step = m.heading_step();
  for (int trial = 0; trial < 40; ++trial) {
    SearchHint hint;
    const double windows[] = {0.0, 0.01, step, 3.0 * step, 0.35, 1.0, 1.6, 3.2};
    hint.yaw_window = windows[trial % 8];
    hint.radius = 1.5;
    const double y = trial < 8 ? step * (trial + 0.5) : yaw(rng);  // between two headings
    hint.T_sensor_rack = Pose2(s.rack_pose_a.x + pos(rng), s.rack_pose_a.y + pos(rng), y);
    std::string why;
    EXPECT_TRUE(
        SameCandidates(m.Match(s.image, pool, &hint), m.MatchDense(s.image, pool, &hint), &why))
        << "yaw " << y << " window " << hint.yaw_window << ": " << why;
  }
}

// One scratch for every matcher and image: its grids are reused only for the same image
// content and tolerance, and for a window they cover.
TEST(TemplateMatcherSearch, ScratchIsSharedSafely) {
  const RackModel rack_a = LoadModel("rack-a"), rack_b = LoadModel("rack-b");
  TemplateMatcherConfig tol2;
  tol2.hit_tolerance_cells = 2;
  const TemplateMatcher matchers[] = {
      TemplateMatcher(rack_a, 0, RasterConfig{}, TemplateMatcherConfig{}),
      TemplateMatcher(rack_b, 1, RasterConfig{}, TemplateMatcherConfig{}),
      TemplateMatcher(rack_a, 0, RasterConfig{}, tol2)};
  std::mt19937 rng(42);
  ClutterScene s = MakeClutterScene(rack_a, rng);
  SearchHint hint;
  hint.T_sensor_rack = s.rack_pose_a;
  ThreadPool pool(2);
  TemplateMatcher::Scratch scratch;
  for (int round = 0; round < 3; ++round) {
    for (const TemplateMatcher& m : matchers) {
      for (const SearchHint* h :
           {static_cast<const SearchHint*>(nullptr), static_cast<const SearchHint*>(&hint)}) {
        std::vector<Candidate> got;
        m.Match(s.image, pool, h, &got, &scratch);
        std::string why;
        EXPECT_TRUE(SameCandidates(got, m.MatchDense(s.image, pool, h), &why))
            << "round " << round << ": " << why;
      }
    }
    // The same image object with other content, as a caller reusing its buffer does.
    for (int i = 0; i < 40; ++i)
      s.image.data[static_cast<std::size_t>(rng() % s.image.data.size())] ^= 1;
  }
}

TEST(TemplateMatcherSearch, NoAllocationOnceWarm) {
  const RackModel rack_a = LoadModel("rack-a"), rack_b = LoadModel("rack-b");
  const TemplateMatcher a(rack_a, 0, RasterConfig{}, TemplateMatcherConfig{});
  const TemplateMatcher b(rack_b, 1, RasterConfig{}, TemplateMatcherConfig{});
  std::mt19937 rng(42);
  const ClutterScene s = MakeClutterScene(rack_a, rng);
  SearchHint hint;
  hint.T_sensor_rack = s.rack_pose_a;
  for (int threads : {1, 4}) {
    ThreadPool pool(threads);
    std::vector<Candidate> out;
    out.reserve(1000);
    auto run = [&] {
      out.clear();
      a.Match(s.image, pool, nullptr, &out);
      b.Match(s.image, pool, nullptr, &out);
      a.Match(s.image, pool, &hint, &out);
    };
    run();
    run();
    const std::int64_t before = g_allocations.load();
    for (int i = 0; i < 5; ++i) run();
    EXPECT_EQ(g_allocations.load() - before, 0) << threads << " threads";
    EXPECT_FALSE(out.empty());
  }
}

// Every scan of data/scans (its docking runs and the worst-case forests too) rasterised as
// the detector does, both rack types, without and with a window around the logged truth: the
// same candidates as the dense search, and, on every 100th scan (every 10th of a forest,
// where the bounds prune least), as the exhaustive one.
TEST(TemplateMatcherSearch, EqualsDenseOnEveryRecordedScan) {
  namespace fs = std::filesystem;
  const fs::path dir = fs::path(RACKDET_SOURCE_DIR) / "data" / "scans";
  std::vector<fs::path> logs;
  if (fs::is_directory(dir)) {
    for (const fs::directory_entry& e : fs::recursive_directory_iterator(dir)) {
      if (e.path().string().size() > 7 &&
          e.path().string().substr(e.path().string().size() - 7) == ".log.gz") {
        logs.push_back(e.path());
      }
    }
  }
  if (logs.empty()) GTEST_SKIP() << "no scan logs in " << dir << ": nothing to compare";
  std::sort(logs.begin(), logs.end());
  const DetectorConfig config;
  std::vector<TemplateMatcher> matchers;
  matchers.emplace_back(LoadModel("rack-a"), 0, config.raster, config.matcher);
  matchers.emplace_back(LoadModel("rack-b"), 1, config.raster, config.matcher);
  ThreadPool pool(1);
  // The sanitizer presets set RACKDET_TEST_SCAN_STRIDE (every 25th scan): instrumented, the
  // dense search over all 3500 scans takes longer than ctest's timeout. The release and
  // armhf suites compare every scan.
  int stride = 1;
  if (const char* env = std::getenv("RACKDET_TEST_SCAN_STRIDE")) stride = std::max(1, std::atoi(env));
  std::int64_t scans = 0, candidates = 0, windowed = 0, exhaustive = 0;
  for (const fs::path& log : logs) {
    const int exhaustive_every = log.parent_path().filename() == "worst" ? 10 : 100;
    std::unique_ptr<ScanSource> source = OpenScanLog(log.string());
    int index = 0;
    while (std::optional<LogRecord> record = source->Next()) {
      if (index % stride != 0) {
        ++index;
        continue;
      }
      const BinaryImage image = Rasterize(ScanToPoints(record->scan), config.raster);
      const std::string what =
          fs::relative(log, dir).string() + " scan " + std::to_string(index);
      for (const TemplateMatcher& m : matchers) {
        const std::vector<Candidate> fast = m.Match(image, pool);
        const std::vector<Candidate> dense = m.MatchDense(image, pool);
        std::string why;
        ASSERT_TRUE(SameCandidates(fast, dense, &why))
            << what << " rack " << m.rack_index() << ": " << why;
        candidates += static_cast<std::int64_t>(fast.size());
        if (index % (exhaustive_every * stride) == 0) {
          ASSERT_TRUE(SameCandidates(dense, m.MatchExhaustive(image), &why))
              << what << ", exhaustive: " << why;
          ++exhaustive;
        }
        for (const TruthRack& truth : record->truth) {
          SearchHint hint;
          hint.rack = truth.rack;
          hint.T_sensor_rack = Pose2(truth.T_sensor_rack.x + 0.08, truth.T_sensor_rack.y - 0.05,
                                     truth.T_sensor_rack.yaw + 0.05);
          ASSERT_TRUE(
              SameCandidates(m.Match(image, pool, &hint), m.MatchDense(image, pool, &hint), &why))
              << what << ", window at the truth: " << why;
          ++windowed;
        }
      }
      ++scans;
      ++index;
    }
  }
  std::cout << scans << " scans (every " << stride << ") of " << logs.size() << " logs, " << candidates << " candidates, "
            << windowed << " windowed searches, " << exhaustive << " exhaustive: identical\n";
  EXPECT_GT(scans, 0);
}

}  // namespace
}  // namespace rackdet
