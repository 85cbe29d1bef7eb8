// rackdet eval LOG... : detections against the logs' truth lines. Recall, precision, F1,
// false detections per 1000 scans, pose RMSE and 95th percentiles per scene and distance
// band with the oracle and the Cramér-Rao bound (the accuracy target) beside them, and the
// cascade alone (confusion matrix, PR and ROC curves with AUC), as text, JSON (--json FILE)
// and SVG plots (--plots DIR).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <ostream>

#include "cli/commands.h"
#include "cli/detector_options.h"
#include "cli/evaluation.h"
#include "cli/track_evaluation.h"
#include "cli/options.h"
#include "rackdet/config/config.h"
#include "rackdet/core/thread_pool.h"
#include "rackdet/eval/svg.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/protocol/json.h"
#include "rackdet/track/tracker.h"

namespace rackdet::cli {

namespace {

struct EvalOptions {
  std::vector<std::string> logs;
  std::optional<std::string> json_path, plots_dir, misses_path;
  bool no_oracle = false;
  long max_scans = 0;  ///< per log; 0: all
  std::string topic;   ///< empty: every sensor
  std::string odom_topic = "/odom";  ///< a bag's nav_msgs/Odometry topic; empty: none
  DetectorFlags detector;
  bool track = false;    ///< the docking phases of the tracker instead
  std::string mounting;  ///< "X,Y,YAW" for --track; empty: the log's
};

void AddOptions(CLI::App& app, EvalOptions* o) {
  app.footer(
      "Compares the detector's output with the logs' truth lines.\n"
      "--misses FILE writes one JSON line per missed rack (\"kind\": \"missed\": scene, scan\n"
      "index, truth pose, the pipeline stage that lost it) and per false detection (\"kind\":\n"
      "\"false\"); draw one with `rackdet render LOG --scan I --detect`.");
  app.add_option("LOG", o->logs, "the recordings, with truth lines")->required();
  app.add_option("--json", o->json_path, "also write the figures, PR and ROC curves as JSON")
      ->type_name("FILE");
  app.add_option("--plots", o->plots_dir, "write the cascade's PR and ROC plots (pr.svg, roc.svg)")
      ->type_name("DIR");
  app.add_option("--misses", o->misses_path,
                 "write the missed racks and false detections, JSON Lines")
      ->type_name("FILE");
  app.add_flag("--no-oracle", o->no_oracle,
               "leave out the oracle (least squares on the points on the legs)");
  AddNumber(app, "--max-scans", &o->max_scans, "only the first N scans of each log, 0: all")
      ->type_name("N");
  app.add_option("--topic", o->topic,
                 "a ROS bag's LaserScan topic / CARMEN laser type (default: all)")
      ->type_name("T");
  AddOdomTopicOption(app, &o->odom_topic);
  app.add_flag("--track", o->track,
               "evaluate the tracker instead, by docking phase (approach, final, under, still): "
               "availability, RMSE, longest gap, false tracks per 1000 scans, beside the per-scan "
               "detector and the per-scan oracle floor");
  app.add_option("--mounting", o->mounting,
                 "T_base_sensor as X,Y,YAW [m, m, rad] for --track (default: the log's "
                 "mounting line, else 0,0,0)")
      ->type_name("X,Y,YAW");
  AddDetectorOptions(app, &o->detector);
}

std::string NoiseText(const RangeNoise& n) {
  char buf[128];
  std::snprintf(buf, sizeof buf, "sigma(r) = sqrt((%g mm)^2 + (%g %% of r)^2)", 1000 * n.sigma,
                100 * n.sigma_rel);
  return buf;
}

void PrintBandTable(std::ostream& out, const std::string& scene, const SceneStats& s, bool oracle) {
  char line[512];
  for (int b = 0; b < kBandCount; ++b) {
    const BandStats& band = s.bands[static_cast<std::size_t>(b)];
    if (band.counted == 0 && band.errors.count() == 0) continue;
    const PoseErrorStats& e = band.errors;
    const PoseErrorStats& o = band.oracle;
    const double recall = band.counted ? double(band.found) / double(band.counted) : std::nan("");
    std::snprintf(line, sizeof line, "%-34s %-6s %6ld %7s  %6s %6s %6s  %6s %6s %6s", scene.c_str(),
                  BandName(static_cast<Band>(b)), band.counted, Fmt("%.2f%%", 100 * recall).c_str(),
                  Fmt("%.2f", 1000 * e.RmseX()).c_str(), Fmt("%.2f", 1000 * e.RmseY()).c_str(),
                  Fmt("%.3f", RadToDeg(e.RmseYaw())).c_str(), Fmt("%.2f", 1000 * e.P95X()).c_str(),
                  Fmt("%.2f", 1000 * e.P95Y()).c_str(), Fmt("%.3f", RadToDeg(e.P95Yaw())).c_str());
    out << line;
    if (oracle && o.count() > 0) {
      std::snprintf(line, sizeof line, "  %6s %6s %6s  %5s %5s %5s", Fmt("%.2f", 1000 * o.RmseX()).c_str(),
                    Fmt("%.2f", 1000 * o.RmseY()).c_str(), Fmt("%.3f", RadToDeg(o.RmseYaw())).c_str(),
                    Fmt("%.2f", e.RmseX() / o.RmseX()).c_str(), Fmt("%.2f", e.RmseY() / o.RmseY()).c_str(),
                    Fmt("%.2f", e.RmseYaw() / o.RmseYaw()).c_str());
      out << line;
    }
    const CrbStats& c = band.crb;
    if (c.racks > 0) {
      const PoseErrorStats& ce = c.errors;
      std::snprintf(
          line, sizeof line, "  %6s %6s %6s  %5s %5s %5s", Fmt("%.2f", 1000 * c.CrbX()).c_str(),
          Fmt("%.2f", 1000 * c.CrbY()).c_str(), Fmt("%.3f", RadToDeg(c.CrbYaw())).c_str(),
          Fmt("%.2f", ce.RmseX() / c.CrbX()).c_str(), Fmt("%.2f", ce.RmseY() / c.CrbY()).c_str(),
          Fmt("%.2f", ce.RmseYaw() / c.CrbYaw()).c_str());
      out << line;
    }
    out << '\n';
  }
}

void WriteStatsJson(daemon::JsonWriter& w, const SceneStats& s) {
  w.BeginObject();
  w.Key("scans").Int(s.scans);
  w.Key("truth").Int(s.truth);
  w.Key("detections").Int(s.detections);
  w.Key("recall_counted").Int(s.counted());
  w.Key("recall_found").Int(s.found());
  w.Key("recall").Number(s.Recall());
  w.Key("precision").Number(s.Precision());
  const double p = s.Precision(), r = s.Recall();
  w.Key("f1").Number(p + r > 0 ? 2 * p * r / (p + r) : std::nan(""));
  w.Key("false_detections").Int(s.false_detections);
  w.Key("false_per_1000_scans").Number(s.FalsePer1000());
  w.Key("bands").BeginObject();
  for (int b = 0; b < kBandCount; ++b) {
    const BandStats& band = s.bands[static_cast<std::size_t>(b)];
    if (band.counted == 0 && band.errors.count() == 0) continue;
    w.Key(BandName(static_cast<Band>(b))).BeginObject();
    w.Key("counted").Int(band.counted);
    w.Key("found").Int(band.found);
    w.Key("matched").Uint(band.errors.count());
    const auto pose = [&](const char* key, const PoseErrorStats& e) {
      w.Key(key).BeginObject();
      w.Key("rmse_x_mm").Number(1000 * e.RmseX());
      w.Key("rmse_y_mm").Number(1000 * e.RmseY());
      w.Key("rmse_yaw_deg").Number(RadToDeg(e.RmseYaw()));
      w.Key("p95_x_mm").Number(1000 * e.P95X());
      w.Key("p95_y_mm").Number(1000 * e.P95Y());
      w.Key("p95_yaw_deg").Number(RadToDeg(e.P95Yaw()));
      w.EndObject();
    };
    pose("error", band.errors);
    if (band.oracle.count() > 0) pose("oracle", band.oracle);
    if (band.crb.racks + band.crb.unbounded > 0) {
      const CrbStats& c = band.crb;
      const PoseErrorStats& e = c.errors;
      w.Key("crb").BeginObject();
      w.Key("racks").Int(c.racks);
      w.Key("unbounded").Int(c.unbounded);
      w.Key("crb_x_mm").Number(1000 * c.CrbX());
      w.Key("crb_y_mm").Number(1000 * c.CrbY());
      w.Key("crb_yaw_deg").Number(RadToDeg(c.CrbYaw()));
      w.Key("rmse_x_mm").Number(1000 * e.RmseX());
      w.Key("rmse_y_mm").Number(1000 * e.RmseY());
      w.Key("rmse_yaw_deg").Number(RadToDeg(e.RmseYaw()));
      w.Key("ratio_x").Number(e.RmseX() / c.CrbX());
      w.Key("ratio_y").Number(e.RmseY() / c.CrbY());
      w.Key("ratio_yaw").Number(e.RmseYaw() / c.CrbYaw());
      w.EndObject();
    }
    w.EndObject();
  }
  w.EndObject();
  w.EndObject();
}

// Where the verifier's true and false hypotheses lie: the positives' lowest and 1st
// percentile log-likelihood ratio, and how many negatives score below the lowest positive (what
// a threshold there would remove without losing a rack).
struct VerifierSummary {
  long positives = 0, negatives = 0, negatives_below = 0;
  double positive_min = std::numeric_limits<double>::quiet_NaN();
  double positive_p1 = std::numeric_limits<double>::quiet_NaN();
};

VerifierSummary SummarizeVerifier(const std::vector<ScoredLabel>& labels) {
  VerifierSummary s;
  std::vector<double> positive;
  for (const ScoredLabel& l : labels) {
    if (l.positive) positive.push_back(l.score);
  }
  std::sort(positive.begin(), positive.end());
  s.positives = static_cast<long>(positive.size());
  s.negatives = static_cast<long>(labels.size()) - s.positives;
  if (positive.empty()) return s;
  s.positive_min = positive.front();
  s.positive_p1 = positive[positive.size() / 100];
  for (const ScoredLabel& l : labels) {
    if (!l.positive && l.score < s.positive_min) ++s.negatives_below;
  }
  return s;
}

void WriteCurveJson(daemon::JsonWriter& w, const std::vector<std::pair<double, double>>& curve) {
  w.BeginArray();
  for (const auto& [x, y] : curve) w.BeginArray().Number(x).Number(y).EndArray();
  w.EndArray();
}

void WritePhaseJson(daemon::JsonWriter& w, const PhaseFigures& f) {
  w.BeginObject();
  w.Key("scans").Int(f.scans);
  w.Key("available").Int(f.available);
  w.Key("availability").Number(f.Availability());
  w.Key("rmse_x_mm").Number(1000 * f.errors.RmseX());
  w.Key("rmse_y_mm").Number(1000 * f.errors.RmseY());
  w.Key("rmse_yaw_deg").Number(RadToDeg(f.errors.RmseYaw()));
  w.Key("longest_gap_s").Number(f.longest_gap_s);
  w.Key("longest_gap_scans").Int(f.longest_gap_scans);
  w.Key("false").Int(f.false_count);
  w.Key("false_per_1000_scans").Number(f.FalsePer1000());
  w.EndObject();
}

void WriteDockRunJson(daemon::JsonWriter& w, const DockRunFigures& f) {
  w.BeginObject();
  for (int p = 0; p < kDockPhaseCount; ++p) {
    const auto i = static_cast<std::size_t>(p);
    if (f.tracks[i].scans == 0) continue;
    w.Key(DockPhaseName(static_cast<DockPhase>(p))).BeginObject();
    w.Key("tracks");
    WritePhaseJson(w, f.tracks[i]);
    w.Key("raw");
    WritePhaseJson(w, f.raw[i]);
    w.Key("oracle").BeginObject();
    w.Key("rmse_x_mm").Number(1000 * f.oracle[i].RmseX());
    w.Key("rmse_y_mm").Number(1000 * f.oracle[i].RmseY());
    w.Key("rmse_yaw_deg").Number(RadToDeg(f.oracle[i].RmseYaw()));
    w.EndObject();
    w.EndObject();
  }
  w.EndObject();
}

// eval --track: the tracker and, beside it, the per-scan detector on every scan.
int EvalTrack(const EvalOptions& o, std::ostream& out) {
  const DetectorSetup setup = MakeDetectorSetup(o.detector);
  const auto detector = MakeDetector(setup);
  ThreadPool pool(setup.threads);
  TrackEvaluation eval(detector->models());
  std::optional<Pose2> mounting;
  if (!o.mounting.empty()) mounting = ParseMounting(o.mounting, "--mounting");
  DetectionResult tracked, raw;
  for (const std::string& path : o.logs) {
    const auto source = OpenAnyScanSource(path, o.topic, o.odom_topic);
    const Pose2 T_base_sensor = mounting.value_or(source->mounting().value_or(Pose2()));
    Tracker tracker(*detector, TrackingConfig{}, T_base_sensor);
    eval.BeginLog(SceneName(path));
    long n = 0;
    while (auto rec = source->Next()) {
      if (o.max_scans > 0 && n++ >= o.max_scans) break;
      for (const OdomSample& odom : rec->odom) tracker.AddOdometry(odom);
      tracker.Process(rec->scan, pool, &tracked);
      detector->Detect(rec->scan, pool, {}, &raw);
      eval.Add(*rec, T_base_sensor, tracker.tracks(), raw.detections, ScanToPoints(rec->scan));
    }
  }
  PrintTrackEvaluation(out, eval);
  if (const auto& json_path = o.json_path) {
    daemon::JsonWriter w;
    w.BeginObject();
    w.Key("tracking").BeginObject();
    w.Key("scenes").BeginObject();
    for (const auto& [scene, f] : eval.scenes()) {
      w.Key(scene);
      WriteDockRunJson(w, f);
    }
    w.EndObject();
    w.Key("total");
    WriteDockRunJson(w, eval.Total());
    w.EndObject();
    w.EndObject();
    std::ofstream f(*json_path);
    f << w.str() << '\n';
    if (!f) throw std::runtime_error(*json_path + ": cannot write");
  }
  return 0;
}

int Eval(const EvalOptions& o, std::ostream& out, std::ostream& err) {
  if (o.track) return EvalTrack(o, out);
  const DetectorSetup setup = MakeDetectorSetup(o.detector);
  const auto detector = MakeDetector(setup);
  ThreadPool pool(setup.threads);
  const bool oracle = !o.no_oracle;
  const long max_scans = o.max_scans;
  Evaluation eval(detector->models(), MatchConfig{}, oracle);
  // The CRB's range noise: the simulator's, from a simulated log's header; else the
  // configuration's [sensor] (its defaults are the simulator's).
  RangeNoise configured;
  if (o.detector.config) {
    const SensorNoiseConfig c = LoadDaemonConfig(*o.detector.config).sensor;
    configured = {c.sigma, c.sigma_rel};
  }
  const std::string configured_from =
      o.detector.config ? "[sensor] of " + *o.detector.config : "the default [sensor]";
  std::map<std::string, std::vector<std::string>> noise_sources;  // model and source -> scenes
  std::uint64_t skipped = 0;
  for (const std::string& path : o.logs) {
    const auto source = OpenAnyScanSource(path, o.topic, o.odom_topic);
    const std::string scene = SceneName(path);
    std::optional<RangeNoise> noise;  // known at the log's first scan
    long n = 0;
    while (auto rec = source->Next()) {
      if (max_scans > 0 && n++ >= max_scans) break;
      if (!noise) {
        std::string from = configured_from;
        for (const std::string& comment : source->header_comments()) {
          if ((noise = SimulatorNoise(comment))) {
            from = "the simulator's, in the log";
            break;
          }
        }
        if (!noise) noise = configured;
        noise_sources[NoiseText(*noise) + " (" + from + ")"].push_back(scene);
      }
      const Points2 points = ScanToPoints(rec->scan);
      eval.Add(scene, *rec, points, detector->Detect(rec->scan, pool), &*noise);
    }
    skipped += source->skipped();
  }

  // Text report.
  out << "method: " << MethodName(setup.config.method) << ", models: " << setup.models_dir << "\n\n";
  out << "Detection by scene (recall: racks within 3 m with >= 3 legs visible)\n";
  char line[512];
  std::snprintf(line, sizeof line, "%-34s %6s %7s %8s %9s %7s %7s %9s\n", "scene", "scans", "truth",
                "recall", "precision", "F1", "false", "false/1k");
  out << line;
  const auto scene_row = [&](const std::string& name, const SceneStats& s) {
    const double p = s.Precision(), r = s.Recall();
    std::snprintf(line, sizeof line, "%-34s %6ld %7ld %8s %9s %7s %7ld %9s\n", name.c_str(), s.scans, s.truth,
                  Fmt("%.2f%%", 100 * r).c_str(), Fmt("%.2f%%", 100 * p).c_str(),
                  Fmt("%.3f", p + r > 0 ? 2 * p * r / (p + r) : std::nan("")).c_str(), s.false_detections,
                  Fmt("%.2f", s.FalsePer1000()).c_str());
    out << line;
  };
  for (const auto& [name, s] : eval.scenes()) scene_row(name, s);
  const SceneStats total = eval.Total();
  scene_row("TOTAL", total);

  out << "\nPose error of matched racks (sensor frame; x, y [mm], yaw [deg], modulo the rack's symmetry)\n";
  std::snprintf(line, sizeof line, "%-34s %-6s %6s %7s  %6s %6s %6s  %6s %6s %6s", "scene", "band", "racks",
                "recall", "rmse_x", "rmse_y", "rmse_t", "p95_x", "p95_y", "p95_t");
  out << line;
  if (oracle) {
    std::snprintf(line, sizeof line, "  %6s %6s %6s  %5s %5s %5s", "orc_x", "orc_y", "orc_t", "x/orc", "y/orc",
                  "t/orc");
    out << line;
  }
  std::snprintf(line, sizeof line, "  %6s %6s %6s  %5s %5s %5s", "crb_x", "crb_y", "crb_t", "x/crb",
                "y/crb", "t/crb");
  out << line << '\n';
  for (const auto& [name, s] : eval.scenes()) PrintBandTable(out, name, s, oracle);
  PrintBandTable(out, "TOTAL", total, oracle);
  out << "crb: the Cramer-Rao bound, the accuracy target (sqrt of the mean of the racks' "
         "bounds' variances);\n"
         "x/crb: the detector's RMSE on the same racks over it. orc: least squares on the "
         "points on the legs\n"
         "from the truth. Range noise of the bound:\n";
  for (const auto& [model, scenes] : noise_sources) {
    out << "  " << model << ": " << scenes.size() << (scenes.size() == 1 ? " log\n" : " logs\n");
  }
  out << "Mean error along the line of sight (sensor to rack origin, + away; matched racks):";
  for (const auto& [rack, los] : eval.line_of_sight()) {
    std::snprintf(line, sizeof line, " %s %+.2f mm (%ld)", rack.c_str(), 1e3 * los.Mean(),
                  los.racks);
    out << line;
  }
  out << '\n';

  // Where the missed racks were lost.
  std::map<std::string, long> by_stage;
  long missed = 0;
  for (const Failure& failure : eval.failures()) {
    if (!failure.false_detection) ++by_stage[failure.stage], ++missed;
  }
  out << "\nMissed racks by the stage that lost them (" << missed << "):";
  for (const auto& [stage, n] : by_stage) out << ' ' << stage << ' ' << n;
  out << '\n';

  // The caps that bound a scan's cost, where they bit.
  const Evaluation::Caps& caps = eval.caps();
  out << "Caps that bit (the worst case's bounds): max_candidates in " << caps.candidate_scans
      << " of " << caps.scans << " scans, max_rois in " << caps.roi_scans << " ("
      << caps.rois_left_out << " ROIs left out)\n";

  // The cascade alone.
  const std::vector<ScoredLabel>& labels = eval.roi_labels();
  const ConfusionMatrix cm = Confusion(labels);
  const auto pr = PrCurve(labels);
  const auto roc = RocCurve(labels);
  const double auc = AreaUnder(roc);
  out << "\nCascade alone, on the merged ROIs (positive: a truth rack of that type within 0.25 m, 15 deg)\n";
  std::snprintf(line, sizeof line,
                "  ROIs %zu | TP %ld  FP %ld  TN %ld  FN %ld | precision %s  recall %s  F1 %s | ROC AUC %s\n",
                labels.size(), cm.tp, cm.fp, cm.tn, cm.fn, Fmt("%.4f", cm.Precision()).c_str(),
                Fmt("%.4f", cm.Recall()).c_str(), Fmt("%.4f", cm.F1()).c_str(), Fmt("%.4f", auc).c_str());
  out << line;

  // The beam verifier, on the hypotheses that reached it.
  const std::vector<ScoredLabel>& verified = eval.verifier_labels();
  const auto verifier_pr = PrCurve(verified);
  const VerifierSummary vs = SummarizeVerifier(verified);
  out << "\nBeam verifier (log-likelihood ratio of rack / no rack), on the refined hypotheses "
         "(positive: refined pose on a truth rack)\n";
  std::snprintf(line, sizeof line,
                "  hypotheses %zu (positive %ld) | positives' LLR min %s, 1st percentile %s | "
                "negatives below the positives' minimum: %ld of %ld\n",
                verified.size(), vs.positives, Fmt("%.1f", vs.positive_min).c_str(),
                Fmt("%.1f", vs.positive_p1).c_str(), vs.negatives_below, vs.negatives);
  out << line;
  if (skipped > 0) out << "\n" << skipped << " malformed record(s) skipped\n";

  if (const auto& json_path = o.json_path) {
    daemon::JsonWriter w;
    w.BeginObject();
    w.Key("method").String(MethodName(setup.config.method));
    w.Key("scenes").BeginObject();
    for (const auto& [name, s] : eval.scenes()) {
      w.Key(name);
      WriteStatsJson(w, s);
    }
    w.EndObject();
    w.Key("total");
    WriteStatsJson(w, total);
    w.Key("line_of_sight_bias_m").BeginObject();
    for (const auto& [rack, los] : eval.line_of_sight()) w.Key(rack).Number(los.Mean());
    w.EndObject();
    w.Key("missed_by_stage").BeginObject();
    for (const auto& [stage, n] : by_stage) w.Key(stage).Int(n);
    w.EndObject();
    w.Key("cascade").BeginObject();
    w.Key("rois").Uint(labels.size());
    w.Key("confusion").BeginObject().Key("tp").Int(cm.tp).Key("fp").Int(cm.fp).Key("tn").Int(cm.tn).Key("fn").Int(cm.fn).EndObject();
    w.Key("precision").Number(cm.Precision());
    w.Key("recall").Number(cm.Recall());
    w.Key("f1").Number(cm.F1());
    w.Key("roc_auc").Number(auc);
    w.Key("pr_curve");
    WriteCurveJson(w, pr);
    w.Key("roc_curve");
    WriteCurveJson(w, roc);
    w.EndObject();
    w.Key("verifier").BeginObject();
    w.Key("hypotheses").Uint(verified.size());
    w.Key("positives").Int(vs.positives);
    w.Key("positive_min_llr").Number(vs.positive_min);
    w.Key("negatives_below_positive_min").Int(vs.negatives_below);
    w.Key("pr_curve");
    WriteCurveJson(w, verifier_pr);
    w.EndObject();
    w.EndObject();
    std::ofstream f(*json_path);
    f << w.str() << '\n';
    if (!f) throw std::runtime_error(*json_path + ": cannot write");
  }
  if (const auto& misses_path = o.misses_path) {
    std::ofstream f(*misses_path);
    const auto pose = [](daemon::JsonWriter& w, const char* key, const Pose2& p) {
      w.Key(key).BeginObject().Key("x").Number(p.x).Key("y").Number(p.y).Key("yaw").Number(p.yaw).EndObject();
    };
    for (const Failure& failure : eval.failures()) {
      daemon::JsonWriter w;
      w.BeginObject();
      w.Key("kind").String(failure.false_detection ? "false" : "missed");
      w.Key("scene").String(failure.scene);
      w.Key("scan").Int(failure.scan);
      w.Key("stamp").Number(failure.stamp);
      if (failure.false_detection) {
        w.Key("detected").String(failure.detected_rack);
        pose(w, "pose", failure.detected_pose);
        w.Key("score").Number(failure.cascade_score);
        w.Key("fit_error").Number(failure.fit_error);
        if (!failure.rack.empty()) {
          w.Key("nearest_truth").String(failure.rack);
          pose(w, "truth", failure.T_sensor_rack);
        }
        w.EndObject();
        f << w.str() << '\n';
        continue;
      }
      w.Key("rack").String(failure.rack);
      pose(w, "truth", failure.T_sensor_rack);
      w.Key("stage").String(failure.stage);
      if (failure.has_roi) {
        pose(w, "roi", failure.roi_pose);
        pose(w, "refined", failure.refined_pose);
        w.Key("cascade_score").Number(failure.cascade_score);
        w.Key("fit_error").Number(failure.fit_error);
      }
      w.EndObject();
      f << w.str() << '\n';
    }
    if (!f) throw std::runtime_error(*misses_path + ": cannot write");
  }
  if (const auto& dir = o.plots_dir) {
    std::filesystem::create_directories(*dir);
    WriteSvgFile(*dir + "/pr.svg", RenderLinePlotSvg("Cascade precision-recall on merged ROIs", "recall",
                                                     "precision", {{"cascade", pr}}));
    WriteSvgFile(*dir + "/roc.svg",
                 RenderLinePlotSvg("Cascade ROC on merged ROIs (AUC " + Fmt("%.4f", auc) + ")",
                                   "false positive rate", "true positive rate",
                                   {{"cascade", roc}, {"chance", {{0.0, 0.0}, {1.0, 1.0}}}}));
    WriteSvgFile(*dir + "/verifier-pr.svg",
                 RenderLinePlotSvg("Beam verifier precision-recall on refined hypotheses", "recall",
                                   "precision", {{"verifier", verifier_pr}}));
  }
  (void)err;
  return 0;
}

}  // namespace

Run AddEval(CLI::App& app) {
  auto o = std::make_shared<EvalOptions>();
  AddOptions(app, o.get());
  return [o](const Args&, std::ostream& out, std::ostream& err) { return Eval(*o, out, err); };
}

}  // namespace rackdet::cli
