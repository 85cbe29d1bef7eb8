// The daemon's TOML configuration: defaults, every key, and errors at file:line:column.
#include <cstdint>
#include <cstdio>
#include <fstream>
#include <map>
#include <set>
#include <string>
#include <variant>
#include <vector>

#include <gtest/gtest.h>

#include "cli/options.h"
#include "cli/detector_options.h"
#include "cli/paths.h"
#include "rackdet/config/config.h"
#include "rackdet/config/detector_params.h"

namespace rackdet {
namespace {

ConfigError ExpectError(const std::string& text) {
  try {
    ParseDaemonConfig(text, "test.toml");
  } catch (const ConfigError& e) {
    return e;
  }
  ADD_FAILURE() << "accepted:\n" << text;
  return ConfigError("", 0, 0, "");
}

TEST(ConfigTest, EmptyFileGivesTheStructDefaults) {
  const DaemonConfig c = ParseDaemonConfig("", "empty.toml");
  const DaemonConfig d;
  EXPECT_EQ(c.output.socket, d.output.socket);
  EXPECT_EQ(c.output.mode, 0660u);
  EXPECT_EQ(c.output.client_queue, d.output.client_queue);
  EXPECT_EQ(c.detector.threads, 4);
  EXPECT_EQ(DifferingDetectorParams(c.detector.config, DetectorConfig{}),
            std::vector<std::string>{});
  EXPECT_EQ(c.log.level, LogLevel::kInfo);
  EXPECT_EQ(c.input.options.stale_timeout_s, SensorInputOptions{}.stale_timeout_s);
}

TEST(ConfigTest, ReadsEveryKey) {
  const DaemonConfig c = ParseDaemonConfig(R"(
[input]
uri = "replay:logs/a.scanlog?rate=2"
reconnect_min_s = 0.5
reconnect_max_s = 8
stale_timeout_s = 2.5
connect_timeout_s = 1.5
exit_on_end = true

[output]
socket = "/tmp/x.sock"
mode = "0640"
group = "dialout"
client_queue = 32
max_clients = 5
max_request_bytes = 4096
status_interval_s = 0

[detector]
models_dir = "m"
racks = ["rack-a"]
threads = 4
[detector.raster]
resolution = 0.05
[detector.matcher]
heading_step_deg = 3

[mounting]
x = 0.25
y = -0.1
yaw = 3.14159

[log]
level = "debug"
burst = 3
interval_s = 5
)", "full.toml", "/etc/rackdet");
  EXPECT_EQ(c.input.uri, "replay:/etc/rackdet/logs/a.scanlog?rate=2");
  EXPECT_EQ(c.input.options.reconnect_min_s, 0.5);
  EXPECT_EQ(c.input.options.reconnect_max_s, 8.0);
  EXPECT_EQ(c.input.options.stale_timeout_s, 2.5);
  EXPECT_EQ(c.input.options.connect_timeout_s, 1.5);
  EXPECT_TRUE(c.input.exit_on_end);
  EXPECT_EQ(c.output.socket, "/tmp/x.sock");
  EXPECT_EQ(c.output.mode, 0640u);
  EXPECT_EQ(c.output.group, "dialout");
  EXPECT_EQ(c.output.client_queue, 32);
  EXPECT_EQ(c.output.max_clients, 5);
  EXPECT_EQ(c.output.max_request_bytes, 4096);
  EXPECT_EQ(c.output.status_interval_s, 0.0);
  EXPECT_EQ(c.detector.models_dir, "/etc/rackdet/m");
  EXPECT_EQ(c.detector.racks, std::vector<std::string>{"rack-a"});
  EXPECT_EQ(c.detector.threads, 4);
  EXPECT_EQ(c.detector.config.raster.resolution, 0.05);
  EXPECT_EQ(c.detector.config.matcher.heading_step, DegToRad(3.0));
  EXPECT_EQ(c.mounting.T_base_sensor.x, 0.25);
  EXPECT_EQ(c.mounting.T_base_sensor.y, -0.1);
  EXPECT_NEAR(c.mounting.T_base_sensor.yaw, 3.14159, 1e-12);
  EXPECT_EQ(c.log.level, LogLevel::kDebug);
  EXPECT_EQ(c.log.burst, 3);
  EXPECT_EQ(c.log.interval_s, 5.0);
}

TEST(ConfigTest, OctalIntegerModeAndAbsolutePathsStay) {
  const DaemonConfig c = ParseDaemonConfig("[output]\nmode = 0o600\n[input]\nuri = \"replay:/abs/x.log\"\n"
                                           "[detector]\nmodels_dir = \"/opt/m\"\n",
                                           "t.toml", "/etc");
  EXPECT_EQ(c.output.mode, 0600u);
  EXPECT_EQ(c.input.uri, "replay:/abs/x.log");
  EXPECT_EQ(c.detector.models_dir, "/opt/m");
}

TEST(ConfigTest, UnknownKeyNamesLineAndColumn) {
  const ConfigError e = ExpectError("[input]\nuri = \"replay:x\"\n  retry_s = 3\n");
  EXPECT_EQ(e.line(), 3);
  EXPECT_EQ(e.column(), 3);
  EXPECT_NE(std::string(e.what()).find("test.toml:3:3: unknown key 'input.retry_s'"), std::string::npos) << e.what();
}

TEST(ConfigTest, UnknownTableAndNestedKey) {
  EXPECT_EQ(ExpectError("[inputs]\nuri = \"x\"\n").line(), 1);
  const ConfigError e = ExpectError("[detector.raster]\nresolution = 0.05\nsize = 3\n");
  EXPECT_EQ(e.line(), 3);
  EXPECT_NE(e.reason().find("detector.raster.size"), std::string::npos) << e.what();
}

TEST(ConfigTest, WrongTypeNamesTheValue) {
  const ConfigError e = ExpectError("[detector]\nthreads = \"four\"\n");
  EXPECT_EQ(e.line(), 2);
  EXPECT_EQ(e.column(), 11);
  EXPECT_NE(e.reason().find("expected an integer"), std::string::npos) << e.what();
  EXPECT_NE(ExpectError("[detector]\nracks = \"rack-a\"\n").reason().find("array of strings"), std::string::npos);
  EXPECT_NE(ExpectError("[input]\nexit_on_end = 1\n").reason().find("true or false"), std::string::npos);
  EXPECT_NE(ExpectError("input = 3\n").reason().find("expected a table"), std::string::npos);
}

TEST(ConfigTest, ImpossibleValues) {
  struct Case {
    const char* text;
    const char* reason;
  };
  for (const Case& c : {Case{"[detector]\nthreads = 0\n", "must be in [1, 64]"},
                        Case{"[input]\nreconnect_min_s = -1\n", "must be > 0"},
                        Case{"[input]\nreconnect_min_s = 2\nreconnect_max_s = 1\n", ">= reconnect_min_s"},
                        Case{"[output]\nmode = 660\n", "within 0o777"},
                        Case{"[output]\nmode = \"rw-rw----\"\n", "octal digits"},
                        Case{"[output]\nmode = \"0060\"\n", "owner needs"},
                        Case{"[output]\nsocket = \"\"\n", "must not be empty"},
                        Case{"[output]\nclient_queue = 0\n", "must be in"},
                        Case{"[detector]\nracks = [\"a\", \"a\"]\n", "listed twice"},
                        Case{"[detector]\nracks = [\"a\", \"\"]\n", "empty name"},
                        Case{"[detector]\nthreads = 65\n", "must be in [1, 64], got 65"},
                        Case{"[detector.raster]\nresolution = 0\n", "[0.005, 0.5] m, got 0"},
                        Case{"[mounting]\nyaw = 90\n", "radians"},
                        Case{"[mounting]\nx = nan\n", "finite"},
                        Case{"[log]\nlevel = \"loud\"\n", "expected error, warning"},
                        Case{"[log]\nburst = -1\n", "must be in [0, 1000000]"},
                        Case{"[log]\ninterval_s = 0\n", "must be > 0"}}) {
    const ConfigError e = ExpectError(c.text);
    EXPECT_NE(e.reason().find(c.reason), std::string::npos) << c.text << " -> " << e.what();
    EXPECT_GT(e.line(), 0) << c.text;
  }
}

TEST(ConfigTest, TomlSyntaxErrorHasPosition) {
  const ConfigError e = ExpectError("[input]\nuri = \"unterminated\n");
  EXPECT_EQ(e.line(), 2);
  EXPECT_GT(e.column(), 0);
  EXPECT_EQ(std::string(e.what()).rfind("test.toml:2:", 0), 0u) << e.what();
}

TEST(ConfigTest, ShippedExampleIsValid) {
  const std::string path = std::string(RACKDET_SOURCE_DIR) + "/config/rackdetd.toml";
  DaemonConfig c;
  ASSERT_NO_THROW(c = LoadDaemonConfig(path)) << path;
  EXPECT_FALSE(c.input.uri.empty());
  EXPECT_EQ(c.output.mode, 0660u);
}

TEST(ConfigTest, TheOriginPlacesEachValueForTheChecksAfterParsing) {
  const DaemonConfig c = ParseDaemonConfig(
      "[input]\nuri = \"scip2://x\"\n[detector]\nracks = [\"a\",  \"b\"]\n[detector.raster]\n", "o.toml");
  EXPECT_EQ(c.origin.file, "o.toml");
  const auto at = [&](const std::string& key) {
    const ConfigError e = c.origin.ErrorAt(key, "why");
    return std::string(e.what());
  };
  EXPECT_EQ(at("input.uri"), "o.toml:2:7: why");
  EXPECT_EQ(at("detector.racks[0]"), "o.toml:4:10: why");
  EXPECT_EQ(at("detector.racks[1]"), "o.toml:4:16: why");
  EXPECT_EQ(at("detector.racks"), "o.toml:4:9: why");
  // A key the file does not set: its table, else the file.
  EXPECT_EQ(at("detector.models_dir"), "o.toml:3:1: why");
  EXPECT_EQ(at("detector.raster.resolution"), "o.toml:5:1: why");
  EXPECT_EQ(at("output.group"), "o.toml:0:0: why");
  EXPECT_TRUE(ParseDaemonConfig("", "e.toml").origin.places.empty());
}

TEST(ConfigTest, SensorNoiseIsReadAndChecked) {
  const DaemonConfig c = ParseDaemonConfig("[sensor]\nsigma = 0.02\nsigma_rel = 0\n", "t.toml");
  EXPECT_EQ(c.sensor.sigma, 0.02);
  EXPECT_EQ(c.sensor.sigma_rel, 0.0);
  EXPECT_EQ(ParseDaemonConfig("", "t.toml").sensor.sigma, 0.010);
  EXPECT_EQ(ParseDaemonConfig("", "t.toml").sensor.sigma_rel, 0.002);
  const ConfigError negative = ExpectError("[sensor]\nsigma = -0.01\n");
  EXPECT_EQ(negative.line(), 2);
  EXPECT_NE(negative.reason().find("sensor.sigma: must be >= 0"), std::string::npos)
      << negative.what();
  const ConfigError none = ExpectError("[sensor]\nsigma = 0\nsigma_rel = 0\n");
  EXPECT_NE(none.reason().find("both 0"), std::string::npos) << none.what();
  EXPECT_NE(ExpectError("[sensor]\nsigma_abs = 0.01\n").reason().find("sigma_abs"),
            std::string::npos);
}

TEST(ConfigTest, TrackingIsOffByDefaultAndReadsEveryKey) {
  EXPECT_FALSE(ParseDaemonConfig("", "empty.toml").tracking.enabled);
  EXPECT_TRUE(ParseDaemonConfig("", "empty.toml").tracking == TrackingSection{});
  const DaemonConfig c = ParseDaemonConfig(R"([tracking]
enabled = true
auto_start = false
confirm = 3
reacquire_interval = -1
max_tracks = 2
search_radius = 0.3
search_yaw = 0.2
gate_chi2 = 11.3
gate_xy = 0.12
gate_yaw = 0.1
coast_time = 1.5
coast_distance = 0.8
odom_max_age = 0.1
odom_max_speed = 2
odom_max_yaw_rate = 4.5
odom_sigma_rel = 0.05
odom_sigma_yaw_per_m = 0.03
process_sigma_xy = 0.2
process_sigma_yaw = 0.15
measurement_sigma = 0.02
)",
                                           "t.toml");
  const TrackingConfig& t = c.tracking.config;
  EXPECT_TRUE(c.tracking.enabled);
  EXPECT_FALSE(t.auto_start);
  EXPECT_EQ(t.confirm, 3);
  EXPECT_EQ(t.reacquire_interval, -1.0);
  EXPECT_EQ(t.max_tracks, 2);
  EXPECT_EQ(t.search_radius, 0.3);
  EXPECT_EQ(t.search_yaw, 0.2);
  EXPECT_EQ(t.gate_chi2, 11.3);
  EXPECT_EQ(t.gate_xy, 0.12);
  EXPECT_EQ(t.gate_yaw, 0.1);
  EXPECT_EQ(t.coast_time, 1.5);
  EXPECT_EQ(t.coast_distance, 0.8);
  EXPECT_EQ(t.odom_max_age, 0.1);
  EXPECT_EQ(t.odom_max_speed, 2.0);
  EXPECT_EQ(t.odom_max_yaw_rate, 4.5);
  EXPECT_EQ(t.odom_sigma_rel, 0.05);
  EXPECT_EQ(t.odom_sigma_yaw_per_m, 0.03);
  EXPECT_EQ(t.process_sigma_xy, 0.2);
  EXPECT_EQ(t.process_sigma_yaw, 0.15);
  EXPECT_EQ(t.measurement_sigma, 0.02);
  // Each key alone changes the section (what a reload compares).
  EXPECT_FALSE(c.tracking == TrackingSection{});
  TrackingSection one;
  one.config.odom_max_age = 0.5;
  EXPECT_FALSE(one == TrackingSection{});
  EXPECT_TRUE(ParseDaemonConfig("[tracking]\nodom_max_age = 0.5\n", "t.toml").tracking == one);
}

TEST(ConfigTest, TrackingErrorsNameTheKeyAndItsPlace) {
  struct Case {
    const char* text;
    int line;
    int column;
    const char* reason;
  };
  for (const Case& c :
       {Case{"[tracking]\nenabled = 1\n", 2, 11, "tracking.enabled: expected true or false"},
        Case{"[tracking]\nenabled = true\nconfirm = 0\n", 3, 11,
             "tracking.confirm: must be in [1, 100]"},
        Case{"[tracking]\nmax_tracks = 2.5\n", 2, 14, "tracking.max_tracks: expected an integer"},
        Case{"[tracking]\nodom_max_age = 0\n", 2, 16, "tracking.odom_max_age: must be > 0"},
        Case{"[tracking]\nodom_max_age = \"0.25 s\"\n", 2, 16,
             "tracking.odom_max_age: expected a number"},
        Case{"[tracking]\nsearch_yaw = 4\n", 2, 14, "tracking.search_yaw: must be within (0, pi]"},
        Case{"[tracking]\ngate_yaw = -0.1\n", 2, 12, "tracking.gate_yaw: must be within (0, pi]"},
        Case{"[tracking]\ncoast_time = -1\n", 2, 14, "tracking.coast_time: must be >= 0"},
        Case{"[tracking]\nodom_sigma_rel = -0.1\n", 2, 18, "tracking.odom_sigma_rel: must be >= 0"},
        Case{"[tracking]\nprocess_sigma_xy = 0\n", 2, 20, "tracking.process_sigma_xy: must be > 0"},
        Case{"[tracking]\nmeasurement_sigma = inf\n", 2, 21,
             "tracking.measurement_sigma: must be finite"},
        Case{"[tracking]\nreacquire_interval = nan\n", 2, 22, "must be finite"},
        Case{"[tracking]\nenabled = true\n  odom_timeout = 0.2\n", 3, 3,
             "unknown key 'tracking.odom_timeout'"},
        Case{"tracking = true\n", 1, 12, "expected a table [tracking]"}}) {
    const ConfigError e = ExpectError(c.text);
    EXPECT_EQ(e.line(), c.line) << c.text << " -> " << e.what();
    EXPECT_EQ(e.column(), c.column) << c.text << " -> " << e.what();
    EXPECT_NE(e.reason().find(c.reason), std::string::npos) << c.text << " -> " << e.what();
  }
}

TEST(ConfigTest, MissingFileIsAConfigError) {
  EXPECT_THROW(LoadDaemonConfig("/nonexistent/rackdetd.toml"), ConfigError);
}

// --- The [detector] tables (detector_params.h) ---------------------------------------

using Type = DetectorParam::Type;

std::string ExamplePath() { return std::string(RACKDET_SOURCE_DIR) + "/config/rackdetd.toml"; }

/// The header of a parameter's table: "[detector]", "[detector.leg_fit.solver]".
std::string Header(const DetectorParam& p) {
  return std::string("[detector") + (*p.table ? std::string(".") + p.table : "") + "]\n";
}

/// A valid value other than the default, in the file's unit.
ParamValue OtherValue(const DetectorParam& p) {
  const ParamValue d = GetDetectorParam(p, DetectorConfig{});
  switch (p.type) {
    case Type::kBool:
      return !std::get<bool>(d);
    case Type::kMethod:
      return std::string("f-haar");
    case Type::kInt: {
      const std::int64_t v = std::get<std::int64_t>(d);
      return static_cast<double>(v + 1) <= p.max ? v + 1 : v - 1;
    }
    case Type::kReal: {
      const double v = std::get<double>(d);
      for (const double c : {v * 1.5, v * 0.5, v + 1.0, (p.min + p.max) / 2}) {
        if (c != v && c <= p.max && (c > p.min || (!p.min_open && c == p.min))) return c;
      }
      break;
    }
  }
  ADD_FAILURE() << "no other value for " << p.Name();
  return d;
}

TEST(DetectorTablesTest, EveryKeyIsReadIntoItsField) {
  const DaemonConfig c = ParseDaemonConfig(R"(
[detector]
method = "f-haar-icp"
[detector.raster]
resolution = 0.05
half_extent = 5.0
[detector.matcher]
heading_step_deg = 3.0
alpha = 1.5
beta = 2.0
hit_tolerance_cells = 2
alignment_bonus = 0.25
free_penalty = 0.75
min_hit_fraction = 0.5
include_panels = false
panel_spacing = 0.2
nms_radius_cells = 2
max_candidates = 50
[detector.merge]
radius = 0.4
yaw_tolerance_deg = 10.0
max_rois = 8
[detector.cascade]
cascade_slack = 2.0
roi_attempts = 3
roi_jitter = 0.25
[detector.icp]
crop_margin = 0.2
max_iterations = 40
initial_max_distance = 0.2
final_max_distance = 0.04
gate_shrink = 0.9
sigma_factor = 2.5
translation_tolerance = 2e-4
rotation_tolerance = 3e-4
min_inliers = 7
reject_back_facing = false
facing_max_distance = 0.07
point_to_plane = false
point_to_plane_iterations = 5
max_rotation_step = 0.2
refinement_max_step = 0.03
refinement_max_rotation = 0.02
selection_distance = 0.06
[detector.icp_check]
min_inliers = 4
max_fit_error = 0.012
max_fit_error_per_m = 0.003
max_icp_shift = 0.25
[detector.leg_fit]
enabled = false
max_distance = 0.04
beam_tolerance = -1
rounds = 3
min_points = 8
min_legs = 3
max_shift = 0.05
max_rotation = 0.06
huber = 2.0
round_leg_prior = 0.5
[detector.leg_fit.solver]
max_iterations = 30
step_tolerance = 1e-9
[detector.range_fit]
enabled = false
max_incidence = 1.2
edge_margin = 0.003
gate = 3.5
huber = 1.5
pass_margin = 0.004
max_rounds = 4
max_iterations = 20
step_tolerance = 1e-7
cost_tolerance = 1e-3
min_beams = 8
min_legs = 3
max_shift = 0.03
max_rotation = 0.04
bias_correction = false
[detector.verifier]
enabled = false
reject = false
min_llr = -5
gate = 3.5
outlier = 0.02
dropout = 0.02
no_echo = 0.2
edge = 0.004
touch_clearance = 0.007
free_margin = 0.05
adjacent = 0.1
[detector.legs]
check_legs = false
core_fraction = 0.6
support_distance = 0.05
through_margin = 0.2
min_present = 3
max_unexplained = 1
interior_margin = 0.04
max_interior = -1
silhouette_margin = 0.02
silhouette_span = 0.1
max_width_excess = -1
width_step = 0.04
[detector.duplicates]
duplicate_radius = 0.4
leg_clearance = 0.01
coincident_leg = 0.6
)",
                                           "all.toml");
  const DetectorConfig& d = c.detector.config;
  // Every parameter is set to a value other than its default above.
  EXPECT_EQ(DifferingDetectorParams(d, DetectorConfig{}).size(), DetectorParams().size());
  EXPECT_EQ(d.method, DetectionMethod::kFHaarSingleIcp);
  EXPECT_EQ(d.raster.resolution, 0.05);
  EXPECT_EQ(d.raster.half_extent, 5.0);
  const TemplateMatcherConfig& m = d.matcher;
  EXPECT_EQ(m.heading_step, DegToRad(3.0));
  EXPECT_EQ(m.alpha, 1.5);
  EXPECT_EQ(m.beta, 2.0);
  EXPECT_EQ(m.hit_tolerance_cells, 2);
  EXPECT_EQ(m.alignment_bonus, 0.25);
  EXPECT_EQ(m.free_penalty, 0.75);
  EXPECT_EQ(m.min_hit_fraction, 0.5);
  EXPECT_FALSE(m.include_panels);
  EXPECT_EQ(m.panel_spacing, 0.2);
  EXPECT_EQ(m.nms_radius_cells, 2);
  EXPECT_EQ(m.max_candidates, 50);
  EXPECT_EQ(d.merge.radius, 0.4);
  EXPECT_EQ(d.merge.yaw_tolerance, DegToRad(10.0));
  EXPECT_EQ(d.merge.max_rois, 8);
  EXPECT_EQ(d.cascade_slack, 2.0);
  EXPECT_EQ(d.roi_attempts, 3);
  EXPECT_EQ(d.roi_jitter, 0.25);
  const IcpConfig& icp = d.icp;
  EXPECT_EQ(icp.crop_margin, 0.2);
  EXPECT_EQ(icp.max_iterations, 40);
  EXPECT_EQ(icp.initial_max_distance, 0.2);
  EXPECT_EQ(icp.final_max_distance, 0.04);
  EXPECT_EQ(icp.gate_shrink, 0.9);
  EXPECT_EQ(icp.sigma_factor, 2.5);
  EXPECT_EQ(icp.translation_tolerance, 2e-4);
  EXPECT_EQ(icp.rotation_tolerance, 3e-4);
  EXPECT_EQ(icp.min_inliers, 7);
  EXPECT_FALSE(icp.reject_back_facing);
  EXPECT_EQ(icp.facing_max_distance, 0.07);
  EXPECT_FALSE(icp.point_to_plane);
  EXPECT_EQ(icp.point_to_plane_iterations, 5);
  EXPECT_EQ(icp.max_rotation_step, 0.2);
  EXPECT_EQ(icp.refinement_max_step, 0.03);
  EXPECT_EQ(icp.refinement_max_rotation, 0.02);
  EXPECT_EQ(icp.selection_distance, 0.06);
  EXPECT_EQ(d.min_inliers, 4);
  EXPECT_EQ(d.max_fit_error, 0.012);
  EXPECT_EQ(d.max_fit_error_per_m, 0.003);
  EXPECT_EQ(d.max_icp_shift, 0.25);
  const LegFitConfig& f = d.leg_fit;
  EXPECT_FALSE(f.enabled);
  EXPECT_EQ(f.max_distance, 0.04);
  EXPECT_EQ(f.beam_tolerance, -1.0);
  EXPECT_EQ(f.rounds, 3);
  EXPECT_EQ(f.min_points, 8);
  EXPECT_EQ(f.min_legs, 3);
  EXPECT_EQ(f.max_shift, 0.05);
  EXPECT_EQ(f.max_rotation, 0.06);
  EXPECT_EQ(f.huber, 2.0);
  EXPECT_EQ(f.round_leg_prior, 0.5);
  EXPECT_EQ(f.solver.max_iterations, 30);
  EXPECT_EQ(f.solver.step_tolerance, 1e-9);
  const LegCheckConfig& l = d.legs;
  EXPECT_FALSE(d.check_legs);
  EXPECT_EQ(l.core_fraction, 0.6);
  EXPECT_EQ(l.support_distance, 0.05);
  EXPECT_EQ(l.through_margin, 0.2);
  EXPECT_EQ(l.min_present, 3);
  EXPECT_EQ(l.max_unexplained, 1);
  EXPECT_EQ(l.interior_margin, 0.04);
  EXPECT_EQ(l.max_interior, -1);
  EXPECT_EQ(l.silhouette_margin, 0.02);
  EXPECT_EQ(l.silhouette_span, 0.1);
  EXPECT_EQ(l.max_width_excess, -1.0);
  EXPECT_EQ(l.width_step, 0.04);
  EXPECT_EQ(d.duplicate_radius, 0.4);
  EXPECT_EQ(d.leg_clearance, 0.01);
  EXPECT_EQ(d.coincident_leg, 0.6);
}

