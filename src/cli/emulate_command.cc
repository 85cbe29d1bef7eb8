// rackdet emulate: a recorded scan log served as a live SCIP 2.0 or CoLa-A sensor on
// 127.0.0.1, so that `rackdetd --input scip2://127.0.0.1:PORT` can be tried without one.
#include <pthread.h>
#include <signal.h>

#include <cmath>
#include <memory>
#include <optional>
#include <ostream>
#include <string>

#include "cli/commands.h"
#include "cli/options.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/sim/sensor_emulators.h"

namespace rackdet::cli {
namespace {

struct EmulateOptions {
  std::string protocol;
  std::string log;
  std::optional<long> port;    ///< none: the protocol's usual port
  std::optional<double> rate;  ///< [Hz] none: the log's scan period, else 10 Hz
  bool loop = false;
  std::string topic;
  std::string odom_topic = "/odom";  ///< read with the scans, not served
};

void AddOptions(CLI::App& app, EmulateOptions* o) {
  app.footer(
      "Serves the scans of LOG (a scan log, ROS 1 bag or CARMEN log) as a live sensor on\n"
      "127.0.0.1:P, one client at a time, until the log ends (or forever with --loop) or\n"
      "SIGINT/SIGTERM.");
  app.add_option("--protocol", o->protocol, "the sensor's protocol")
      ->required()
      ->check(CLI::IsMember({"scip2", "cola-a"}));
  app.add_option("--log", o->log, "the recording to serve")->required()->type_name("LOG");
  AddNumber(app, "--port", &o->port,
            "the port (default: the sensor's usual one, 10940 for scip2, 2112 for cola-a; 0 picks "
            "a free one)")
      ->type_name("P")
      ->check(InRange(0, 65535));
  AddNumber(app, "--rate", &o->rate,
            "scans per second (default: the log's scan period, else 10 Hz)")
      ->type_name("HZ")
      ->check(Above(0));
  app.add_flag("--loop", o->loop, "start the log again at its end");
  app.add_option("--topic", o->topic, "the LaserScan topic of a bag with several")->type_name("T");
  AddOdomTopicOption(app, &o->odom_topic);
}

// The log's scans, from the start again at its end when looping.
class LogFeed {
 public:
  LogFeed(std::string path, std::string topic, std::string odom_topic, bool loop)
      : path_(std::move(path)),
        topic_(std::move(topic)),
        odom_topic_(std::move(odom_topic)),
        loop_(loop) {
    source_ = OpenAnyScanSource(path_, topic_, odom_topic_);
  }

  std::optional<LogRecord> First() { return source_->Next(); }
  std::vector<SensorSpec> sensors() const { return source_->sensors(); }

  std::optional<Scan> Next() {
    for (int pass = 0; pass < 2; ++pass) {
      if (std::optional<LogRecord> rec = source_->Next()) return std::move(rec->scan);
      if (!loop_) return std::nullopt;
      source_ = OpenAnyScanSource(path_, topic_, odom_topic_);
    }
    return std::nullopt;  // a log that yields nothing even from its start
  }

 private:
  std::string path_, topic_, odom_topic_;
  bool loop_;
  std::unique_ptr<ScanSource> source_;
};

int Emulate(const EmulateOptions& o, std::ostream& out, std::ostream& err) {
  const std::string& protocol_name = o.protocol;
  const SensorProtocol protocol =
      protocol_name == "scip2" ? SensorProtocol::kScip2 : SensorProtocol::kColaA;
  const long port = o.port.value_or(protocol == SensorProtocol::kScip2 ? 10940 : 2112);
  const double rate = o.rate.value_or(0.0);
  const bool loop = o.loop;

  // The geometry the sensor announces is the first scan's.
  auto feed = std::make_shared<LogFeed>(o.log, o.topic, o.odom_topic, loop);
  std::optional<LogRecord> first = feed->First();
  if (!first) {
    err << "rackdet emulate: " << o.log << " holds no scans\n";
    return 1;
  }
  SensorSpec spec;
  for (const SensorSpec& s : feed->sensors()) {
    if (s.name == first->sensor) spec = s;
  }
  spec.name = first->sensor.empty() ? "EMULATED" : first->sensor;
  spec.angle_min = first->scan.angle_min;
  spec.angle_increment = first->scan.angle_increment;
  spec.beam_count = static_cast<int>(first->scan.ranges.size());
  spec.range_min = first->scan.range_min;
  spec.range_max = first->scan.range_max;
  EmulatorOptions options;
  options.protocol = protocol;
  options.port = static_cast<int>(port);
  options.rate_hz = rate > 0.0 ? rate : (spec.scan_period > 0.0 ? 1.0 / spec.scan_period : 10.0);

  // SIGINT/SIGTERM are taken synchronously below; blocked before the emulator's thread
  // starts so that it inherits the mask and never receives them.
  sigset_t stop_signals, previous;
  sigemptyset(&stop_signals);
  sigaddset(&stop_signals, SIGINT);
  sigaddset(&stop_signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &stop_signals, &previous);

  try {
    ScanFeed scans = [feed, first = std::move(first)]() mutable -> std::optional<Scan> {
      if (first) {
        Scan s = std::move(first->scan);
        first.reset();
        return s;
      }
      return feed->Next();
    };
    SensorEmulator emulator(options, spec, std::move(scans));
    out << "rackdet emulate: " << protocol_name << " sensor on 127.0.0.1:" << emulator.port()
        << ", " << spec.beam_count << " beams at " << options.rate_hz << " Hz from " << o.log
        << (loop ? " (looping)" : "") << "\n"
        << "  try: rackdetd --input " << protocol_name << "://127.0.0.1:" << emulator.port()
        << "\n";
    out.flush();
    timespec poll_interval{0, 100 * 1000 * 1000};
    for (;;) {
      const int sig = sigtimedwait(&stop_signals, nullptr, &poll_interval);
      if (sig == SIGINT || sig == SIGTERM) break;
      const EmulatorStats stats = emulator.stats();
      if (stats.feed_ended) {
        // The last scan is queued; give the client a moment to read it.
        timespec linger{0, 500 * 1000 * 1000};
        sigtimedwait(&stop_signals, nullptr, &linger);
        break;
      }
    }
    emulator.Stop();
    const EmulatorStats stats = emulator.stats();
    out << "rackdet emulate: served " << stats.scans_sent << " scans over " << stats.connections
        << " connection(s)\n";
  } catch (...) {
    pthread_sigmask(SIG_SETMASK, &previous, nullptr);
    throw;
  }
  pthread_sigmask(SIG_SETMASK, &previous, nullptr);
  return 0;
}

}  // namespace

Run AddEmulate(CLI::App& app) {
  auto o = std::make_shared<EmulateOptions>();
  AddOptions(app, o.get());
  return [o](const Args&, std::ostream& out, std::ostream& err) { return Emulate(*o, out, err); };
}

}  // namespace rackdet::cli
