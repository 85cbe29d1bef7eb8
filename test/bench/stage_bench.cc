#include <benchmark/benchmark.h>
// ===== haar_cascade (owner: cascade) =====================================================
// The 2nd classifier's cost per window: cutting the window from the points, the integral
// image, and the shipped cascade on rack windows (every stage runs) and on clutter windows
// (most stop at the first stages).
#include <fstream>
#include <random>
#include <string>
#include <vector>

#include "rackdet/detect/haar_cascade.h"
#include "rackdet/formats/cascade_io.h"
#include "support/synthetic_windows.h"

namespace cascade_bench {

std::vector<rackdet::Window> RackWindows(int n) {
  std::mt19937_64 rng(11);
  std::vector<rackdet::Window> out;
  for (int i = 0; i < n; ++i) out.push_back(rackdet::testing::RackWindow(rng));
  return out;
}

std::vector<rackdet::Window> ClutterWindows(int n) {
  std::mt19937_64 rng(12);
  std::vector<rackdet::Window> out;
  for (int i = 0; i < n; ++i) out.push_back(rackdet::testing::NegativeWindow(rng, i));
  return out;
}

void BM_CascadeExtractWindow(benchmark::State& state) {
  std::mt19937_64 rng(13);
  rackdet::testing::MiniScene scene;
  scene.AddFourLegs(rackdet::Pose2(1.5, 0.3, 0.4), 0.55, 0.45, 0.025);
  scene.segments.push_back({rackdet::Point2(3, -5), rackdet::Point2(3, 5)});
  const rackdet::Points2 pts = rackdet::testing::CastMiniScan(scene, rng);
  for (auto _ : state) {
    benchmark::DoNotOptimize(rackdet::ExtractWindow(pts, rackdet::Pose2(1.5, 0.3, 0.4), 0.0528));
  }
  state.SetLabel(std::to_string(pts.size()) + " points");
}
BENCHMARK(BM_CascadeExtractWindow);

void BM_CascadeIntegralImage(benchmark::State& state) {
  const std::vector<rackdet::Window> w = RackWindows(64);
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(rackdet::ComputeIntegralImage(w[i++ % w.size()]));
}
BENCHMARK(BM_CascadeIntegralImage);

/// arg 0: rack-a, 1: rack-b; arg 2: 0 windows of rack-a's geometry (every stage runs for
/// rack-a; rack-b rejects them early), 1 clutter windows.
void BM_CascadeClassifyShipped(benchmark::State& state) {
  const std::string name = state.range(0) == 0 ? "rack-a" : "rack-b";
  const std::string path = std::string(RACKDET_SOURCE_DIR) + "/models/" + name + ".cascade";
  if (!std::ifstream(path)) {
    state.SkipWithError((path + " not trained yet").c_str());
    return;
  }
  const rackdet::HaarCascade cascade = rackdet::LoadHaarCascade(path);
  const std::vector<rackdet::Window> w = state.range(1) == 0 ? RackWindows(256) : ClutterWindows(256);
  std::size_t i = 0;
  int accepted = 0;
  for (auto _ : state) accepted += cascade.Classify(w[i++ % w.size()]);
  state.SetLabel(name + (state.range(1) == 0 ? " on rack-a-geometry windows" : " on clutter windows") + ", " +
                 std::to_string(cascade.stage_count()) + " stages, " + std::to_string(cascade.weak_count()) + " weak");
  benchmark::DoNotOptimize(accepted);
}
BENCHMARK(BM_CascadeClassifyShipped)->Args({0, 0})->Args({0, 1})->Args({1, 0})->Args({1, 1});

}  // namespace cascade_bench
// ===== end haar_cascade ==================================================================

// ===== raster, template_matcher, roi_merge (owner: match) =================================
// Stages 1-3 on a typical scan: a room with walls, boxes, posts and one rack of each type,
// ray cast with 811 or 1081 beams over 270 deg. "BothRacks" is what the detector runs per
// scan: the raster, the matchers of rack-a and rack-b (2 deg steps) and the ROI merge.
#include <cmath>

#include "rackdet/core/thread_pool.h"
#include "rackdet/detect/raster.h"
#include "rackdet/detect/roi_merge.h"
#include "rackdet/detect/template_matcher.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/sim/raycast.h"