TEST(DetectorTablesTest, EachStageTableRoundTripsAndSetsOnlyItsOwnFields) {
  std::map<std::string, std::vector<const DetectorParam*>> tables;
  for (const DetectorParam& p : DetectorParams()) tables[p.table].push_back(&p);
  EXPECT_EQ(tables.size(), 13u);  // [detector] and its twelve stage tables
  for (const auto& [table, params] : tables) {
    std::string text = Header(*params.front());
    std::vector<std::string> names;
    for (const DetectorParam* p : params) {
      text += std::string(p->key) + " = " + FormatParamValue(OtherValue(*p)) + "\n";
      names.push_back(p->Name());
    }
    const DetectorConfig c = ParseDaemonConfig(text, "t.toml").detector.config;
    EXPECT_EQ(DifferingDetectorParams(c, DetectorConfig{}), names) << text;
    for (const DetectorParam* p : params) {
      const ParamValue written = OtherValue(*p), read = GetDetectorParam(*p, c);
      if (p->degrees) {
        EXPECT_NEAR(std::get<double>(read), std::get<double>(written), 1e-12) << p->Name();
      } else {
        EXPECT_EQ(FormatParamValue(read), FormatParamValue(written)) << p->Name();
      }
    }
  }
}

TEST(DetectorTablesTest, OutOfRangeOrWrongTypeFailsAtTheValue) {
  for (const DetectorParam& p : DetectorParams()) {
    std::vector<ParamValue> bad;
    if (p.type == Type::kInt) {
      bad = {static_cast<std::int64_t>(p.min) - (p.min_open ? 0 : 1),
             static_cast<std::int64_t>(p.max) + 1, 1.5, std::string("1")};
    } else if (p.type == Type::kReal) {
      bad = {p.min_open ? p.min : p.min - 1, p.max + 1, true};
    } else {
      bad = {std::int64_t{1}};
      if (p.type == Type::kMethod) bad.push_back(std::string("fast"));
    }
    for (const ParamValue& v : bad) {
      const std::string text = Header(p) + p.key + " = " + FormatParamValue(v) + "\n";
      const ConfigError e = ExpectError(text);
      EXPECT_EQ(e.line(), 2) << text;
      EXPECT_EQ(e.column(), static_cast<int>(std::string(p.key).size()) + 4) << text;
      // The reason is SetDetectorParam's, which the command line's flags get too.
      DetectorConfig scratch;
      const std::string why = SetDetectorParam(p, v, &scratch);
      EXPECT_FALSE(why.empty()) << text;
      EXPECT_EQ(e.reason(), p.Name() + ": " + why) << text;
      EXPECT_EQ(DifferingDetectorParams(scratch, DetectorConfig{}), std::vector<std::string>{});
    }
  }
  EXPECT_EQ(ExpectError("[detector.raster]\nresolution = 0.001\n").reason(),
            "detector.raster.resolution: must be in [0.005, 0.5] m, got 0.001");
  EXPECT_EQ(ExpectError("[detector.icp]\nmax_iterations = 2.5\n").reason(),
            "detector.icp.max_iterations: expected an integer");
  EXPECT_EQ(ExpectError("[detector.matcher]\nheading_step_deg = inf\n").reason(),
            "detector.matcher.heading_step_deg: must be finite");
}

