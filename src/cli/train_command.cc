// rackdet train: trains one rack type's Haar cascade (the 2nd classifier) on simulated
// scans and writes it as a cascade file.
//
// Data (all simulated, every draw derived from --seed; seeds 1..999 are refused, they are
// kept for evaluation and regression data):
//  - positives: windows at the rack's true pose in random scenes (the rack at 0.3-3.5 m or
//    with the sensor under it, any heading, with walls, other racks, tables, pallets,
//    posts, people and boxes around it, so partial occlusion happens naturally; a random
//    sensor preset and noise level per scene), cut at poses perturbed as the 1st
//    classifier quantizes them (+-half a raster cell in x and y, +-half a heading step),
//    plus a window at the matcher's own best candidate near the truth (the exact run-time
//    input). Only racks with >= 3 legs seen (>= 2 returns each) give positives, as the
//    matcher needs 3 of 4. A half-turn-symmetric rack gives each window in both
//    orientations (RotateHalfTurn), since the matcher reports the heading modulo pi.
//    A quarter of the scenes are dock-approach / under-rack scenario frames instead.
//  - negatives (bootstrapped by the trainer): every candidate the 1st classifier proposes
//    on scenes without the rack (tables of other spacings, pallets, posts, people, boxes,
//    walls, the other rack types; a quarter are clutter-negative scenario frames), random
//    windows around scan points, and, on scenes with the rack, windows well off its true
//    pose (3-10 cells away, or 15-90 degrees off) and matcher candidates that far off.
//    Nearer than that is left out: a good-but-coarse candidate must stay accepted.
//  - held out: the same generators from another seed stream, never seen in training.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <deque>
#include <filesystem>
#include <iomanip>
#include <map>
#include <memory>
#include <ostream>
#include <random>
#include <sstream>

#include "cli/commands.h"
#include "cli/options.h"
#include "rackdet/core/thread_pool.h"
#include "rackdet/detect/detector.h"
#include "rackdet/detect/haar_cascade.h"
#include "rackdet/detect/raster.h"
#include "rackdet/detect/template_matcher.h"
#include "rackdet/formats/cascade_io.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/sim/raycast.h"
#include "rackdet/sim/simulator.h"
#include "rackdet/train/cascade_trainer.h"