namespace match_bench {

rackdet::RackModel Model(const std::string& name) {
  return rackdet::LoadRackModel(std::string(RACKDET_SOURCE_DIR) + "/models/" + name + ".rack");
}

rackdet::Points2 TypicalScan(int beams) {
  using rackdet::Point2;
  using rackdet::Pose2;
  rackdet::RaycastScene scene;
  scene.AddRack(Model("rack-a"), Pose2(1.8, 0.4, 0.3), 0);
  scene.AddRack(Model("rack-b"), Pose2(0.6, -2.0, -1.1), 1);
  scene.AddSegment(Point2(3.4, -3.0), Point2(3.4, 3.2));
  scene.AddSegment(Point2(-2.5, 3.2), Point2(3.4, 3.2));
  scene.AddSegment(Point2(-2.5, -3.0), Point2(3.4, -3.0));
  scene.AddBox(Pose2(-1.2, 1.8, 0.4), 0.4, 0.3);
  scene.AddBox(Pose2(2.6, -2.2, 0.0), 0.5, 0.5);
  scene.AddCircle(Point2(0.2, 1.2), 0.05);
  scene.AddCircle(Point2(0.4, 1.25), 0.05);
  std::vector<double> angles;
  for (int i = 0; i < beams; ++i) angles.push_back(rackdet::DegToRad(-135.0 + 270.0 * i / (beams - 1)));
  const std::vector<rackdet::RayHit> hits = rackdet::CastRays(scene, Point2::Zero(), angles);
  std::mt19937 rng(42);
  std::normal_distribution<double> noise(0.0, 0.01);
  rackdet::Points2 points;
  for (std::size_t i = 0; i < hits.size(); ++i) {
    if (!hits[i].hit()) continue;
    const double r = hits[i].range + noise(rng);
    points.emplace_back(r * std::cos(angles[i]), r * std::sin(angles[i]));
  }
  return points;
}

void BM_MatchRaster(benchmark::State& state) {
  const rackdet::Points2 points = TypicalScan(static_cast<int>(state.range(0)));
  for (auto _ : state) benchmark::DoNotOptimize(rackdet::Rasterize(points, rackdet::RasterConfig{}));
  state.SetLabel(std::to_string(points.size()) + " points");
}
BENCHMARK(BM_MatchRaster)->Arg(811)->Arg(1081);

/// args: rack (0 rack-a, 1 rack-b), threads.
void BM_MatchTemplate(benchmark::State& state) {
  const rackdet::BinaryImage image = rackdet::Rasterize(TypicalScan(1081), rackdet::RasterConfig{});
  const rackdet::TemplateMatcher m(Model(state.range(0) == 0 ? "rack-a" : "rack-b"), 0, rackdet::RasterConfig{},
                                   rackdet::TemplateMatcherConfig{});
  rackdet::ThreadPool pool(static_cast<int>(state.range(1)));
  std::size_t n = 0;
  for (auto _ : state) n = m.Match(image, pool).size();
  state.SetLabel(std::to_string(m.heading_count()) + " headings, " + std::to_string(n) + " candidates");
}
BENCHMARK(BM_MatchTemplate)->Args({0, 1})->Args({1, 1})->Args({0, 2})->Unit(benchmark::kMicrosecond);

/// The previous dense search (every origin of every heading), for comparison.
void BM_MatchTemplateDense(benchmark::State& state) {
  const rackdet::BinaryImage image = rackdet::Rasterize(TypicalScan(1081), rackdet::RasterConfig{});
  const rackdet::TemplateMatcher m(Model("rack-a"), 0, rackdet::RasterConfig{}, rackdet::TemplateMatcherConfig{});
  rackdet::ThreadPool pool(1);
  for (auto _ : state) benchmark::DoNotOptimize(m.MatchDense(image, pool));
}
BENCHMARK(BM_MatchTemplateDense)->Unit(benchmark::kMicrosecond);

/// The appending overload into a reused vector: what a scan costs without any allocation.
void BM_MatchTemplateAppend(benchmark::State& state) {
  const rackdet::BinaryImage image = rackdet::Rasterize(TypicalScan(1081), rackdet::RasterConfig{});
  const rackdet::TemplateMatcher m(Model("rack-a"), 0, rackdet::RasterConfig{}, rackdet::TemplateMatcherConfig{});
  rackdet::ThreadPool pool(1);
  rackdet::TemplateMatcher::Scratch scratch;
  std::vector<rackdet::Candidate> out;
  for (auto _ : state) {
    out.clear();
    m.Match(image, pool, nullptr, &out, &scratch);
    benchmark::DoNotOptimize(out.data());
  }
}
BENCHMARK(BM_MatchTemplateAppend)->Unit(benchmark::kMicrosecond);

void BM_MatchTemplateExhaustive(benchmark::State& state) {
  const rackdet::BinaryImage image = rackdet::Rasterize(TypicalScan(1081), rackdet::RasterConfig{});
  const rackdet::TemplateMatcher m(Model("rack-a"), 0, rackdet::RasterConfig{}, rackdet::TemplateMatcherConfig{});
  for (auto _ : state) benchmark::DoNotOptimize(m.MatchExhaustive(image));
}
BENCHMARK(BM_MatchTemplateExhaustive)->Unit(benchmark::kMillisecond)->Iterations(3);

/// With a prior: a 0.5 m, 0.35 rad window around rack-a.
void BM_MatchTemplateHint(benchmark::State& state) {
  const rackdet::BinaryImage image = rackdet::Rasterize(TypicalScan(1081), rackdet::RasterConfig{});
  const rackdet::TemplateMatcher m(Model("rack-a"), 0, rackdet::RasterConfig{}, rackdet::TemplateMatcherConfig{});
  rackdet::ThreadPool pool(1);
  rackdet::SearchHint hint;
  hint.T_sensor_rack = rackdet::Pose2(1.9, 0.3, 0.4);
  for (auto _ : state) benchmark::DoNotOptimize(m.Match(image, pool, &hint));
}
BENCHMARK(BM_MatchTemplateHint)->Unit(benchmark::kMicrosecond);

/// args: beams, threads. Raster + both matchers + ROI merge, per scan.
void BM_MatchBothRacks(benchmark::State& state) {
  const rackdet::Points2 points = TypicalScan(static_cast<int>(state.range(0)));
  const rackdet::RasterConfig raster;
  const rackdet::TemplateMatcher a(Model("rack-a"), 0, raster, rackdet::TemplateMatcherConfig{});
  const rackdet::TemplateMatcher b(Model("rack-b"), 1, raster, rackdet::TemplateMatcherConfig{});
  rackdet::ThreadPool pool(static_cast<int>(state.range(1)));
  const std::vector<double> periods{a.yaw_period(), b.yaw_period()};
  std::size_t candidates = 0, rois = 0;
  for (auto _ : state) {
    const rackdet::BinaryImage image = rackdet::Rasterize(points, raster);
    std::vector<rackdet::Candidate> c = a.Match(image, pool);
    const std::vector<rackdet::Candidate> cb = b.Match(image, pool);
    c.insert(c.end(), cb.begin(), cb.end());
    const std::vector<rackdet::Candidate> merged = rackdet::MergeCandidates(c, rackdet::RoiMergeConfig{}, periods);
    candidates = c.size();
    rois = merged.size();
  }
  state.SetLabel(std::to_string(points.size()) + " points, " + std::to_string(candidates) + " candidates, " +
                 std::to_string(rois) + " ROIs");
}
BENCHMARK(BM_MatchBothRacks)->Args({811, 1})->Args({1081, 1})->Args({1081, 2})->Unit(benchmark::kMicrosecond);

void BM_MatchRoiMerge(benchmark::State& state) {
  const rackdet::BinaryImage image = rackdet::Rasterize(TypicalScan(1081), rackdet::RasterConfig{});
  rackdet::TemplateMatcherConfig loose;
  loose.min_hit_fraction = 0.5;  // hundreds of candidates
  loose.max_candidates = 1000;
  const rackdet::TemplateMatcher m(Model("rack-a"), 0, rackdet::RasterConfig{}, loose);
  rackdet::ThreadPool pool(1);
  const std::vector<rackdet::Candidate> c = m.Match(image, pool);
  for (auto _ : state) benchmark::DoNotOptimize(rackdet::MergeCandidates(c, rackdet::RoiMergeConfig{}, rackdet::kPi));
  state.SetLabel(std::to_string(c.size()) + " candidates");
}
BENCHMARK(BM_MatchRoiMerge)->Unit(benchmark::kMicrosecond);

}  // namespace match_bench
// ===== end raster, template_matcher, roi_merge ============================================

