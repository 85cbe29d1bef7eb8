// rackdet info LOG...: what a recording holds, read once from start to end.
#include <cmath>
#include <cstdio>
#include <map>
#include <memory>
#include <ostream>
#include <string>

#include "cli/commands.h"
#include "cli/options.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/formats/scan_source.h"

namespace rackdet::cli {
namespace {

struct InfoOptions {
  std::vector<std::string> logs;
  std::string topic;  ///< empty: every sensor
  std::string odom_topic = "/odom";  ///< a bag's nav_msgs/Odometry topic; empty: none
};

void AddOptions(CLI::App& app, InfoOptions* o) {
  app.footer(
      "Prints, per recording (native scan log plain or gzip, ROS bag, CARMEN log): the format,\n"
      "each sensor (name, field of view, beams, angular step, range limits, rate), the scan\n"
      "count and duration, the truth racks by type, and the fraction of beams without a valid\n"
      "range (no echo: inf or beyond range_max; error: nan or below range_min).");
  app.add_option("LOG", o->logs, "the recordings")->required();
  app.add_option("--topic", o->topic,
                 "a ROS bag's LaserScan topic or a CARMEN laser record type (default: all)")
      ->type_name("T");
  AddOdomTopicOption(app, &o->odom_topic);
}

std::string Fmt(const char* format, double v) {
  char buf[64];
  std::snprintf(buf, sizeof(buf), format, v);
  return buf;
}

std::string Percent(std::uint64_t part, std::uint64_t whole) {
  return whole == 0 ? "n/a" : Fmt("%.2f%%", 100.0 * static_cast<double>(part) / static_cast<double>(whole));
}

struct SensorStats {
  std::uint64_t scans = 0;
  std::uint64_t beams = 0;
  std::uint64_t no_echo = 0;  // inf, or beyond range_max
  std::uint64_t error = 0;    // nan, -inf, or below range_min
  double first_stamp = 0.0, last_stamp = 0.0;  // [s]
};

void Accumulate(const Scan& scan, SensorStats* s) {
  if (s->scans == 0) s->first_stamp = scan.stamp;
  s->last_stamp = scan.stamp;
  ++s->scans;
  s->beams += scan.ranges.size();
  for (std::size_t i = 0; i < scan.ranges.size(); ++i) {
    if (scan.IsValid(i)) continue;
    const float r = scan.ranges[i];
    if (r > scan.range_max) {
      ++s->no_echo;  // also +inf
    } else {
      ++s->error;
    }
  }
}

void PrintSensor(const SensorSpec& spec, const SensorStats* stats, std::ostream& out) {
  const double span = spec.angle_increment * std::max(0, spec.beam_count - 1);
  const double a0 = spec.angle_min, a1 = spec.angle_min + span;
  out << "  sensor      " << spec.name << "  FOV " << Fmt("%.1f", RadToDeg(std::fabs(span))) << " deg ("
      << Fmt("%.1f", RadToDeg(std::min(a0, a1))) << " .. " << Fmt("%.1f", RadToDeg(std::max(a0, a1)))
      << ")  " << spec.beam_count << " beams  step " << Fmt("%.3f", RadToDeg(std::fabs(spec.angle_increment)))
      << " deg  range " << Fmt("%.3f", spec.range_min) << " .. " << Fmt("%.3f", spec.range_max) << " m  ";
  if (spec.scan_period > 0.0) {
    out << "rate " << Fmt("%.2f", 1.0 / spec.scan_period) << " Hz";
  } else {
    out << "rate unknown";
  }
  out << "\n";
  if (stats == nullptr || stats->scans == 0) {
    out << "  scans       0\n";
    return;
  }
  const double duration = stats->last_stamp - stats->first_stamp;
  out << "  scans       " << stats->scans << "  duration " << Fmt("%.3f", duration) << " s  stamps "
      << Fmt("%.6f", stats->first_stamp) << " .. " << Fmt("%.6f", stats->last_stamp);
  if (stats->scans > 1 && duration > 0.0) {
    out << "  measured " << Fmt("%.2f", static_cast<double>(stats->scans - 1) / duration) << " Hz";
  }
  out << "\n";
  out << "  beams       " << stats->beams << "  invalid " << Percent(stats->no_echo + stats->error, stats->beams)
      << " (no echo " << Percent(stats->no_echo, stats->beams) << ", error "
      << Percent(stats->error, stats->beams) << ")\n";
}

void Describe(const std::string& path, const std::string& topic, const std::string& odom_topic,
              std::ostream& out) {
  std::string why;
  const ScanFormat format = DetectScanFormat(path, &why);
  auto source = OpenAnyScanSource(path, topic, odom_topic);
  std::uint64_t odom = 0;
  std::map<std::string, SensorStats> stats;  // by sensor name, in name order
  std::map<std::string, std::uint64_t> truth;  // truth lines by rack type
  std::uint64_t truth_lines = 0;
  while (auto rec = source->Next()) {
    Accumulate(rec->scan, &stats[rec->sensor]);
    odom += rec->odom.size();
    for (const TruthRack& t : rec->truth) {
      ++truth[t.rack];
      ++truth_lines;
    }
  }
  out << path << "  (" << ScanFormatName(format) << ")\n";
  const auto sensors = source->sensors();
  for (const SensorSpec& spec : sensors) {
    const auto it = stats.find(spec.name);
    PrintSensor(spec, it == stats.end() ? nullptr : &it->second, out);
  }
  if (sensors.empty()) out << "  sensor      none\n  scans       0\n";
  out << "  truth       ";
  if (truth.empty()) {
    out << "none\n";
  } else {
    out << truth_lines << " lines:";
    bool first = true;
    for (const auto& [rack, n] : truth) {
      out << (first ? " " : ", ") << rack << " " << n;
      first = false;
    }
    out << "\n";
  }
  // Printed only when there is some, so that a log without odometry reads as before.
  if (const auto m = source->mounting()) {
    out << "  mounting    x " << Fmt("%.3f", m->x) << " m, y " << Fmt("%.3f", m->y) << " m, yaw "
        << Fmt("%.2f", RadToDeg(m->yaw)) << " deg\n";
  }
  if (odom > 0) out << "  odometry    " << odom << " samples\n";
  if (source->skipped() > 0) out << "  skipped     " << source->skipped() << " malformed records\n";
}

int Info(const InfoOptions& o, std::ostream& out, std::ostream& err) {
  int rc = 0;
  for (std::size_t i = 0; i < o.logs.size(); ++i) {
    if (i > 0) out << "\n";
    try {
      Describe(o.logs[i], o.topic, o.odom_topic, out);
    } catch (const std::exception& e) {
      err << "rackdet info: " << e.what() << "\n";
      rc = 1;
    }
  }
  return rc;
}

}  // namespace

Run AddInfo(CLI::App& app) {
  auto o = std::make_shared<InfoOptions>();
  AddOptions(app, o.get());
  return [o](const Args&, std::ostream& out, std::ostream& err) { return Info(*o, out, err); };
}

}  // namespace rackdet::cli