namespace rackdet::cli {
namespace {

double Uniform01(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0); }
double Uniform(std::mt19937_64& rng, double lo, double hi) { return lo + (hi - lo) * Uniform01(rng); }
bool Chance(std::mt19937_64& rng, double p) { return Uniform01(rng) < p; }
int UniformInt(std::mt19937_64& rng, int lo, int hi) {  // [lo, hi]
  return lo + static_cast<int>(rng() % static_cast<std::uint64_t>(hi - lo + 1));
}

std::uint64_t DeriveSeed(std::uint64_t seed, std::uint64_t stream) {
  std::uint64_t z = seed + 0x9E3779B97F4A7C15ull * (stream + 1);
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

/// Half extents of a rack's leg layout and its footprint radius.
struct Footprint {
  double hx = 0.0, hy = 0.0, radius = 0.0;
};
Footprint FootprintOf(const RackModel& m) {
  Footprint f;
  for (const RackLeg& l : m.legs) {
    f.hx = std::max(f.hx, std::abs(l.center.x()) + l.size / 2);
    f.hy = std::max(f.hy, std::abs(l.center.y()) + l.size / 2);
  }
  f.radius = std::hypot(f.hx, f.hy);
  return f;
}

/// One simulated scan with where the trained rack type truly is in it.
struct Scene {
  Points2 points;
  BinaryImage image;
  std::vector<Pose2> targets;   ///< every rack of the trained type (sensor frame)
  std::vector<int> legs_seen;   ///< per target
};

/// Builds random scenes and runs the 1st classifier on them. Deterministic for its seed.
class SceneMaker {
 public:
  SceneMaker(const RackModel& target, std::vector<RackModel> others, std::vector<std::string> sensors,
             std::uint64_t seed, ThreadPool& pool)
      : target_(target), others_(std::move(others)), sensors_(std::move(sensors)), rng_(seed), seed_(seed),
        matcher_(target, 0, DetectorConfig{}.raster, DetectorConfig{}.matcher), pool_(pool),
        foot_(FootprintOf(target)) {}

  const TemplateMatcher& matcher() const { return matcher_; }

  /// A random scene, with the trained rack (has_target) or without it.
  Scene Random(bool has_target) {
    RaycastScene scene;
    std::vector<std::pair<Point2, double>> taken;  // keep-out discs: centre, radius
    Scene out;
    if (has_target) {
      const double d = Chance(rng_, 0.1) ? Uniform(rng_, 0.0, 0.3) : Uniform(rng_, 0.3, 3.5);
      const double bearing = Uniform(rng_, -DegToRad(125.0), DegToRad(125.0));
      const Pose2 T(d * std::cos(bearing), d * std::sin(bearing), Uniform(rng_, -kPi, kPi));
      scene.AddRackParts(target_, T, 0);
      out.targets.push_back(T);
      taken.push_back({Point2(T.x, T.y), foot_.radius + 0.1});
    }
    AddClutter(&scene, &taken, has_target ? 0.6 : 1.0);
    const SensorSpec sensor = *SensorPreset(sensors_[static_cast<std::size_t>(UniformInt(rng_, 0, static_cast<int>(sensors_.size()) - 1))]);
    NoiseModel noise;
    noise.range_sigma *= Uniform(rng_, 0.5, 2.0);
    std::vector<int> beam_objects;
    const Scan scan = SimulateScan(sensor, scene, Pose2(), noise, rng_, 0.0, &beam_objects);
    if (has_target) out.legs_seen.push_back(CountVisibleLegs(beam_objects, 0, 2));
    out.points = ScanToPoints(scan);
    return Finish(std::move(out));
  }

  /// A frame of a simulator scenario ("dock-approach", "under-rack", "clutter-negative").
  Scene Scenario(const std::string& name) {
    std::deque<SimFrame>& frames = frames_[name];
    if (frames.empty()) {
      ScenarioConfig c;
      c.scenario = name;
      c.sensor = *SensorPreset(sensors_[static_cast<std::size_t>(UniformInt(rng_, 0, static_cast<int>(sensors_.size()) - 1))]);
      c.racks = others_;
      c.racks.insert(c.racks.begin(), target_);
      c.target_rack = target_.name;
      c.seed = DeriveSeed(seed_, 1000 + scenario_runs_++);
      c.scans = 120;
      const std::vector<SimFrame> all = SimulateScenario(c);
      for (std::size_t i = 0; i < all.size(); i += 6) frames.push_back(all[i]);  // decorrelate
    }
    const SimFrame f = frames.front();
    frames.pop_front();
    Scene out;
    for (std::size_t i = 0; i < f.truth.size(); ++i) {
      if (f.truth[i].rack != target_.name) continue;
      out.targets.push_back(f.truth[i].T_sensor_rack);
      out.legs_seen.push_back(f.legs_visible[i]);
    }
    out.points = ScanToPoints(f.scan);
    return Finish(std::move(out));
  }

  std::vector<Candidate> Candidates(const Scene& s) const { return matcher_.Match(s.image, pool_); }

  /// True if `T` is a good-but-coarse pose of one of the scene's targets (within 0.3 m and
  /// 15 degrees modulo the symmetry): never a negative.
  bool NearTarget(const Scene& s, const Pose2& T) const {
    for (const Pose2& t : s.targets) {
      if (std::hypot(T.x - t.x, T.y - t.y) < 0.3 &&
          std::abs(AngleDiff(T.yaw, t.yaw, target_.YawPeriod())) < DegToRad(15.0)) {
        return true;
      }
    }
    return false;
  }

  std::mt19937_64& rng() { return rng_; }

 private:
  Scene Finish(Scene s) {
    s.image = Rasterize(s.points, DetectorConfig{}.raster);
    return s;
  }

  bool Free(const std::vector<std::pair<Point2, double>>& taken, const Point2& c, double r) const {
    if (c.norm() < r + 0.35) return false;  // leave the robot room
    for (const auto& [p, pr] : taken) {
      if ((p - c).norm() < pr + r) return false;
    }
    return true;
  }

  /// A random free spot within 0.4-5 m; false if none found.
  bool Place(std::vector<std::pair<Point2, double>>* taken, double r, Point2* c) {
    for (int attempt = 0; attempt < 20; ++attempt) {
      const double d = Uniform(rng_, 0.4, 5.0), a = Uniform(rng_, -kPi, kPi);
      const Point2 p(d * std::cos(a), d * std::sin(a));
      if (Free(*taken, p, r)) {
        taken->push_back({p, r + 0.05});
        *c = p;
        return true;
      }
    }
    return false;
  }

  /// Walls, other racks, tables, pallets, posts, people and boxes; `amount` scales counts.
  void AddClutter(RaycastScene* scene, std::vector<std::pair<Point2, double>>* taken, double amount) {
    Point2 c;
    // Walls: segments at 1.2-5 m that keep clear of everything placed so far.
    const int walls = Chance(rng_, 0.8) ? UniformInt(rng_, 1, 3) : 0;
    for (int i = 0; i < walls; ++i) {
      const double a = Uniform(rng_, -kPi, kPi), d = Uniform(rng_, 1.2, 5.0);
      const Point2 n(std::cos(a), std::sin(a)), t(-n.y(), n.x());
      const Point2 p = d * n;
      const double len = Uniform(rng_, 2.0, 8.0);
      const Point2 a0 = p - t * len / 2, a1 = p + t * len / 2;
      bool clear = true;
      for (const auto& [q, r] : *taken) {
        const double u = std::clamp((q - a0).dot(t) / len, 0.0, 1.0);
        if ((a0 + u * len * t - q).norm() < r + 0.05) clear = false;
      }
      if (clear) scene->AddSegment(a0, a1);
    }
    // The other rack types (their own part ids, never the target's index 0).
    for (std::size_t k = 0; k < others_.size(); ++k) {
      if (!Chance(rng_, 0.5 * amount + 0.2)) continue;
      const Footprint f = FootprintOf(others_[k]);
      if (Place(taken, f.radius + 0.1, &c)) scene->AddRackParts(others_[k], Pose2(c.x(), c.y(), Uniform(rng_, -kPi, kPi)), static_cast<int>(k) + 1);
    }
    // Tables: four legs whose spacing differs from the target's by > 10 cm on some axis.
    const int tables = UniformInt(rng_, 0, amount >= 1.0 ? 3 : 1);
    for (int i = 0; i < tables; ++i) {
      double hx = Uniform(rng_, 0.15, 0.9), hy = Uniform(rng_, 0.15, 0.7);
      const double fx = foot_.hx, fy = foot_.hy;
      auto close = [&](double x, double y) { return std::abs(x - fx) < 0.1 && std::abs(y - fy) < 0.1; };
      if (close(hx, hy) || close(hy, hx)) continue;
      if (!Place(taken, std::hypot(hx, hy) + 0.05, &c)) continue;
      const Pose2 T(c.x(), c.y(), Uniform(rng_, -kPi, kPi));
      const bool square = Chance(rng_, 0.5);
      const double size = Uniform(rng_, 0.02, 0.07);
      for (int sx : {-1, 1}) {
        for (int sy : {-1, 1}) {
          const Point2 leg = T * Point2(sx * hx, sy * hy);
          if (square) {
            scene->AddBox(Pose2(leg.x(), leg.y(), T.yaw), size / 2, size / 2);
          } else {
            scene->AddCircle(leg, size / 2);
          }
        }
      }
    }
    // Pallets and boxes.
    const int boxes = UniformInt(rng_, 0, amount >= 1.0 ? 4 : 2);
    for (int i = 0; i < boxes; ++i) {
      const bool pallet = Chance(rng_, 0.4);
      const double hx = pallet ? 0.6 : Uniform(rng_, 0.1, 0.5), hy = pallet ? (Chance(rng_, 0.5) ? 0.4 : 0.5) : Uniform(rng_, 0.1, 0.4);
      if (Place(taken, std::hypot(hx, hy), &c)) scene->AddBox(Pose2(c.x(), c.y(), Uniform(rng_, -kPi, kPi)), hx, hy);
    }
    // Posts and people's legs.
    const int posts = UniformInt(rng_, 0, 4);
    for (int i = 0; i < posts; ++i) {
      const double r = Uniform(rng_, 0.02, 0.12);
      if (Place(taken, r, &c)) scene->AddCircle(c, r);
    }
    const int people = UniformInt(rng_, 0, 2);
    for (int i = 0; i < people; ++i) {
      if (!Place(taken, 0.3, &c)) continue;
      const double a = Uniform(rng_, -kPi, kPi), gap = Uniform(rng_, 0.08, 0.18);
      const Point2 off(gap * std::cos(a), gap * std::sin(a));
      scene->AddCircle(c + off, Uniform(rng_, 0.045, 0.07));
      scene->AddCircle(c - off, Uniform(rng_, 0.045, 0.07));
    }
  }

  RackModel target_;
  std::vector<RackModel> others_;
  std::vector<std::string> sensors_;
  std::mt19937_64 rng_;
  std::uint64_t seed_;
  TemplateMatcher matcher_;
  ThreadPool& pool_;
  Footprint foot_;
  std::map<std::string, std::deque<SimFrame>> frames_;  // per scenario, frames not yet used
  std::uint64_t scenario_runs_ = 0;
};

/// Adds `w` (and its half turn for a half-turn-symmetric rack).
void AddPositive(const Window& w, bool symmetric, std::vector<Window>* out) {
  out->push_back(w);
  if (symmetric) out->push_back(RotateHalfTurn(w));
}

/// Positive windows from scene after scene until `count` are collected.
std::vector<Window> MakePositives(SceneMaker& maker, const RackModel& rack, int count) {
  std::vector<Window> out;
  const bool symmetric = rack.symmetry % 2 == 0;
  const double res = DetectorConfig{}.raster.resolution;
  const double half_step = maker.matcher().heading_step() / 2;
  std::mt19937_64& rng = maker.rng();
  std::uint64_t scenes = 0;
  while (static_cast<int>(out.size()) < count) {
    const std::uint64_t k = scenes++;
    const Scene s = k % 4 == 3 ? maker.Scenario(k % 8 == 3 ? "dock-approach" : "under-rack") : maker.Random(true);
    std::vector<Candidate> candidates;
    for (std::size_t t = 0; t < s.targets.size(); ++t) {
      if (s.legs_seen[t] < 3) continue;
      const Pose2& T = s.targets[t];
      for (int rep = 0; rep < 2; ++rep) {
        const Pose2 coarse(T.x + Uniform(rng, -0.5, 0.5) * res, T.y + Uniform(rng, -0.5, 0.5) * res,
                           T.yaw + Uniform(rng, -half_step, half_step));
        AddPositive(ExtractWindow(s.points, coarse, res), symmetric, &out);
      }
      if (candidates.empty()) candidates = maker.Candidates(s);
      // The matcher's best candidate on this rack: the exact run-time input.
      for (const Candidate& c : candidates) {
        if (std::hypot(c.T_sensor_rack.x - T.x, c.T_sensor_rack.y - T.y) < 1.5 * res &&
            std::abs(AngleDiff(c.T_sensor_rack.yaw, T.yaw, rack.YawPeriod())) < 2.0 * half_step + 1e-9) {
          AddPositive(ExtractWindow(s.points, c.T_sensor_rack, res), symmetric, &out);
          break;
        }
      }
    }
  }
  out.resize(static_cast<std::size_t>(count));
  return out;
}

enum class NegativeKind { kCandidate, kOffPose, kRandom };

/// Endless negatives, scene after scene: matcher candidates first, then off-pose and
/// random windows, each scene's batch in a fixed order.
class NegativeStream {
 public:
  NegativeStream(SceneMaker& maker, const RackModel& rack) : maker_(maker), rack_(rack) {}

  bool Next(Window* w, NegativeKind* kind = nullptr) {
    while (queue_.empty()) Refill();
    *w = queue_.front().first;
    if (kind) *kind = queue_.front().second;
    queue_.pop_front();
    return true;
  }
  std::uint64_t scenes() const { return scenes_; }

 private:
  void Refill() {
    const std::uint64_t k = scenes_++;
    const bool with_target = k % 5 == 4;  // 1 in 5 scenes carries the rack (off-pose negatives)
    const Scene s = k % 4 == 1 ? maker_.Scenario("clutter-negative") : maker_.Random(with_target);
    const double res = DetectorConfig{}.raster.resolution;
    std::mt19937_64& rng = maker_.rng();
    for (const Candidate& c : maker_.Candidates(s)) {
      if (!maker_.NearTarget(s, c.T_sensor_rack)) queue_.push_back({ExtractWindow(s.points, c.T_sensor_rack, res), NegativeKind::kCandidate});
    }
    for (const Pose2& T : s.targets) {
      for (int i = 0; i < 12; ++i) {
        Pose2 off = T;
        if (i % 2 == 0) {
          const double a = Uniform(rng, -kPi, kPi), d = Uniform(rng, 3.0, 10.0) * res;
          off = Pose2(T.x + d * std::cos(a), T.y + d * std::sin(a), T.yaw + Uniform(rng, -0.05, 0.05));
        } else {
          const double dyaw = Uniform(rng, DegToRad(15.0), DegToRad(90.0));
          off = Pose2(T.x + Uniform(rng, -1.0, 1.0) * res, T.y + Uniform(rng, -1.0, 1.0) * res,
                      T.yaw + (Chance(rng, 0.5) ? dyaw : -dyaw));
        }
        if (!maker_.NearTarget(s, off)) queue_.push_back({ExtractWindow(s.points, off, res), NegativeKind::kOffPose});
      }
    }
    for (int i = 0; i < 10 && !s.points.empty(); ++i) {
      const Point2& p = s.points[static_cast<std::size_t>(rng() % s.points.size())];
      const Pose2 T(p.x() + Uniform(rng, -0.4, 0.4), p.y() + Uniform(rng, -0.4, 0.4), Uniform(rng, -kPi, kPi));
      if (!maker_.NearTarget(s, T)) queue_.push_back({ExtractWindow(s.points, T, res), NegativeKind::kRandom});
    }
  }

  SceneMaker& maker_;
  const RackModel& rack_;
  std::deque<std::pair<Window, NegativeKind>> queue_;
  std::uint64_t scenes_ = 0;
};

double SecondsSince(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

std::vector<std::string> SplitCommas(const std::string& s) {
  std::vector<std::string> out;
  std::stringstream ss(s);
  for (std::string item; std::getline(ss, item, ',');) {
    if (!item.empty()) out.push_back(item);
  }
  return out;
}

/// A comma-separated list of sensor presets, at least one.
CLI::Validator SensorPresets() {
  return CLI::Validator(
      [](std::string& text) {
        const std::vector<std::string> names = SplitCommas(text);
        if (names.empty()) return std::string("names no sensor preset");
        for (const std::string& s : names) {
          if (!SensorPreset(s)) return "unknown sensor preset '" + s + "'";
        }
        return std::string();
      },
      "");
}

struct TrainOptions {
  std::string rack;
  std::string models_dir = "models";
  std::string out_path;
  long seed = 1000;
  long positives = 3000;
  long negatives_per_stage = 5000;
  long stages = 12;
  double hit_rate = 0.998;
  double false_alarm = CascadeTrainerConfig{}.stage_false_alarm;
  double target_false_alarm = CascadeTrainerConfig{}.target_false_alarm;
  long max_weak = CascadeTrainerConfig{}.max_weak_per_stage;
  long features_per_round = CascadeTrainerConfig{}.features_per_round;
  long max_draws = 200000;
  long held_out = 1000;
  std::string sensors = "tim571,ust10lx,r2000";
  long threads = 2;
};

void AddOptions(CLI::App& app, TrainOptions* o) {
  app.add_option("--rack", o->rack, "rack type to train (models DIR/NAME.rack)")
      ->required()
      ->type_name("NAME");
  app.add_option("--models", o->models_dir, "rack models directory")
      ->type_name("DIR")
      ->capture_default_str();
  app.add_option("--out", o->out_path, "cascade file to write")->required()->type_name("FILE");
  AddNumber(app, "--seed", &o->seed, "training seed (1..999 are kept for evaluation data)")
      ->type_name("N")
      ->check(AtLeast(1000));
  AddNumber(app, "--positives", &o->positives, "positive windows, both orientations counted")
      ->type_name("N")
      ->check(AtLeast(10));
  AddNumber(app, "--negatives-per-stage", &o->negatives_per_stage,
            "bootstrapped negatives per stage")
      ->type_name("N");
  AddNumber(app, "--stages", &o->stages, "stage limit")->type_name("N");
  AddNumber(app, "--hit-rate", &o->hit_rate, "stage hit-rate target")->type_name("X");
  AddNumber(app, "--false-alarm", &o->false_alarm, "stage false-alarm target")->type_name("X");
  AddNumber(app, "--target-false-alarm", &o->target_false_alarm, "overall false-alarm target")
      ->type_name("X");
  AddNumber(app, "--max-weak", &o->max_weak, "weak classifiers per stage at most")->type_name("N");
  AddNumber(app, "--features-per-round", &o->features_per_round,
            "random features tried per boosting round")
      ->type_name("N");
  AddNumber(app, "--max-draws", &o->max_draws, "negative draws per stage at most")->type_name("N");
  AddNumber(app, "--held-out", &o->held_out, "held-out positives (negatives: 5x)")
      ->type_name("N")
      ->check(AtLeast(0));
  app.add_option("--sensors", o->sensors, "comma-separated sensor presets")
      ->type_name("LIST")
      ->capture_default_str()
      ->check(SensorPresets());
  AddNumber(app, "--threads", &o->threads, "worker threads")->type_name("N")->check(InRange(1, 64));
}

int Train(const TrainOptions& o, const Args& args, std::ostream& out) {
  const std::string& rack_name = o.rack;
  const std::string& models_dir = o.models_dir;
  const std::string& out_path = o.out_path;
  const long seed = o.seed;
  const long positives_n = o.positives;
  const long held_out_n = o.held_out;
  const long threads = o.threads;
  const std::vector<std::string> sensors = SplitCommas(o.sensors);

  CascadeTrainerConfig config;
  config.seed = static_cast<std::uint64_t>(seed);
  config.max_stages = static_cast<int>(o.stages);
  config.stage_hit_rate = o.hit_rate;
  config.stage_false_alarm = o.false_alarm;
  config.target_false_alarm = o.target_false_alarm;
  config.max_weak_per_stage = static_cast<int>(o.max_weak);
  config.features_per_round = static_cast<int>(o.features_per_round);
  config.negatives_per_stage = static_cast<int>(o.negatives_per_stage);
  config.max_negative_draws_per_stage = o.max_draws;
  config.resolution = DetectorConfig{}.raster.resolution;
  config.rack = rack_name;

  const RackModel rack = LoadRackModel(models_dir + "/" + rack_name + ".rack");
  std::vector<RackModel> others;
  std::vector<std::string> other_files;
  for (const auto& e : std::filesystem::directory_iterator(models_dir)) {
    if (e.path().extension() == ".rack" && e.path().stem() != rack_name) other_files.push_back(e.path().string());
  }
  std::sort(other_files.begin(), other_files.end());  // directory order is not deterministic
  for (const std::string& f : other_files) others.push_back(LoadRackModel(f));

  ThreadPool pool(static_cast<int>(threads));
  const auto t_start = std::chrono::steady_clock::now();

  // Training data from seed streams 1 (positives) and 2 (negatives); held-out from 3, 4.
  SceneMaker pos_maker(rack, others, sensors, DeriveSeed(static_cast<std::uint64_t>(seed), 1), pool);
  const std::vector<Window> positives = MakePositives(pos_maker, rack, static_cast<int>(positives_n));
  const double t_positives = SecondsSince(t_start);
  out << "train " << rack_name << ": " << positives.size() << " positive windows in " << std::fixed
      << std::setprecision(1) << t_positives << " s\n";

  SceneMaker neg_maker(rack, others, sensors, DeriveSeed(static_cast<std::uint64_t>(seed), 2), pool);
  NegativeStream negatives(neg_maker, rack);
  const NegativeSource source = [&negatives](Window* w) { return negatives.Next(w); };

  const auto t_train = std::chrono::steady_clock::now();
  const CascadeTrainingResult result = TrainCascade(positives, source, config, &pool, [&out](const StageReport& s) {
    out << "  stage " << std::setw(2) << s.stage << ": " << std::setw(3) << s.weak_count << " weak, " << s.positives
        << " pos, " << s.negatives << " neg (drawn " << s.negatives_drawn << ", input FA " << std::setprecision(5)
        << s.input_false_alarm << "), hit " << std::setprecision(4) << s.hit_rate << ", FA " << s.false_alarm << ", "
        << std::setprecision(1) << s.seconds << " s\n"
        << std::flush;
  });
  const double t_training = SecondsSince(t_train);
  out << "stopped: " << result.stop_reason << "\n";

  // Held-out rates.
  SceneMaker held_pos_maker(rack, others, sensors, DeriveSeed(static_cast<std::uint64_t>(seed), 3), pool);
  SceneMaker held_neg_maker(rack, others, sensors, DeriveSeed(static_cast<std::uint64_t>(seed), 4), pool);
  const std::vector<Window> held_pos = held_out_n ? MakePositives(held_pos_maker, rack, static_cast<int>(held_out_n)) : std::vector<Window>{};
  NegativeStream held_stream(held_neg_maker, rack);
  std::vector<Window> held_neg;
  int by_kind[3] = {0, 0, 0}, fp_kind[3] = {0, 0, 0};
  for (long i = 0; i < 5 * held_out_n; ++i) {
    Window w;
    NegativeKind kind;
    held_stream.Next(&w, &kind);
    held_neg.push_back(w);
    ++by_kind[static_cast<int>(kind)];
    fp_kind[static_cast<int>(kind)] += result.cascade.Classify(w);
  }
  const CascadeRates held = MeasureRates(result.cascade, held_pos, held_neg);

  // Evaluation cost: every held-out window, window to decision (integral image included).
  std::vector<Window> all = held_pos;
  all.insert(all.end(), held_neg.begin(), held_neg.end());
  int sink = 0;
  const auto t_eval = std::chrono::steady_clock::now();
  const int reps = 20;
  for (int r = 0; r < reps; ++r) {
    for (const Window& w : all) sink += result.cascade.Classify(w);
  }
  const double us_per_window = all.empty() ? 0.0 : SecondsSince(t_eval) * 1e6 / (reps * static_cast<double>(all.size()));

  std::ostringstream summary;
  summary << std::setprecision(4);
  summary << "stages " << result.cascade.stage_count() << ", weak classifiers " << result.cascade.weak_count() << " (";
  for (std::size_t i = 0; i < result.stages.size(); ++i) summary << (i ? " " : "") << result.stages[i].weak_count;
  summary << " per stage), stop: " << result.stop_reason << "\n";
  summary << "training estimate: hit rate " << result.hit_rate << ", false alarm " << result.false_alarm << "\n";
  summary << "held-out: hit rate " << held.hit_rate() << " (" << held.true_positives << "/" << held.positives
          << "), false alarm " << held.false_alarm() << " (" << held.false_positives << "/" << held.negatives << ")";
  const char* names[3] = {"matcher candidates", "off-pose", "random"};
  for (int k = 0; k < 3; ++k) summary << "; " << names[k] << " " << fp_kind[k] << "/" << by_kind[k];
  summary << "\n";

  std::ostringstream header;
  header << "Haar cascade of rack type '" << rack_name << "', written by rackdet train (see models/README.md).\n"
         << "command: rackdet train";
  for (const std::string& a : args) header << " " << a;
  header << "\nseed " << seed << " (streams: 1 positives, 2 negatives, 3-4 held out); "
         << positives.size() << " positives; sensors " << o.sensors << "\n"
         << "stage hit-rate " << config.stage_hit_rate << ", stage false-alarm "
         << config.stage_false_alarm << ", target false-alarm " << config.target_false_alarm
         << ", max weak " << config.max_weak_per_stage << ", features per round "
         << config.features_per_round << ", negatives per stage " << config.negatives_per_stage
         << "\n"
         << summary.str();
  SaveHaarCascade(out_path, result.cascade, header.str());

  out << summary.str() << std::setprecision(1) << "time: positives " << t_positives << " s, training " << t_training
      << " s (" << negatives.scenes() << " negative scenes), total " << SecondsSince(t_start) << " s; evaluation "
      << std::setprecision(3) << us_per_window << " us/window (" << (sink >= 0 ? all.size() : 0) << " windows x " << reps
      << ")\n"
      << "wrote " << out_path << "\n";
  return 0;
}

}  // namespace

Run AddTrain(CLI::App& app) {
  auto o = std::make_shared<TrainOptions>();
  AddOptions(app, o.get());
  return [o](const Args& args, std::ostream& out, std::ostream&) { return Train(*o, args, out); };
}

}  // namespace rackdet::cli
