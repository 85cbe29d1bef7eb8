// rackdet bench LOG... : the paper's Table I on our data in one run. The four methods run
// on the same scans, each in a child process of its own so that its peak memory is its own:
// scans/s, CPU % at the sensor's scan rate, peak memory, pose RMSE, recall, false detections,
// and the mean cost of every stage.
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <memory>
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include "cli/commands.h"
#include "cli/detector_options.h"
#include "cli/evaluation.h"
#include "rackdet/core/thread_pool.h"
#include "rackdet/formats/scan_log.h"

namespace rackdet::cli {

namespace {

struct BenchOptions {
  std::vector<std::string> logs;
  std::string methods = "haar,f-haar,f-haar-icp,proposed";
  long max_scans = 0;    ///< per log; 0: all
  long haar_scans = 20;  ///< per log, for the Traditional Haar row
  long repeat = 1;
  DetectorFlags detector;
};

void AddOptions(CLI::App& app, BenchOptions* o) {
  app.footer("Runs each method over the same scans in its own child process and prints Table I.");
  app.add_option("LOG", o->logs, "the recordings, with truth lines")->required();
  app.add_option("--methods", o->methods, "comma-separated methods, in the table's order")
      ->type_name("LIST")
      ->capture_default_str();
  AddNumber(app, "--max-scans", &o->max_scans, "only the first N scans of each log, 0: all")
      ->type_name("N");
  AddNumber(app, "--haar-scans", &o->haar_scans,
            "the (slow) Traditional Haar row on the first N scans of each log only")
      ->type_name("N");
  AddNumber(app, "--repeat", &o->repeat,
            "run each method (but Traditional Haar) over the logs N times")
      ->type_name("N")
      ->check(AtLeast(1));
  AddDetectorOptions(app, &o->detector);
}

struct MethodFigures {
  double scans = 0, wall_s = 0, cpu_s = 0;
  double cpu_percent = NAN;  ///< mean over scans of CPU time / the scan's sensor period
  double rmse_x = NAN, rmse_y = NAN, rmse_yaw = NAN, recall = NAN;
  double false_per_1000 = NAN;
  double raster_ms = 0, match_ms = 0, merge_ms = 0, cascade_ms = 0, icp_ms = 0;
  long peak_kb = 0;
};

double ProcessCpuSeconds() {
  timespec ts{};
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &ts);
  return double(ts.tv_sec) + 1e-9 * double(ts.tv_nsec);
}

// Runs one method over the logs (in the child) and returns its figures.
MethodFigures RunMethod(const DetectorSetup& base, DetectionMethod method, const std::vector<std::string>& logs,
                        long max_scans, int repeat) {
  DetectorSetup setup = base;
  setup.config.method = method;
  const auto detector = MakeDetector(setup);
  ThreadPool pool(setup.threads);
  // Scans are read as they are used, so the peak memory is the detector's and the reader's,
  // not that of a preloaded data set; only the Detect() calls are timed.
  MethodFigures f;
  Evaluation eval(detector->models(), MatchConfig{}, /*oracle=*/false);
  double cpu_share = 0.0;  // sum over scans of CPU time / that sensor's scan period
  long count = 0;
  DetectionResult result;  // reused, as the daemon does: steady-state Detect allocates nothing
  for (int r = 0; r < repeat; ++r) {
    for (const std::string& path : logs) {
      const auto source = OpenAnyScanSource(path);
      const std::string scene = SceneName(path);
      long n = 0;
      while (auto rec = source->Next()) {
        if (max_scans > 0 && n++ >= max_scans) break;
        const double period = source->sensors().empty() ? 0.0 : source->sensors().front().scan_period;
        const auto wall0 = std::chrono::steady_clock::now();
        const double cpu0 = ProcessCpuSeconds();
        detector->Detect(rec->scan, pool, {}, &result);
        const double cpu = ProcessCpuSeconds() - cpu0;
        f.wall_s += std::chrono::duration<double>(std::chrono::steady_clock::now() - wall0).count();
        f.cpu_s += cpu;
        if (period > 0) cpu_share += cpu / period;
        ++count;
        if (r == 0) eval.Add(scene, *rec, ScanToPoints(rec->scan), result);
        f.raster_ms += result.raster_ms;
        f.match_ms += result.match_ms;
        f.merge_ms += result.merge_ms;
        f.cascade_ms += result.cascade_ms;
        f.icp_ms += result.icp_ms;
      }
    }
  }
  f.cpu_percent = count ? 100.0 * cpu_share / double(count) : NAN;
  f.scans = double(count);
  const SceneStats total = eval.Total();
  PoseErrorStats all;
  for (const BandStats& b : total.bands) {
    for (std::size_t i = 0; i < b.errors.count(); ++i) all.Add(b.errors.dx[i], b.errors.dy[i], b.errors.dyaw[i]);
  }
  f.rmse_x = all.RmseX();
  f.rmse_y = all.RmseY();
  f.rmse_yaw = all.RmseYaw();
  f.recall = total.Recall();
  f.false_per_1000 = total.FalsePer1000();
  return f;
}

std::string Serialize(const MethodFigures& f) {
  std::ostringstream os;
  os.precision(17);
  os << f.scans << ' ' << f.wall_s << ' ' << f.cpu_s << ' ' << f.cpu_percent << ' ' << f.rmse_x << ' '
     << f.rmse_y << ' ' << f.rmse_yaw << ' ' << f.recall << ' ' << f.false_per_1000 << ' ' << f.raster_ms << ' '
     << f.match_ms << ' ' << f.merge_ms << ' ' << f.cascade_ms << ' ' << f.icp_ms;
  return os.str();
}

bool Deserialize(const std::string& s, MethodFigures* f) {
  std::istringstream is(s);
  std::string tok[14];
  for (auto& t : tok) {
    if (!(is >> t)) return false;
  }
  double* fields[] = {&f->scans, &f->wall_s, &f->cpu_s, &f->cpu_percent, &f->rmse_x, &f->rmse_y, &f->rmse_yaw,
                      &f->recall, &f->false_per_1000, &f->raster_ms, &f->match_ms, &f->merge_ms,
                      &f->cascade_ms, &f->icp_ms};
  for (int i = 0; i < 14; ++i) fields[i][0] = std::strtod(tok[i].c_str(), nullptr);
  return true;
}

// Forks, runs the method in the child, and reads its figures and peak RSS.
MethodFigures RunInChild(const DetectorSetup& setup, DetectionMethod method, const std::vector<std::string>& logs,
                         long max_scans, int repeat, std::ostream& err) {
  int fds[2];
  if (pipe(fds) != 0) throw std::runtime_error(std::string("pipe: ") + std::strerror(errno));
  const pid_t pid = fork();
  if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    close(fds[0]);
    int code = 0;
    std::string msg;
    try {
      msg = Serialize(RunMethod(setup, method, logs, max_scans, repeat));
    } catch (const std::exception& e) {
      msg = std::string("error ") + e.what();
      code = 1;
    }
    const char* p = msg.data();
    std::size_t left = msg.size();
    while (left > 0) {
      const ssize_t n = write(fds[1], p, left);
      if (n <= 0) break;
      p += n;
      left -= static_cast<std::size_t>(n);
    }
    close(fds[1]);
    _exit(code);
  }
  close(fds[1]);
  std::string msg;
  char buf[4096];
  for (;;) {
    const ssize_t n = read(fds[0], buf, sizeof buf);
    if (n > 0) {
      msg.append(buf, static_cast<std::size_t>(n));
    } else if (n == 0 || errno != EINTR) {
      break;
    }
  }
  close(fds[0]);
  int status = 0;
  rusage usage{};
  while (wait4(pid, &status, 0, &usage) < 0 && errno == EINTR) {
  }
  MethodFigures f;
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0 || !Deserialize(msg, &f)) {
    err << "rackdet bench: method " << MethodName(method) << " failed: " << msg << "\n";
    throw std::runtime_error(std::string("method ") + MethodName(method) + " failed");
  }
  f.peak_kb = usage.ru_maxrss;  // Linux: kilobytes
  return f;
}

