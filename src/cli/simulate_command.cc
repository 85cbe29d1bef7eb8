// rackdet simulate: a scenario's simulated scans, with ground truth, into a scan log. The
// same arguments give the same file byte for byte.
#include <cstdlib>
#include <ostream>
#include <sstream>
#include <stdexcept>

#include "cli/args.h"
#include "cli/commands.h"
#include "cli/paths.h"
#include "rackdet/formats/model_io.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/sim/simulator.h"

namespace rackdet::cli {

namespace {

constexpr const char* kUsage =
    "usage: rackdet simulate --scenario NAME --out FILE [--sensor NAME] [--seed N] [--scans K]\n"
    "                        [--rack NAME] [--models DIR] [noise options]\n"
    "Simulates a 2-D LiDAR in a scenario and writes a scan log with truth lines (gzip when\n"
    "FILE ends in .gz). The same arguments give the same file byte for byte.\n"
    "\n"
    "  --scenario NAME   dock-approach | under-rack | aisle | clutter-negative\n"
    "  --sensor NAME     tim571 (default) | ust10lx | r2000 |\n"
    "                    custom:<fov_deg>,<step_deg>,<beams>,<range_min_m>,<range_max_m>,<hz>\n"
    "  --seed N          random seed (default 1)\n"
    "  --scans K         number of scans (default 300)\n"
    "  --rack NAME       the target rack type for dock-approach / under-rack (default rack-a)\n"
    "  --models DIR      rack models directory (default: the source tree's models/)\n"
    "noise options:\n"
    "  --no-noise               exact ranges (overrides the options below)\n"
    "  --noise-sigma M          constant Gaussian range sigma [m] (default 0.010)\n"
    "  --noise-prop F           extra sigma per metre of range (default 0.002 = 0.2 %)\n"
    "  --dropout P              probability of a lost beam (default 0.003)\n"
    "  --spurious P             probability of a spurious short return (default 0.001)\n"
    "  --mixed-pixels P         probability of a mixed pixel at a depth edge (default 0.3)\n"
    "  --angle-jitter-deg D     sigma of each beam's direction [deg] (default 0.0115)\n"
    "  --range-resolution M     range step [m] (default 0.001; 0 = exact)\n";

std::uint64_t ParseSeed(const std::string& text) {
  char* end = nullptr;
  const unsigned long long v = std::strtoull(text.c_str(), &end, 10);
  if (text.empty() || text[0] == '-' || *end != '\0') {
    throw UsageError("--seed expects a non-negative integer, got '" + text + "'");
  }
  return static_cast<std::uint64_t>(v);
}

double NonNegative(const ArgParser& args, const std::string& name, double fallback, double max) {
  const double v = args.GetDouble(name, fallback);
  if (!(v >= 0.0 && v <= max)) {
    std::ostringstream os;
    os << "--" << name << " must be in [0, " << max << "], got " << v;
    throw UsageError(os.str());
  }
  return v;
}

std::string Join(const std::vector<std::string>& names) {
  std::string s;
  for (const auto& n : names) s += (s.empty() ? "" : ", ") + n;
  return s;
}

}  // namespace

int RunSimulate(const Args& argv, std::ostream& out, std::ostream& err) {
  ArgParser args(
      {"scenario", "sensor", "seed", "scans", "out", "rack", "models", "noise-sigma", "noise-prop",
       "dropout", "spurious", "mixed-pixels", "angle-jitter-deg", "range-resolution"},
      {"no-noise", "help"});
  args.Parse(argv);
  if (args.Has("help")) {
    out << kUsage;
    return 0;
  }
  if (!args.positional().empty())
    throw UsageError("unexpected argument '" + args.positional()[0] + "'");
  const auto scenario = args.Get("scenario");
  if (!scenario) throw UsageError("--scenario is required (" + Join(ScenarioNames()) + ")");
  bool known = false;
  for (const auto& n : ScenarioNames()) known = known || n == *scenario;
  if (!known)
    throw UsageError("unknown scenario '" + *scenario + "' (" + Join(ScenarioNames()) + ")");
  const auto out_path = args.Get("out");
  if (!out_path || out_path->empty()) throw UsageError("--out FILE is required");

  ScenarioConfig config;
  config.scenario = *scenario;
  try {
    config.sensor = ParseSensor(args.Get("sensor", "tim571"));
  } catch (const std::invalid_argument& e) {
    throw UsageError(std::string("--sensor: ") + e.what());
  }
  config.seed = ParseSeed(args.Get("seed", "1"));
  const long scans = args.GetInt("scans", 300);
  if (scans < 1 || scans > 1000000) throw UsageError("--scans must be in [1, 1000000]");
  config.scans = static_cast<int>(scans);
  config.target_rack = args.Get("rack", "rack-a");

  NoiseModel& noise = config.noise;
  noise.range_sigma = NonNegative(args, "noise-sigma", noise.range_sigma, 10.0);
  noise.range_sigma_proportional =
      NonNegative(args, "noise-prop", noise.range_sigma_proportional, 1.0);
  noise.dropout_probability = NonNegative(args, "dropout", noise.dropout_probability, 1.0);
  noise.spurious_probability = NonNegative(args, "spurious", noise.spurious_probability, 1.0);
  noise.mixed_pixel_probability =
      NonNegative(args, "mixed-pixels", noise.mixed_pixel_probability, 1.0);
  noise.angle_jitter =
      DegToRad(NonNegative(args, "angle-jitter-deg", RadToDeg(noise.angle_jitter), 10.0));
  noise.range_resolution = NonNegative(args, "range-resolution", noise.range_resolution, 1.0);
  if (args.Has("no-noise")) noise = NoiseModel::None();

  const std::string models_dir = args.Get("models", DefaultModelsDir());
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

  ScanLogWriter writer(*out_path, config.sensor);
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
  }
  std::size_t scans_written = 0, truth_lines = 0, with_truth = 0;
  SimulateScenario(config, [&](SimFrame&& f) {
    writer.Write(f.scan, f.truth);
    ++scans_written;
    truth_lines += f.truth.size();
    with_truth += f.truth.empty() ? 0 : 1;
  });
  writer.Close();
  out << "rackdet simulate: " << scans_written << " scans of " << config.scenario << " ("
      << config.sensor.name << ", seed " << config.seed << ") to " << *out_path << ", "
      << truth_lines << " truth lines in " << with_truth << " scans\n";
  return 0;
}

}  // namespace rackdet::cli
