// rackdet simulate: a scenario's simulated scans, with ground truth, into a scan log. The
// same arguments give the same file byte for byte.
#include <cmath>
#include <memory>
#include <optional>
#include <ostream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "cli/commands.h"
#include "cli/options.h"
#include "cli/paths.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/sim/simulator.h"

namespace rackdet::cli {

namespace {

/// The sensor preset or custom:... description, checked by ParseSensor.
CLI::Validator SensorValidator() {
  return CLI::Validator(
      [](std::string& text) {
        try {
          ParseSensor(text);
          return std::string();
        } catch (const std::invalid_argument& e) {
          return std::string(e.what());
        }
      },
      "");
}

struct SimulateOptions {
  std::string scenario;
  std::string out_path;
  std::string sensor = "tim571";
  std::uint64_t seed = 1;
  std::optional<long> scans;            ///< none: 300, docking-run DockingRunScans
  std::optional<std::string> mounting;  ///< none: 0,0,0, docking-run 0.25,0,0
  std::string rack = "rack-a";
  std::optional<std::string> models;  ///< none: DefaultModelsDir()
  NoiseModel noise;                   ///< angle_jitter is angle_jitter_deg's
  double angle_jitter_deg = RadToDeg(NoiseModel{}.angle_jitter);
  bool no_noise = false;
};

void AddOptions(CLI::App& app, SimulateOptions* o) {
  app.footer(
      "Simulates a 2-D LiDAR in a scenario and writes a scan log with truth lines (gzip when\n"
      "FILE ends in .gz). The same arguments give the same file byte for byte.");
  app.add_option("--scenario", o->scenario, "the scene and the sensor's path through it")
      ->required()
      ->type_name("NAME")
      ->check(CLI::IsMember(ScenarioNames()));
  app.add_option("--out", o->out_path, "the scan log to write")->required()->type_name("FILE");
  app.add_option("--sensor", o->sensor,
                 "tim571 | ust10lx | r2000 | custom:<fov_deg>,<step_deg>,<beams>,<range_min_m>,"
                 "<range_max_m>,<hz>")
      ->type_name("NAME")
      ->capture_default_str()
      ->check(SensorValidator());
  AddNumber(app, "--seed", &o->seed, "random seed");
  AddNumber(app, "--scans", &o->scans,
            "number of scans (default 300; docking-run: until it has stood 3 s at the lift "
            "pose)")
      ->type_name("K")
      ->check(InRange(1, 1000000));
  app.add_option("--mounting", o->mounting,
                 "the sensor's pose on the robot base, T_base_sensor [m, m, rad] (default "
                 "0,0,0; docking-run: 0.25,0,0, the base's front)")
      ->type_name("X,Y,YAW")
      ->check(CLI::Validator(
          [](std::string& text) {
            Pose2 unused;
            return ParseMounting(text, &unused);
          },
          ""));
  app.add_option("--rack", o->rack,
                 "the target rack type for dock-approach / under-rack / docking-run / forest")
      ->type_name("NAME")
      ->capture_default_str();
  app.add_option("--models", o->models, kModelsDirHelp)->type_name("DIR");

  const std::string noise = "Noise";
  app.add_flag("--no-noise", o->no_noise, "exact ranges (overrides the options below)")
      ->group(noise);
  const auto add = [&](const char* name, double* value, const char* metavar, double max,
                       const char* help) {
    AddNumber(app, name, value, help)->type_name(metavar)->check(InRange(0.0, max))->group(noise);
  };
  add("--noise-sigma", &o->noise.range_sigma, "M", 10.0, "constant Gaussian range sigma [m]");
  add("--noise-prop", &o->noise.range_sigma_proportional, "F", 1.0,
      "extra sigma per metre of range [-]");
  add("--dropout", &o->noise.dropout_probability, "P", 1.0, "probability of a lost beam");
  add("--spurious", &o->noise.spurious_probability, "P", 1.0,
      "probability of a spurious short return");
  add("--mixed-pixels", &o->noise.mixed_pixel_probability, "P", 1.0,
      "probability of a mixed pixel at a depth edge");
  add("--angle-jitter-deg", &o->angle_jitter_deg, "D", 10.0,
      "sigma of each beam's direction [deg]");
  add("--range-resolution", &o->noise.range_resolution, "M", 1.0, "range step [m], 0: exact");
}

std::string Join(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

int Simulate(const SimulateOptions& o, const Args& argv, std::ostream& out, std::ostream& err) {
  if (o.out_path.empty()) throw UsageError("--out FILE is required");
  ScenarioConfig config;
  config.scenario = o.scenario;
  config.sensor = ParseSensor(o.sensor);
  config.seed = o.seed;
  config.target_rack = o.rack;
  const bool docking_run = config.scenario == "docking-run";
  config.T_base_sensor = docking_run ? Pose2(0.25, 0.0, 0.0) : Pose2();
  if (o.mounting) ParseMounting(*o.mounting, &config.T_base_sensor);  // checked at parsing

  NoiseModel& noise = config.noise;
  noise = o.noise;
  noise.angle_jitter = DegToRad(o.angle_jitter_deg);
  if (o.no_noise) noise = NoiseModel::None();

  const std::string models_dir = o.models.value_or(DefaultModelsDir());
  config.racks = LoadRackModelsDir(models_dir);  // throws with the file and line
  if (config.racks.empty()) {
    err << "rackdet simulate: no *.rack models in " << models_dir << "\n";
    return 1;
  }
  std::vector<std::string> rack_names;
  for (const auto& r : config.racks) rack_names.push_back(r.name);
  if (!FindRackModel(config.racks, config.target_rack)) {
    throw UsageError("--rack: no rack '" + config.target_rack + "' in " + models_dir + " (" +
                     Join(rack_names) + ")");
  }
  config.scans = static_cast<int>(o.scans.value_or(300));
  if (docking_run && !o.scans) config.scans = DockingRunScans(config);
  const Pose2& mounting = config.T_base_sensor;
  const bool mounted = mounting.x != 0.0 || mounting.y != 0.0 || mounting.yaw != 0.0;

  // A `mounting` line only when there is one: the other scenarios' logs stay as they were.
  std::optional<ScanLogWriter> writer_storage;
  if (mounted) {
    writer_storage.emplace(o.out_path, config.sensor, mounting);
  } else {
    writer_storage.emplace(o.out_path, config.sensor);
  }
  ScanLogWriter& writer = *writer_storage;
  // The command line without the output name, so that the same settings give the same
  // bytes wherever the file is written.
  std::string command = "rackdet simulate";
  for (std::size_t i = 0; i < argv.size(); ++i) {
    if (argv[i] == "--out") {
      ++i;
      continue;
    }
    if (argv[i].compare(0, 6, "--out=") == 0) continue;
    command += " " + argv[i];
  }
  writer.WriteComment(command);
  {
    // `rackdet eval` reads the noise from this line ("noise sigma A m + B * range",
    // SimulatorNoise in evaluation.h) for the Cramér-Rao bound: keep its form.
    std::ostringstream os;
    os << "scenario " << config.scenario << ", sensor " << config.sensor.name << ", target "
       << config.target_rack << ", racks " << Join(rack_names) << ", seed " << config.seed << ", "
       << config.scans << " scans; noise sigma " << noise.range_sigma << " m + "
       << noise.range_sigma_proportional << " * range, dropout " << noise.dropout_probability
       << ", spurious " << noise.spurious_probability << ", mixed pixels "
       << noise.mixed_pixel_probability << ", angle jitter " << noise.angle_jitter
       << " rad, resolution " << noise.range_resolution << " m";
    writer.WriteComment(os.str());
    writer.WriteComment("truth: every rack whose centre is within range_max; T_sensor_rack");
    if (mounted) {
      std::ostringstream m;
      m << "mounting (T_base_sensor) " << mounting.x << " " << mounting.y << " " << mounting.yaw;
      writer.WriteComment(m.str());
    }
  }
  std::size_t scans_written = 0, truth_lines = 0, with_truth = 0, odom_samples = 0;
  SimulateScenario(config, [&](SimFrame&& f) {
    for (const OdomSample& sample : f.odom) writer.WriteOdometry(sample);  // before its scan
    odom_samples += f.odom.size();
    writer.Write(f.scan, f.truth);
    ++scans_written;
    truth_lines += f.truth.size();
    with_truth += f.truth.empty() ? 0 : 1;
  });
  writer.Close();
  out << "rackdet simulate: " << scans_written << " scans of " << config.scenario << " ("
      << config.sensor.name << ", seed " << config.seed << ") to " << o.out_path << ", "
      << truth_lines << " truth lines in " << with_truth << " scans";
  if (odom_samples > 0) {
    out << ", " << odom_samples << " odometry samples";
  }
  out << "\n";
  return 0;
}

}  // namespace

Run AddSimulate(CLI::App& app) {
  auto o = std::make_shared<SimulateOptions>();
  AddOptions(app, o.get());
  return [o](const Args& args, std::ostream& out, std::ostream& err) {
    return Simulate(*o, args, out, err);
  };
}

}  // namespace rackdet::cli
