#include "rackdet/config/config.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>
#include <sys/un.h>

#include <toml++/toml.h>

#include "config/internal/table_reader.h"
#include "rackdet/config/detector_params.h"

namespace rackdet {

ConfigError::ConfigError(const std::string& file, int line, int column, const std::string& reason)
    : std::runtime_error(file + ":" + std::to_string(line) + ":" + std::to_string(column) + ": " + reason),
      file_(file), line_(line), column_(column), reason_(reason) {}

std::optional<LogLevel> ParseLogLevel(std::string_view name) {
  if (name == "error") return LogLevel::kError;
  if (name == "warning" || name == "warn") return LogLevel::kWarning;
  if (name == "info") return LogLevel::kInfo;
  if (name == "debug") return LogLevel::kDebug;
  return std::nullopt;
}

const char* LogLevelName(LogLevel level) {
  switch (level) {
    case LogLevel::kError: return "error";
    case LogLevel::kWarning: return "warning";
    case LogLevel::kInfo: return "info";
    case LogLevel::kDebug: return "debug";
  }
  return "info";
}

namespace {

using config_internal::TableReader;

std::string Positive(double v) { return v > 0.0 ? "" : "must be > 0, got " + std::to_string(v); }

bool IsAbsolute(const std::string& p) { return !p.empty() && p[0] == '/'; }

std::string Resolve(const std::string& base_dir, const std::string& p) {
  if (base_dir.empty() || p.empty() || IsAbsolute(p)) return p;
  return base_dir + "/" + p;
}

std::string ResolveUri(const std::string& base_dir, const std::string& uri) {
  const std::string prefix = "replay:";
  if (uri.compare(0, prefix.size(), prefix) != 0) return uri;
  return prefix + Resolve(base_dir, uri.substr(prefix.size()));
}

void ReadInput(TableReader& r, InputConfig* c) {
  r.String("uri", &c->uri);
  r.Double("reconnect_min_s", &c->options.reconnect_min_s, Positive);
  const double min_s = c->options.reconnect_min_s;
  r.Double("reconnect_max_s", &c->options.reconnect_max_s, [min_s](double v) {
    return v >= min_s ? std::string() : "must be >= reconnect_min_s (" + std::to_string(min_s) + ")";
  });
  r.Double("stale_timeout_s", &c->options.stale_timeout_s, Positive);
  r.Double("connect_timeout_s", &c->options.connect_timeout_s, Positive);
  r.Bool("exit_on_end", &c->exit_on_end);
  r.RejectUnknown();
}

void ReadOutput(TableReader& r, OutputConfig* c) {
  if (const toml::node* n = r.Raw("socket")) {
    const auto* s = n->as_string();
    if (!s) r.FailAt(n->source(), "output.socket: expected a string");
    if (s->get().empty()) r.FailAt(n->source(), "output.socket: must not be empty");
    if (s->get().size() >= sizeof(sockaddr_un::sun_path)) {
      r.FailAt(n->source(), "output.socket: longer than a UNIX socket path may be (" +
                                std::to_string(sizeof(sockaddr_un::sun_path) - 1) + " bytes)");
    }
    c->socket = s->get();
  }
  if (const toml::node* n = r.Raw("mode")) {
    // An octal string ("0660") or a TOML octal integer (0o660); a decimal 660 is caught by
    // the range check since it exceeds 0o777.
    std::int64_t mode = -1;
    if (const auto* s = n->as_string()) {
      const std::string& text = s->get();
      if (!text.empty() && text.find_first_not_of("01234567") == std::string::npos && text.size() <= 4) {
        mode = std::stol(text, nullptr, 8);
      } else {
        r.FailAt(n->source(), "output.mode: expected octal digits like \"0660\", got \"" + text + "\"");
      }
    } else if (const auto* i = n->as_integer()) {
      mode = i->get();
    } else {
      r.FailAt(n->source(), "output.mode: expected an octal string (\"0660\") or integer (0o660)");
    }
    if (mode < 0 || mode > 0777) r.FailAt(n->source(), "output.mode: permission bits must be within 0o777");
    if ((mode & 0600) != 0600) r.FailAt(n->source(), "output.mode: the owner needs read and write (0600)");
    c->mode = static_cast<std::uint32_t>(mode);
  }
  r.String("group", &c->group);
  r.Int("client_queue", &c->client_queue, 1, 1000000);
  r.Int("max_clients", &c->max_clients, 1, 10000);
  r.Int("max_request_bytes", &c->max_request_bytes, 256, 16 * 1024 * 1024);
  r.Double("status_interval_s", &c->status_interval_s,
           [](double v) { return v >= 0.0 ? std::string() : "must be >= 0 (0: never)"; });
  r.RejectUnknown();
}

ParamValue ToParamValue(const toml::node& n) {
  if (const auto* b = n.as_boolean()) return b->get();
  if (const auto* i = n.as_integer()) return i->get();
  if (const auto* f = n.as_floating_point()) return f->get();
  if (const auto* s = n.as_string()) return s->get();
  return std::monostate{};
}

/// What the file sets each detector parameter to, and where: for the checks between them.
struct ParamPlace {
  toml::source_region where;
  ParamValue value;
};
using ParamPlaces = std::map<const DetectorParam*, ParamPlace>;

/// The parameters of [detector.<table>] ("" for [detector] itself) and, recursively, of
/// its sub-tables. The caller rejects the unknown keys of `r`'s own table.
void ReadParamTable(TableReader& r, const std::string& table, DetectorConfig* config,
                    ParamPlaces* places) {
  std::vector<std::string> children;
  for (const DetectorParam& p : DetectorParams()) {
    if (p.table == table) {
      if (const toml::node* n = r.Take(p.key)) {
        ParamValue value = ToParamValue(*n);
        const std::string why = SetDetectorParam(p, value, config);
        if (!why.empty()) r.FailAt(n->source(), p.Name() + ": " + why);
        (*places)[&p] = ParamPlace{n->source(), std::move(value)};
      }
      continue;
    }
    // A table below this one: its next name component.
    const std::string t = p.table;
    const std::string prefix = table.empty() ? "" : table + ".";
    if (t.size() <= prefix.size() || t.compare(0, prefix.size(), prefix) != 0) continue;
    const std::string child = t.substr(prefix.size(), t.find('.', prefix.size()) - prefix.size());
    if (std::find(children.begin(), children.end(), child) == children.end()) {
      children.push_back(child);
    }
  }
  for (const std::string& child : children) {
    if (const toml::table* t = r.Table(child)) {
      TableReader sub = r.Sub(*t, child);
      ReadParamTable(sub, table.empty() ? child : table + "." + child, config, places);
      sub.RejectUnknown();
    }
  }
}

void ReadDetector(TableReader& r, const toml::table& t, DetectorSection* c) {
  r.String("models_dir", &c->models_dir);
  r.RackNames("racks", &c->racks);
  if (const toml::node* n = r.Raw("threads")) {
    const auto* i = n->as_integer();
    if (!i) r.FailAt(n->source(), "detector.threads: expected an integer");
    if (const std::string why = CheckDetectorThreads(i->get()); !why.empty()) {
      r.FailAt(n->source(), "detector.threads: " + why);
    }
    c->threads = static_cast<int>(i->get());
  }
  ParamPlaces places;
  ReadParamTable(r, "", &c->config, &places);
  r.RejectUnknown();
  if (const auto conflict = CheckDetectorConfig(c->config)) {
    // At the first of the parameters involved that the file sets (the defaults agree).
    toml::source_region where = t.source();
    for (const DetectorParam* p : conflict->params) {
      if (const auto it = places.find(p); it != places.end()) {
        where = it->second.where;
        break;
      }
    }
    r.FailAt(where, conflict->reason);
  }
}

void ReadMounting(TableReader& r, MountingConfig* c) {
  r.Double("x", &c->T_base_sensor.x);
  r.Double("y", &c->T_base_sensor.y);
  r.Double("yaw", &c->T_base_sensor.yaw, [](double v) {
    return std::abs(v) <= 2.0 * kPi ? std::string() : "must be within [-2 pi, 2 pi] rad (radians, not degrees?)";
  });
  c->T_base_sensor.yaw = WrapAngle(c->T_base_sensor.yaw);
  r.RejectUnknown();
}

/// The limits of a [tracking] number.
enum class Limit { kFinite, kPositive, kNonNegative, kAngle };

struct TrackingNumber {
  const char* key;  ///< the field's own name
  double TrackingConfig::*field;
  Limit limit;
};

/// Every double of TrackingConfig (the integers and the switch are read on their own).
constexpr TrackingNumber kTrackingNumbers[] = {
    {"reacquire_interval", &TrackingConfig::reacquire_interval, Limit::kFinite},  // <= 0: never
    {"search_radius", &TrackingConfig::search_radius, Limit::kPositive},
    {"search_yaw", &TrackingConfig::search_yaw, Limit::kAngle},
    {"gate_chi2", &TrackingConfig::gate_chi2, Limit::kPositive},
    {"gate_xy", &TrackingConfig::gate_xy, Limit::kPositive},
    {"gate_yaw", &TrackingConfig::gate_yaw, Limit::kAngle},
    {"coast_time", &TrackingConfig::coast_time, Limit::kNonNegative},
    {"coast_distance", &TrackingConfig::coast_distance, Limit::kNonNegative},
    {"odom_max_age", &TrackingConfig::odom_max_age, Limit::kPositive},
    {"odom_max_speed", &TrackingConfig::odom_max_speed, Limit::kPositive},
    {"odom_max_yaw_rate", &TrackingConfig::odom_max_yaw_rate, Limit::kPositive},
    {"odom_sigma_rel", &TrackingConfig::odom_sigma_rel, Limit::kNonNegative},
    {"odom_sigma_yaw_per_m", &TrackingConfig::odom_sigma_yaw_per_m, Limit::kNonNegative},
    // A filter without process noise grows certain of a stale pose and gates everything out.
    {"process_sigma_xy", &TrackingConfig::process_sigma_xy, Limit::kPositive},
    {"process_sigma_yaw", &TrackingConfig::process_sigma_yaw, Limit::kPositive},
    // The floor of the measurement's covariance: 0 would make it singular.
    {"measurement_sigma", &TrackingConfig::measurement_sigma, Limit::kPositive},
};

std::string CheckLimit(Limit limit, double v) {
  switch (limit) {
    case Limit::kFinite:
      return "";
    case Limit::kPositive:
      return Positive(v);
    case Limit::kNonNegative:
      return v >= 0.0 ? "" : "must be >= 0, got " + std::to_string(v);
    case Limit::kAngle:
      return v > 0.0 && v <= kPi ? "" : "must be within (0, pi] rad, got " + std::to_string(v);
  }
  return "";
}

void ReadTracking(TableReader& r, TrackingSection* c) {
  r.Bool("enabled", &c->enabled);
  TrackingConfig& t = c->config;
  r.Bool("auto_start", &t.auto_start);
  r.Int("confirm", &t.confirm, 1, 100);
  r.Int("max_tracks", &t.max_tracks, 1, 64);
  for (const TrackingNumber& n : kTrackingNumbers) {
    const Limit limit = n.limit;
    r.Double(n.key, &(t.*n.field), [limit](double v) { return CheckLimit(limit, v); });
  }
  r.RejectUnknown();
}

void ReadSensorNoise(TableReader& r, const toml::table& t, SensorNoiseConfig* c) {
  const auto non_negative = [](double v) {
    return v >= 0.0 ? std::string() : "must be >= 0, got " + std::to_string(v);
  };
  r.Double("sigma", &c->sigma, non_negative);
  r.Double("sigma_rel", &c->sigma_rel, non_negative);
  r.RejectUnknown();
  if (c->sigma == 0.0 && c->sigma_rel == 0.0) {
    r.FailAt(t.source(), "sensor: sigma and sigma_rel are both 0 (a sensor without noise)");
  }
}

void ReadLog(TableReader& r, LogConfig* c) {
  if (const toml::node* n = r.Raw("level")) {
    const auto* s = n->as_string();
    if (!s) r.FailAt(n->source(), "log.level: expected a string");
    const auto level = ParseLogLevel(s->get());
    if (!level) r.FailAt(n->source(), "log.level: expected error, warning, info or debug, got \"" + s->get() + "\"");
    c->level = *level;
  }
  r.Int("burst", &c->burst, 0, 1000000);
  r.Double("interval_s", &c->interval_s, Positive);
  r.RejectUnknown();
}

}  // namespace

DaemonConfig ParseDaemonConfig(std::string_view toml_text, const std::string& source,
                               const std::string& base_dir, std::set<std::string>* keys_set) {
  toml::table root;
  try {
    root = toml::parse(toml_text, source);
  } catch (const toml::parse_error& e) {
    throw ConfigError(source, static_cast<int>(e.source().begin.line), static_cast<int>(e.source().begin.column),
                      std::string(e.description()));
  }
  DaemonConfig config;
  config.origin.file = source;
  TableReader top(root, "", source, keys_set, &config.origin.places);
  if (const toml::table* t = top.Table("input")) {
    TableReader r = top.Sub(*t, "input");
    ReadInput(r, &config.input);
  }
  if (const toml::table* t = top.Table("output")) {
    TableReader r = top.Sub(*t, "output");
    ReadOutput(r, &config.output);
  }
  if (const toml::table* t = top.Table("detector")) {
    TableReader r = top.Sub(*t, "detector");
    ReadDetector(r, *t, &config.detector);
  }
  if (const toml::table* t = top.Table("mounting")) {
    TableReader r = top.Sub(*t, "mounting");
    ReadMounting(r, &config.mounting);
  }
  if (const toml::table* t = top.Table("tracking")) {
    TableReader r = top.Sub(*t, "tracking");
    ReadTracking(r, &config.tracking);
  }
  if (const toml::table* t = top.Table("sensor")) {
    TableReader r = top.Sub(*t, "sensor");
    ReadSensorNoise(r, *t, &config.sensor);
  }
  if (const toml::table* t = top.Table("log")) {
    TableReader r = top.Sub(*t, "log");
    ReadLog(r, &config.log);
  }
  top.RejectUnknown();
  // One noise model: the range fit weighs the beams with the one eval's bound assumes.
  config.detector.config.range_fit.noise = {config.sensor.sigma, config.sensor.sigma_rel};
  config.input.uri = ResolveUri(base_dir, config.input.uri);
  config.detector.models_dir = Resolve(base_dir, config.detector.models_dir);
  return config;
}

DaemonConfig LoadDaemonConfig(const std::string& path, std::set<std::string>* keys_set) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path, 0, 0, "cannot open the configuration file");
  std::ostringstream text;
  text << in.rdbuf();
  const auto slash = path.rfind('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  return ParseDaemonConfig(text.str(), path, dir, keys_set);
}