std::string Num(const char* fmt, double v) {
  if (!std::isfinite(v)) return "-";
  char b[64];
  std::snprintf(b, sizeof b, fmt, v);
  return b;
}

int Bench(const BenchOptions& o, std::ostream& out, std::ostream& err) {
  const DetectorSetup setup = MakeDetectorSetup(o.detector);
  std::vector<DetectionMethod> methods;
  std::stringstream ss(o.methods);
  for (std::string name; std::getline(ss, name, ',');) {
    DetectionMethod m;
    if (!ParseMethod(name, &m)) throw UsageError("unknown method '" + name + "'");
    methods.push_back(m);
  }
  const long max_scans = o.max_scans;
  const long haar_scans = o.haar_scans;
  const int repeat = static_cast<int>(o.repeat);
  const std::vector<std::string>& logs = o.logs;

  out << "Table I on " << logs.size() << " log(s), " << setup.threads << " detector thread(s); each method in its own process.\n";
  out << "CPU % is process CPU time of Detect() over each scan's sensor period, averaged (100 % = one\n"
         "core); scans/s is 1 / wall time of Detect(); peak MB is the child's peak resident memory.\n\n";
  char line[512];
  std::snprintf(line, sizeof line, "%-18s %7s %9s %9s %9s %8s %8s %8s %8s %8s\n", "method", "scans", "scans/s",
                "CPU %", "peak MB", "x mm", "y mm", "yaw deg", "recall", "false/1k");
  out << line;
  std::vector<MethodFigures> figures;
  for (DetectionMethod m : methods) {
    const long limit = m == DetectionMethod::kTraditionalHaar ? (max_scans > 0 ? std::min(max_scans, haar_scans) : haar_scans)
                                                              : max_scans;
    const MethodFigures f = RunInChild(setup, m, logs, limit, m == DetectionMethod::kTraditionalHaar ? 1 : repeat, err);
    figures.push_back(f);
    std::snprintf(line, sizeof line, "%-18s %7.0f %9.1f %9s %9.1f %8s %8s %8s %8s %8s\n", MethodName(m), f.scans,
                  f.scans / f.wall_s, Num("%.2f", f.cpu_percent).c_str(),
                  double(f.peak_kb) / 1024.0, Num("%.2f", 1000 * f.rmse_x).c_str(),
                  Num("%.2f", 1000 * f.rmse_y).c_str(), Num("%.3f", RadToDeg(f.rmse_yaw)).c_str(),
                  Num("%.2f%%", 100 * f.recall).c_str(), Num("%.2f", f.false_per_1000).c_str());
    out << line;
    out.flush();
  }
  out << "\nMean cost per scan by stage [ms, wall clock on the calling thread]\n";
  std::snprintf(line, sizeof line, "%-18s %8s %8s %8s %8s %8s %10s\n", "method", "raster", "match", "merge",
                "cascade", "icp", "CPU/scan");
  out << line;
  for (std::size_t i = 0; i < methods.size(); ++i) {
    const MethodFigures& f = figures[i];
    std::snprintf(line, sizeof line, "%-18s %8.3f %8.3f %8.3f %8.3f %8.3f %10.3f\n", MethodName(methods[i]),
                  f.raster_ms / f.scans, f.match_ms / f.scans, f.merge_ms / f.scans, f.cascade_ms / f.scans,
                  f.icp_ms / f.scans, 1000 * f.cpu_s / f.scans);
    out << line;
  }
  // The cost target: the proposed method against Traditional Haar, same run.
  const auto find = [&](DetectionMethod m) -> const MethodFigures* {
    for (std::size_t i = 0; i < methods.size(); ++i) {
      if (methods[i] == m) return &figures[i];
    }
    return nullptr;
  };
  const MethodFigures* haar = find(DetectionMethod::kTraditionalHaar);
  const MethodFigures* proposed = find(DetectionMethod::kProposed);
  if (haar && proposed) {
    out << "\nCPU per scan, Traditional Haar / proposed: "
        << Num("%.1f", (haar->cpu_s / haar->scans) / (proposed->cpu_s / proposed->scans)) << "x\n";
  }
  return 0;
}

}  // namespace

Run AddBench(CLI::App& app) {
  auto o = std::make_shared<BenchOptions>();
  AddOptions(app, o.get());
  return [o](const Args&, std::ostream& out, std::ostream& err) { return Bench(*o, out, err); };
}

}  // namespace rackdet::cli