TEST(DetectorTablesTest, UnknownKeyInAnyStageTable) {
  std::set<std::string> tables;
  for (const DetectorParam& p : DetectorParams()) tables.insert(p.table);
  for (const std::string& table : tables) {
    const std::string name = table.empty() ? "detector" : "detector." + table;
    const ConfigError e = ExpectError("[" + name + "]\n\n  bogus = 1\n");
    EXPECT_EQ(e.line(), 3) << name;
    EXPECT_EQ(e.column(), 3) << name;
    EXPECT_EQ(e.reason(), "unknown key '" + name + ".bogus'");
  }
  EXPECT_NE(ExpectError("[detector.lidar]\nx = 1\n").reason().find("'detector.lidar'"),
            std::string::npos);
  EXPECT_NE(ExpectError("[detector]\nraster = 1\n").reason().find("expected a table"),
            std::string::npos);
}

TEST(DetectorTablesTest, ConstraintsBetweenParametersFailAtAKeyTheFileSets) {
  EXPECT_FALSE(CheckDetectorConfig(DetectorConfig{}));
  const ConfigError bonus = ExpectError("[detector.matcher]\nalignment_bonus = 1.0\n");
  EXPECT_EQ(bonus.line(), 2);
  EXPECT_EQ(bonus.column(), 19);
  EXPECT_NE(bonus.reason().find("must be below detector.matcher.beta (1)"), std::string::npos)
      << bonus.what();
  EXPECT_EQ(ExpectError("[detector.matcher]\n\nbeta = 0.5\n").line(), 3);
  EXPECT_NE(ExpectError("[detector.icp]\nfinal_max_distance = 0.2\n")
                .reason()
                .find("must not exceed detector.icp.initial_max_distance"),
            std::string::npos);
  const ConfigError cells = ExpectError("[detector.raster]\nhalf_extent = 30\nresolution = 0.01\n");
  EXPECT_EQ(cells.line(), 3);
  EXPECT_NE(cells.reason().find("6000 cells across"), std::string::npos) << cells.what();
  // The default beta allows an alignment bonus just below it.
  EXPECT_NO_THROW(ParseDaemonConfig("[detector.matcher]\nalignment_bonus = 0.99\n", "t.toml"));
}

