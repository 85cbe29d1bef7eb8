#include "rackdet/config/config.h"

#include <cmath>
#include <fstream>
#include <functional>
#include <set>
#include <sstream>
#include <sys/un.h>

#include <toml++/toml.h>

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

/// Reads one TOML table, remembering which keys were consumed so that every other key is
/// reported as unknown, at its own line and column.
class TableReader {
 public:
  TableReader(const toml::table& table, std::string name, const std::string& source)
      : table_(table), name_(std::move(name)), source_(source) {}

  [[noreturn]] void FailAt(const toml::source_region& where, const std::string& reason) const {
    throw ConfigError(source_, static_cast<int>(where.begin.line), static_cast<int>(where.begin.column), reason);
  }

  const toml::node* Take(const std::string& key) {
    known_.insert(key);
    return table_.get(key);
  }

  std::string Qualified(const std::string& key) const { return name_.empty() ? key : name_ + "." + key; }

  void String(const std::string& key, std::string* out) {
    if (const toml::node* n = Take(key)) {
      const auto* s = n->as_string();
      if (!s) FailAt(n->source(), Qualified(key) + ": expected a string");
      *out = s->get();
    }
  }

  /// A float; an integer is accepted too. `check` returns an empty string or the reason.
  void Double(const std::string& key, double* out, const std::function<std::string(double)>& check = {}) {
    if (const toml::node* n = Take(key)) {
      double v = 0.0;
      if (const auto* f = n->as_floating_point()) v = f->get();
      else if (const auto* i = n->as_integer()) v = static_cast<double>(i->get());
      else FailAt(n->source(), Qualified(key) + ": expected a number");
      if (!std::isfinite(v)) FailAt(n->source(), Qualified(key) + ": must be finite");
      if (check) {
        if (const std::string why = check(v); !why.empty()) FailAt(n->source(), Qualified(key) + ": " + why);
      }
      *out = v;
    }
  }

  void OptionalDouble(const std::string& key, std::optional<double>* out,
                      const std::function<std::string(double)>& check) {
    double v = 0.0;
    if (table_.get(key)) {
      Double(key, &v, check);
      *out = v;
    } else {
      known_.insert(key);
    }
  }

  void Int(const std::string& key, int* out, std::int64_t lo, std::int64_t hi) {
    if (const toml::node* n = Take(key)) {
      const auto* i = n->as_integer();
      if (!i) FailAt(n->source(), Qualified(key) + ": expected an integer");
      if (i->get() < lo || i->get() > hi) {
        FailAt(n->source(), Qualified(key) + ": must be in [" + std::to_string(lo) + ", " + std::to_string(hi) +
                                "], got " + std::to_string(i->get()));
      }
      *out = static_cast<int>(i->get());
    }
  }

  void Bool(const std::string& key, bool* out) {
    if (const toml::node* n = Take(key)) {
      const auto* b = n->as_boolean();
      if (!b) FailAt(n->source(), Qualified(key) + ": expected true or false");
      *out = b->get();
    }
  }

  void StringArray(const std::string& key, std::vector<std::string>* out) {
    if (const toml::node* n = Take(key)) {
      const auto* arr = n->as_array();
      if (!arr) FailAt(n->source(), Qualified(key) + ": expected an array of strings");
      std::vector<std::string> values;
      std::set<std::string> seen;
      for (const toml::node& el : *arr) {
        const auto* s = el.as_string();
        if (!s) FailAt(el.source(), Qualified(key) + ": expected an array of strings");
        if (s->get().empty()) FailAt(el.source(), Qualified(key) + ": empty name");
        if (!seen.insert(s->get()).second) FailAt(el.source(), Qualified(key) + ": '" + s->get() + "' listed twice");
        values.push_back(s->get());
      }
      *out = std::move(values);
    }
  }

  /// A sub-table, or nullptr if absent; a non-table value there is an error.
  const toml::table* Table(const std::string& key) {
    const toml::node* n = Take(key);
    if (!n) return nullptr;
    const auto* t = n->as_table();
    if (!t) FailAt(n->source(), Qualified(key) + ": expected a table [" + Qualified(key) + "]");
    return t;
  }