// ===== kdtree, icp, reference_views (owner: icp) ===========================================
// Stage 5 cost: one candidate's multi-reference ICP (the candidate views of nine) and the
// single-outline baseline on a simulated rack-a scan (tim571, 10 mm noise) from a 5 cm /
// 5 deg error; a k-d tree query and a lookup-grid query; building the references at start-up.
#include "rackdet/core/kdtree.h"
#include "rackdet/core/nearest_grid.h"
#include "rackdet/detect/icp.h"
#include "rackdet/sim/simulator.h"
#include "rackdet/train/reference_views.h"

namespace icp_bench {

rackdet::RackModel RackA() {
  rackdet::RackModel m;
  m.name = "rack-a";
  m.symmetry = 2;
  for (const double x : {0.55, -0.55}) {
    for (const double y : {0.45, -0.45}) {
      m.legs.push_back({rackdet::RackLeg::Shape::kSquare, {x, y}, 0.05});
    }
  }
  return m;
}

struct Case {
  rackdet::Points2 points;
  rackdet::Pose2 init;
};

// Eight scans: the rack 1.5-2.5 m ahead or the robot under it, each with its coarse pose.
std::vector<Case> Cases(const rackdet::RackModel& rack) {
  std::mt19937_64 rng(42);
  rackdet::NoiseModel noise = rackdet::NoiseModel::None();
  noise.range_sigma = 0.01;
  std::vector<Case> out;
  for (int k = 0; k < 8; ++k) {
    const rackdet::Pose2 truth = k % 4 == 3 ? rackdet::Pose2(0.05, -0.03, 0.1)
                                            : rackdet::Pose2(1.5 + 0.3 * k, 0.1 * (k % 3) - 0.1, 0.05 * k - 0.2);
    rackdet::RaycastScene scene;
    scene.AddRack(rack, truth, 0);
    scene.AddSegment(truth * rackdet::Point2(1.5, -3.0), truth * rackdet::Point2(1.5, 3.0), -1);
    const rackdet::Scan scan = rackdet::SimulateScan(*rackdet::SensorPreset("tim571"), scene,
                                                     rackdet::Pose2(), noise, rng, 0.0);
    const double turn = k % 2 ? 0.087 : -0.087;
    out.push_back({rackdet::ScanToPoints(scan),
                   rackdet::Pose2(truth.x + 0.035, truth.y - 0.035, truth.yaw + turn)});
  }
  return out;
}

void RunIcp(benchmark::State& state, const rackdet::MultiReferenceIcp& icp) {
  const std::vector<Case> cases = Cases(RackA());
  std::size_t i = 0;
  double iterations = 0.0, runs = 0.0;
  for (auto _ : state) {
    const Case& c = cases[i++ % cases.size()];
    const rackdet::IcpResult r = icp.Refine(c.points, c.init);
    benchmark::DoNotOptimize(r);
    iterations += r.iterations;
    runs += 1.0;
  }
  state.counters["winner_iterations"] = iterations / runs;
  state.counters["references"] = icp.size();
}

void BM_IcpMultiReferencePerCandidate(benchmark::State& state) {
  const rackdet::MultiReferenceIcp icp(rackdet::BuildReferenceViews(RackA(), {}), {});
  RunIcp(state, icp);
}
BENCHMARK(BM_IcpMultiReferencePerCandidate)->Unit(benchmark::kMicrosecond);

void BM_IcpSingleOutlinePerCandidate(benchmark::State& state) {
  rackdet::IcpConfig plain;
  plain.reject_back_facing = false;
  const rackdet::MultiReferenceIcp icp({rackdet::BuildOutlineReference(RackA())}, plain);
  RunIcp(state, icp);
}
BENCHMARK(BM_IcpSingleOutlinePerCandidate)->Unit(benchmark::kMicrosecond);

void BM_KdTreeNearest(benchmark::State& state) {
  const rackdet::KdTree2 tree(rackdet::BuildReferenceViews(RackA(), {}).front().points_rack);
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-0.8, 0.8);
  rackdet::Points2 queries;
  for (int i = 0; i < 1024; ++i) queries.emplace_back(u(rng), u(rng));
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(tree.Nearest(queries[i++ % queries.size()]));
  state.SetLabel(std::to_string(tree.size()) + " reference points");
}
BENCHMARK(BM_KdTreeNearest);

// The ICP's correspondence search: the same view and queries, within its 15 cm bound.
void BM_NearestGridNearest(benchmark::State& state) {
  const rackdet::NearestGrid2 grid(rackdet::BuildReferenceViews(RackA(), {}).front().points_rack,
                                   0.15);
  std::mt19937 rng(42);
  std::uniform_real_distribution<double> u(-0.8, 0.8);
  rackdet::Points2 queries;
  for (int i = 0; i < 1024; ++i) queries.emplace_back(u(rng), u(rng));
  std::size_t i = 0;
  for (auto _ : state) benchmark::DoNotOptimize(grid.Nearest(queries[i++ % queries.size()]));
  state.SetLabel(std::to_string(grid.line_runs()) + " line runs");
}
BENCHMARK(BM_NearestGridNearest);

void BM_BuildReferenceViews(benchmark::State& state) {
  const rackdet::RackModel rack = RackA();
  for (auto _ : state) benchmark::DoNotOptimize(rackdet::BuildReferenceViews(rack, {}));
}
BENCHMARK(BM_BuildReferenceViews)->Unit(benchmark::kMillisecond);

}  // namespace icp_bench
// ===== end kdtree, icp, reference_views =====================================================

BENCHMARK_MAIN();