// [sensor]'s noise model is the range fit's: one model for the detector's weights and
// covariance and for eval's bound; a change of it is a change of the detector section.
TEST(DetectorTablesTest, SensorNoiseIsTheRangeFitsNoise) {
  const DaemonConfig c = ParseDaemonConfig("[sensor]\nsigma = 0.02\nsigma_rel = 0.001\n", "s.toml");
  EXPECT_EQ(c.detector.config.range_fit.noise.sigma, 0.02);
  EXPECT_EQ(c.detector.config.range_fit.noise.sigma_rel, 0.001);
  const DaemonConfig plain = ParseDaemonConfig("", "empty.toml");
  EXPECT_EQ(plain.detector.config.range_fit.noise.sigma, SensorNoiseConfig{}.sigma);
  EXPECT_NE(c.detector, plain.detector);
}

TEST(DetectorTablesTest, EmptyConfigurationIsTheExample) {
  std::set<std::string> keys;
  const DaemonConfig example = LoadDaemonConfig(ExamplePath(), &keys);
  const DaemonConfig empty = ParseDaemonConfig("", "empty.toml");
  // The example lists every key.
  for (const DetectorParam& p : DetectorParams()) EXPECT_TRUE(keys.count(p.Name())) << p.Name();
  for (const char* key : {"input.uri",
                          "input.reconnect_min_s",
                          "input.reconnect_max_s",
                          "input.stale_timeout_s",
                          "input.connect_timeout_s",
                          "input.exit_on_end",
                          "output.socket",
                          "output.mode",
                          "output.group",
                          "output.client_queue",
                          "output.max_clients",
                          "output.max_request_bytes",
                          "output.status_interval_s",
                          "detector.models_dir",
                          "detector.racks",
                          "detector.threads",
                          "mounting.x",
                          "mounting.y",
                          "mounting.yaw",
                          "tracking.enabled",
                          "tracking.auto_start",
                          "tracking.confirm",
                          "tracking.reacquire_interval",
                          "tracking.max_tracks",
                          "tracking.search_radius",
                          "tracking.search_yaw",
                          "tracking.gate_chi2",
                          "tracking.gate_xy",
                          "tracking.gate_yaw",
                          "tracking.coast_time",
                          "tracking.coast_distance",
                          "tracking.odom_max_age",
                          "tracking.odom_max_speed",
                          "tracking.odom_max_yaw_rate",
                          "tracking.odom_sigma_rel",
                          "tracking.odom_sigma_yaw_per_m",
                          "tracking.process_sigma_xy",
                          "tracking.process_sigma_yaw",
                          "tracking.measurement_sigma",
                          "sensor.sigma",
                          "sensor.sigma_rel",
                          "log.level",
                          "log.burst",
                          "log.interval_s"}) {
    EXPECT_TRUE(keys.count(key)) << key;
  }
  // The two keys it sets to run the demo from the source tree (explained at its top).
  EXPECT_EQ(empty.input.uri, "");
  EXPECT_EQ(example.input.uri,
            "replay:" + std::string(RACKDET_SOURCE_DIR) +
                "/config/../data/scans/dock-approach-rack-a-ust10lx.log.gz?loop=1");
  EXPECT_EQ(empty.detector.models_dir, "models");
  EXPECT_EQ(example.detector.models_dir, std::string(RACKDET_SOURCE_DIR) + "/config/../models");
  // Every other value is the default.
  EXPECT_EQ(DifferingDetectorParams(example.detector.config, empty.detector.config),
            std::vector<std::string>{});
  EXPECT_EQ(example.detector.racks, empty.detector.racks);
  EXPECT_EQ(example.detector.threads, empty.detector.threads);
  const SensorInputOptions &a = example.input.options, &b = empty.input.options;
  EXPECT_EQ(a.reconnect_min_s, b.reconnect_min_s);
  EXPECT_EQ(a.reconnect_max_s, b.reconnect_max_s);
  EXPECT_EQ(a.stale_timeout_s, b.stale_timeout_s);
  EXPECT_EQ(a.connect_timeout_s, b.connect_timeout_s);
  EXPECT_EQ(example.input.exit_on_end, empty.input.exit_on_end);
  const OutputConfig &o = example.output, &p = empty.output;
  EXPECT_EQ(o.socket, p.socket);
  EXPECT_EQ(o.mode, p.mode);
  EXPECT_EQ(o.group, p.group);
  EXPECT_EQ(o.client_queue, p.client_queue);
  EXPECT_EQ(o.max_clients, p.max_clients);
  EXPECT_EQ(o.max_request_bytes, p.max_request_bytes);
  EXPECT_EQ(o.status_interval_s, p.status_interval_s);
  EXPECT_EQ(example.mounting.T_base_sensor.x, empty.mounting.T_base_sensor.x);
  EXPECT_EQ(example.mounting.T_base_sensor.y, empty.mounting.T_base_sensor.y);
  EXPECT_EQ(example.mounting.T_base_sensor.yaw, empty.mounting.T_base_sensor.yaw);
  EXPECT_TRUE(example.tracking == empty.tracking);
  EXPECT_EQ(example.sensor.sigma, empty.sensor.sigma);
  EXPECT_EQ(example.sensor.sigma_rel, empty.sensor.sigma_rel);
  EXPECT_EQ(example.log.level, empty.log.level);
  EXPECT_EQ(example.log.burst, empty.log.burst);
  EXPECT_EQ(example.log.interval_s, empty.log.interval_s);
  // A minimal file with just those two keys is the same detector section as the example.
  const DaemonConfig minimal = ParseDaemonConfig(
      "[input]\nuri = \"replay:../data/scans/dock-approach-rack-a-ust10lx.log.gz?loop=1\"\n"
      "[detector]\nmodels_dir = \"../models\"\n",
      "minimal.toml", std::string(RACKDET_SOURCE_DIR) + "/config");
  EXPECT_EQ(minimal.input.uri, example.input.uri);
  EXPECT_TRUE(minimal.detector == example.detector);
  DaemonConfig changed = minimal;
  changed.detector.config.icp.max_iterations += 1;
  EXPECT_FALSE(changed.detector == example.detector);
}

