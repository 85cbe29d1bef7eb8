#include "daemon/reload.h"

#include <exception>

#include "daemon/listen_socket.h"
#include "daemon/startup_check.h"
#include "rackdet/protocol/protocol.h"

namespace rackdet::daemon {

namespace {

bool SameInput(const InputConfig& a, const InputConfig& b) {
  return a.uri == b.uri && a.options.reconnect_min_s == b.options.reconnect_min_s &&
         a.options.reconnect_max_s == b.options.reconnect_max_s &&
         a.options.stale_timeout_s == b.options.stale_timeout_s &&
         a.options.connect_timeout_s == b.options.connect_timeout_s;
}

bool SameMounting(const MountingConfig& a, const MountingConfig& b) {
  return a.T_base_sensor.x == b.T_base_sensor.x && a.T_base_sensor.y == b.T_base_sensor.y &&
         a.T_base_sensor.yaw == b.T_base_sensor.yaw;
}

/// The tracker is part of the processor: a new [tracking] table, or a new mounting while
/// tracking (the tracker turns the base's odometry into the sensor's motion with it), needs
/// a new processor as a new [detector] does.
bool NeedsNewProcessor(const DaemonConfig& next, const DaemonConfig& now) {
  return next.detector != now.detector || next.tracking != now.tracking ||
         (next.tracking.enabled && !SameMounting(next.mounting, now.mounting));
}

}  // namespace

struct Reloader::Candidate {
  DaemonConfig config;                       ///< overrides applied
  std::unique_ptr<SensorInput> input;        ///< made when [input] changed, not started
  /// Loaded when [detector] or [tracking] changed (or the mounting, while tracking).
  std::shared_ptr<ScanProcessor> processor;
};

void Reloader::Reload() {
  if (p_.setup.config_path.empty()) {
    p_.log.Warning("SIGHUP: started without --config, nothing to reload");
    return;
  }
  p_.notifier.Reloading();
  Candidate next;
  if (std::string why; !Prepare(&next, &why)) {
    Reject(why);
    return;
  }
  const std::vector<std::string> changes = Apply(std::move(next));
  ++p_.stats.reloads;
  std::string list;
  for (const auto& c : changes) list += (list.empty() ? "" : ", ") + c;
  p_.log.Info("SIGHUP: configuration reloaded from " + p_.setup.config_path + " (" +
              (list.empty() ? std::string("no changes") : "changed: " + list) + ")");
  p_.hub.Broadcast(EncodeStatus("reload",
                                [&](JsonWriter& w) {
                                  w.Key("ok").Bool(true);
                                  w.Key("changed").BeginArray();
                                  for (const auto& c : changes) w.String(c);
                                  w.EndArray();
                                }),
                   kMessageStatus);
  p_.notifier.Ready(p_.stats.StatusLine(p_.live()));
}

bool Reloader::Prepare(Candidate* next, std::string* why) const {
  try {
    next->config = LoadDaemonConfig(p_.setup.config_path);
    ApplyOverrides(p_.setup.overrides, &next->config);
    CheckConfigFacts(next->config, p_.setup.overrides);
    // The new input is made (its URI checked, a replay file opened) before anything changes.
    if (!SameInput(next->config.input, p_.config.input)) next->input = p_.make_input(next->config);
    if (NeedsNewProcessor(next->config, p_.config)) {
      next->processor = MakeCheckedProcessor(next->config, p_.setup.make_processor);
    }
  } catch (const std::exception& e) {
    *why = e.what();
    return false;
  }
  return true;
}

std::vector<std::string> Reloader::Apply(Candidate&& candidate) {
  DaemonConfig& next = candidate.config;
  const DaemonConfig& now = p_.config;
  std::vector<std::string> changes;
  if (candidate.processor) {
    p_.pipeline.SetProcessor(std::move(candidate.processor));
    if (next.detector != now.detector) changes.push_back("detector");
    if (next.tracking != now.tracking) changes.push_back("tracking");
  }
  if (candidate.input) {
    p_.replace_input(std::move(candidate.input));  // started after this event
    changes.push_back("input");
  }
  if (next.output.socket != p_.hub.socket_path()) {
    p_.log.Warning("SIGHUP: output.socket changed to " + next.output.socket +
                   "; the socket stays at " + p_.hub.socket_path() + " until a restart");
    next.output.socket = p_.hub.socket_path();
  }
  if (next.output.mode != now.output.mode || next.output.group != now.output.group) {
    if (const std::string why = ApplySocketPermissions(next.output, p_.log); !why.empty()) {
      p_.log.Warning("SIGHUP: " + why);
    }
    changes.push_back("socket permissions");
  }
  if (next.output.client_queue != now.output.client_queue ||
      next.output.max_request_bytes != now.output.max_request_bytes) {
    p_.hub.SetClientLimits(static_cast<std::size_t>(next.output.client_queue),
                           static_cast<std::size_t>(next.output.max_request_bytes));
    changes.push_back("client limits");
  }
  if (!SameMounting(next.mounting, now.mounting)) changes.push_back("mounting");
  if (next.log.level != now.log.level) {
    p_.log.set_level(next.log.level);
    changes.push_back(std::string("log level ") + LogLevelName(next.log.level));
  }
  if (next.log.burst != now.log.burst || next.log.interval_s != now.log.interval_s) {
    p_.log.set_rate_limit(next.log.burst, next.log.interval_s);
    changes.push_back("log rate limit");
  }
  if (next.output.status_interval_s != now.output.status_interval_s ||
      next.output.max_clients != now.output.max_clients ||
      next.input.exit_on_end != now.input.exit_on_end) {
    changes.push_back("output/input settings");
  }
  p_.config = std::move(next);
  return changes;
}

void Reloader::Reject(const std::string& why) {
  ++p_.stats.reloads_failed;
  p_.log.Error("SIGHUP: new configuration rejected, keeping the running one: " + why);
  p_.hub.Broadcast(
      EncodeStatus("reload",
                   [&](JsonWriter& w) { w.Key("ok").Bool(false).Key("error").String(why); }),
      kMessageStatus);
  p_.notifier.Ready(p_.stats.StatusLine(p_.live()));
}

}  // namespace rackdet::daemon