ConfigError ConfigOrigin::ErrorAt(const std::string& key, const std::string& reason) const {
  // "detector.racks[1]" -> "detector.racks" -> "detector": the nearest place the file has.
  std::string at = key;
  while (!at.empty()) {
    if (const auto it = places.find(at); it != places.end()) {
      return ConfigError(file, it->second.line, it->second.column, reason);
    }
    const auto cut = at.find_last_of(".[");
    at = cut == std::string::npos ? "" : at.substr(0, cut);
  }
  return ConfigError(file, 0, 0, reason);
}

bool operator==(const DetectorSection& a, const DetectorSection& b) {
  const RangeNoise &n = a.config.range_fit.noise, &m = b.config.range_fit.noise;
  return a.models_dir == b.models_dir && a.racks == b.racks && a.threads == b.threads &&
         DifferingDetectorParams(a.config, b.config).empty() && n.sigma == m.sigma &&
         n.sigma_rel == m.sigma_rel;
}

bool operator==(const TrackingSection& a, const TrackingSection& b) {
  const TrackingConfig &s = a.config, &t = b.config;
  if (a.enabled != b.enabled || s.auto_start != t.auto_start || s.confirm != t.confirm ||
      s.max_tracks != t.max_tracks) {
    return false;
  }
  for (const TrackingNumber& n : kTrackingNumbers) {
    if (s.*n.field != t.*n.field) return false;
  }
  return true;
}

std::string CheckDetectorThreads(std::int64_t threads) {
  if (threads >= 1 && threads <= kMaxDetectorThreads) return "";
  return "must be in [1, " + std::to_string(kMaxDetectorThreads) + "], got " +
         std::to_string(threads);
}

std::string CheckRackNames(const std::vector<std::string>& racks, std::size_t* bad) {
  std::set<std::string> seen;
  for (std::size_t i = 0; i < racks.size(); ++i) {
    const bool empty = racks[i].empty();
    if (empty || !seen.insert(racks[i]).second) {
      if (bad) *bad = i;
      return empty ? "empty name" : "'" + racks[i] + "' listed twice";
    }
  }
  return "";
}

}  // namespace rackdet