// --- The command line's detector options go through the same checks ------------------

/// The reason after "name: " in "name: reason" (a ConfigError's reason, a UsageError).
std::string AfterName(const std::string& message) {
  const auto colon = message.find(": ");
  return colon == std::string::npos ? message : message.substr(colon + 2);
}

std::string UsageErrorOf(const cli::DetectorFlags& flags) {
  try {
    cli::MakeDetectorSetup(flags);
  } catch (const cli::UsageError& e) {
    return e.what();
  }
  ADD_FAILURE() << "flags accepted";
  return "";
}

std::string WriteTempFile(const std::string& name, const std::string& text) {
  const std::string path = ::testing::TempDir() + "/" + name;
  std::ofstream(path) << text;
  return path;
}

TEST(DetectorFlagsTest, FlagsAndFileHaveTheSameLimits) {
  struct Case {
    cli::DetectorFlags flags;
    const char* flag;
    const char* toml;
  };
  std::vector<Case> cases(8);
  cases[0].flags.resolution = 0.001, cases[0].flag = "--resolution";
  cases[0].toml = "[detector.raster]\nresolution = 0.001\n";
  cases[1].flags.resolution = 0.6, cases[1].flag = "--resolution";
  cases[1].toml = "[detector.raster]\nresolution = 0.6\n";
  cases[2].flags.heading_step_deg = 45, cases[2].flag = "--heading-step-deg";
  cases[2].toml = "[detector.matcher]\nheading_step_deg = 45\n";
  cases[3].flags.heading_step_deg = 0.05, cases[3].flag = "--heading-step-deg";
  cases[3].toml = "[detector.matcher]\nheading_step_deg = 0.05\n";
  cases[4].flags.method = "fast", cases[4].flag = "--method";
  cases[4].toml = "[detector]\nmethod = \"fast\"\n";
  cases[5].flags.threads = 0, cases[5].flag = "--threads";
  cases[5].toml = "[detector]\nthreads = 0\n";
  cases[6].flags.threads = 65, cases[6].flag = "--threads";
  cases[6].toml = "[detector]\nthreads = 65\n";
  cases[7].flags.racks = "rack-a,rack-a", cases[7].flag = "--racks";
  cases[7].toml = "[detector]\nracks = [\"rack-a\", \"rack-a\"]\n";
  for (const Case& c : cases) {
    const std::string from_flag = UsageErrorOf(c.flags);
    const ConfigError from_file = ExpectError(c.toml);
    EXPECT_EQ(from_flag.rfind(std::string(c.flag) + ": ", 0), 0u) << from_flag;
    EXPECT_EQ(AfterName(from_flag), AfterName(from_file.reason())) << c.toml;
  }
}