  const toml::node* Raw(const std::string& key) { return Take(key); }

  /// Every key not consumed is an error at its own position.
  void RejectUnknown() const {
    for (auto&& [k, v] : table_) {
      const std::string key(k.str());
      if (!known_.count(key)) FailAt(k.source(), "unknown key '" + Qualified(key) + "'");
    }
  }

 private:
  const toml::table& table_;
  std::string name_;
  const std::string& source_;
  std::set<std::string> known_;
};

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

void ReadDetector(TableReader& r, const std::string& source, DetectorSection* c) {
  r.String("models_dir", &c->models_dir);
  r.StringArray("racks", &c->racks);
  r.Int("threads", &c->threads, 1, 64);
  // Stage parameters, one sub-table per stage; the hook for the detector's stage configs.
  if (const toml::table* t = r.Table("raster")) {
    TableReader sub(*t, "detector.raster", source);
    sub.OptionalDouble("resolution", &c->stages.raster_resolution, [](double v) {
      return v > 0.0 && v <= 1.0 ? std::string() : "must be in (0, 1] m";
    });
    sub.RejectUnknown();
  }
  if (const toml::table* t = r.Table("matcher")) {
    TableReader sub(*t, "detector.matcher", source);
    sub.OptionalDouble("heading_step_deg", &c->stages.heading_step_deg, [](double v) {
      return v > 0.0 && v <= 90.0 ? std::string() : "must be in (0, 90] deg";
    });
    sub.RejectUnknown();
  }
  r.RejectUnknown();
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

void ReadLog(TableReader& r, LogConfig* c) {
  if (const toml::node* n = r.Raw("level")) {
    const auto* s = n->as_string();
    if (!s) r.FailAt(n->source(), "log.level: expected a string");
    const auto level = ParseLogLevel(s->get());
    if (!level) r.FailAt(n->source(), "log.level: expected error, warning, info or debug, got \"" + s->get() + "\"");
    c->level = *level;
  }
  r.RejectUnknown();
}

}  // namespace

DaemonConfig ParseDaemonConfig(std::string_view toml_text, const std::string& source, const std::string& base_dir) {
  toml::table root;
  try {
    root = toml::parse(toml_text, source);
  } catch (const toml::parse_error& e) {
    throw ConfigError(source, static_cast<int>(e.source().begin.line), static_cast<int>(e.source().begin.column),
                      std::string(e.description()));
  }
  DaemonConfig config;
  TableReader top(root, "", source);
  if (const toml::table* t = top.Table("input")) {
    TableReader r(*t, "input", source);
    ReadInput(r, &config.input);
  }
  if (const toml::table* t = top.Table("output")) {
    TableReader r(*t, "output", source);
    ReadOutput(r, &config.output);
  }
  if (const toml::table* t = top.Table("detector")) {
    TableReader r(*t, "detector", source);
    ReadDetector(r, source, &config.detector);
  }
  if (const toml::table* t = top.Table("mounting")) {
    TableReader r(*t, "mounting", source);
    ReadMounting(r, &config.mounting);
  }
  if (const toml::table* t = top.Table("log")) {
    TableReader r(*t, "log", source);
    ReadLog(r, &config.log);
  }
  top.RejectUnknown();
  config.input.uri = ResolveUri(base_dir, config.input.uri);
  config.detector.models_dir = Resolve(base_dir, config.detector.models_dir);
  return config;
}

DaemonConfig LoadDaemonConfig(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw ConfigError(path, 0, 0, "cannot open the configuration file");
  std::ostringstream text;
  text << in.rdbuf();
  const auto slash = path.rfind('/');
  const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : path.substr(0, slash));
  return ParseDaemonConfig(text.str(), path, dir);
}

DetectorConfig MakeDetectorConfig(const DetectorStageParams& params) {
  DetectorConfig config;
  if (params.raster_resolution) config.raster.resolution = *params.raster_resolution;
  if (params.heading_step_deg) config.matcher.heading_step = DegToRad(*params.heading_step_deg);
  return config;
}

}  // namespace rackdet