TEST(DetectorFlagsTest, FileThenFlags) {
  // Nothing given: the CLI's own defaults (the installed or checked-out models, one thread).
  const cli::DetectorSetup none = cli::MakeDetectorSetup({});
  EXPECT_EQ(none.models_dir, cli::DefaultModelsDir());
  EXPECT_EQ(none.threads, 1);
  EXPECT_EQ(DifferingDetectorParams(none.config, DetectorConfig{}), std::vector<std::string>{});

  cli::DetectorFlags flags;
  flags.config = WriteTempFile("flags.toml",
                               "[detector]\nthreads = 3\nmethod = \"f-haar\"\n"
                               "[detector.raster]\nhalf_extent = 30\n"
                               "[detector.icp]\nmax_iterations = 7\n");
  const cli::DetectorSetup file = cli::MakeDetectorSetup(flags);
  EXPECT_EQ(file.models_dir, cli::DefaultModelsDir());  // the file does not set it
  EXPECT_TRUE(file.racks.empty());
  EXPECT_EQ(file.threads, 3);
  EXPECT_EQ(file.config.method, DetectionMethod::kFHaar);
  EXPECT_EQ(file.config.raster.half_extent, 30.0);
  EXPECT_EQ(file.config.icp.max_iterations, 7);

  flags.models = "/m";
  flags.racks = "rack-b,,rack-a";
  flags.threads = 2;
  flags.method = "proposed";
  flags.heading_step_deg = 3;
  const cli::DetectorSetup both = cli::MakeDetectorSetup(flags);
  EXPECT_EQ(both.models_dir, "/m");
  EXPECT_EQ(both.racks, (std::vector<std::string>{"rack-b", "rack-a"}));
  EXPECT_EQ(both.threads, 2);
  EXPECT_EQ(both.config.method, DetectionMethod::kProposed);
  EXPECT_EQ(both.config.matcher.heading_step, DegToRad(3.0));
  EXPECT_EQ(both.config.icp.max_iterations, 7);

  // A flag that breaks a constraint with the file's values is named.
  flags.resolution = 0.01;
  const std::string e = UsageErrorOf(flags);
  EXPECT_EQ(e.rfind("--resolution: the raster would be 6000 cells across", 0), 0u) << e;

  // The file's own errors are ConfigErrors at its line and column.
  cli::DetectorFlags bad;
  bad.config = WriteTempFile("bad.toml", "[detector.legs]\nmin_present = -1\n");
  try {
    cli::MakeDetectorSetup(bad);
    ADD_FAILURE() << "accepted";
  } catch (const ConfigError& err) {
    EXPECT_EQ(std::string(err.what()),
              *bad.config + ":2:15: detector.legs.min_present: must be in [0, 100], got -1");
  }
}

}  // namespace
}  // namespace rackdet
