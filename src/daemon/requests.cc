#include "daemon/requests.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string_view>

namespace rackdet::daemon {

namespace {

SharedMessage Share(std::string message) {
  return std::make_shared<const std::string>(std::move(message));
}

/// [m] the target's limit before the sensor's range is known (no scan yet): the longest
/// range of the supported sensors' docking use (UST-20LX 20 m, TiM571 25 m).
constexpr double kRangeBeforeFirstScanM = 30.0;

std::string Number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

/// Why a target cannot find anything, or empty: a search window beyond the sensor's range
/// or wider than the circle, or a prior that is not a place. `prior` is in the sensor frame.
std::string CheckTarget(const TargetRequest& t, const std::optional<Pose2>& prior,
                        std::optional<double> range_max) {
  const double limit = range_max.value_or(kRangeBeforeFirstScanM);
  const std::string range =
      range_max ? "the sensor's range_max " + Number(limit) + " m"
                : Number(limit) + " m (the limit until the first scan gives the sensor's range)";
  if (!std::isfinite(t.radius) || t.radius > limit) {
    return "\"radius\" " + Number(t.radius) + " m must be within " + range;
  }
  if (!std::isfinite(t.yaw_window) || t.yaw_window > kPi) {
    return "\"yaw_window\" " + Number(t.yaw_window) +
           " rad must be within (0, pi] (pi: any heading)";
  }
  if (t.prior) {
    for (const auto& [name, v] : {std::pair<const char*, double>{"x", t.prior->x},
                                  {"y", t.prior->y},
                                  {"yaw", t.prior->yaw}}) {
      if (!std::isfinite(v)) return std::string("\"prior\".") + name + " must be finite";
    }
    const double distance = std::hypot(prior->x, prior->y);
    if (!(distance <= limit)) {
      return "\"prior\" is " + Number(distance) + " m from the sensor, beyond " + range +
             ": nothing there can be detected";
    }
  }
  return "";
}

}  // namespace

void RequestHandler::Handle(ClientConnection& client, const ClientConnection::Line& line) {
  if (!line.too_long && line.text.find_first_not_of(" \t\r") == std::string::npos) {
    return;  // blank: ignored
  }
  ++stats_.requests;
  if (line.too_long) {
    ++stats_.request_errors;
    hub_.Send(client, Share(EncodeErrorReply(
                          "", std::nullopt,
                          "request line longer than " +
                              std::to_string(config_.output.max_request_bytes) +
                              " bytes; discarded")));
    return;
  }
  if (!IsUtf8(line.text)) {
    ++stats_.request_errors;
    hub_.Send(client, Share(EncodeErrorReply("", std::nullopt,
                                             "request is not valid UTF-8; discarded")));
    return;
  }
  const RequestParse parsed = ParseRequest(line.text);
  if (!parsed.request) {
    ++stats_.request_errors;
    hub_.Send(client, Share(EncodeErrorReply(parsed.name, parsed.id, parsed.error)));
    return;
  }
  hub_.Send(client, Share(Answer(client, *parsed.request)));
}

std::string RequestHandler::Answer(ClientConnection& client, const Request& r) {
  switch (r.type) {
    case RequestType::kSubscribe:
      client.subscription = r.subscribe;
      return EncodeReply(r.name, r.id, [&](JsonWriter& w) {
        w.Key("types").BeginArray();
        if (r.subscribe & kMessageDetection) w.String("detection");
        if (r.subscribe & kMessageStatus) w.String("status");
        w.EndArray();
      });
    case RequestType::kSetTarget:
      return SetTarget(client, r);
    case RequestType::kEnable:
    case RequestType::kDisable:
      pipeline_.SetDetection(r.type == RequestType::kEnable);
      return EncodeReply(r.name, r.id, [&](JsonWriter& w) {
        w.Key("detection").Bool(pipeline_.detection_enabled());
      });
    case RequestType::kStats:
      return Stats(client, r);
    case RequestType::kOdometry:
      return Odometry(r);
  }
  return "";
}

std::string RequestHandler::SetTarget(const ClientConnection& client, const Request& r) {
  const std::vector<std::string>& racks = pipeline_.racks();
  if (!r.target.rack.empty() &&
      std::find(racks.begin(), racks.end(), r.target.rack) == racks.end()) {
    std::string known;
    for (const auto& k : racks) known += (known.empty() ? "" : ", ") + k;
    ++stats_.request_errors;
    return EncodeErrorReply(r.name, r.id,
                            "unknown rack type '" + r.target.rack + "' (known: " + known + ")");
  }
  SearchHint hint;
  hint.rack = r.target.rack;
  if (r.target.prior) {
    // A prior in the base frame: T_sensor_rack = T_sensor_base * T_base_rack.
    hint.T_sensor_rack = r.target.prior_in_base
                             ? config_.mounting.T_base_sensor.Inverse() * *r.target.prior
                             : *r.target.prior;
  }
  if (const std::string why =
          CheckTarget(r.target, hint.T_sensor_rack, pipeline_.sensor_range_max());
      !why.empty()) {
    ++stats_.request_errors;
    return EncodeErrorReply(r.name, r.id, why);
  }
  hint.radius = r.target.radius;
  hint.yaw_window = r.target.yaw_window;
  pipeline_.SetTarget(hint, client.id());
  return EncodeReply(r.name, r.id, [&](JsonWriter& w) {
    w.Key("target");
    pipeline_.WriteTarget(w);
  });
}

std::string RequestHandler::Stats(const ClientConnection& client, const Request& r) const {
  return EncodeReply(r.name, r.id, [&](JsonWriter& w) {
    stats_.WriteJson(w, live_());
    w.Key("target");
    pipeline_.WriteTarget(w);
    const Pose2& T_base_sensor = config_.mounting.T_base_sensor;
    w.Key("T_base_sensor")
        .BeginObject()
        .Key("x").Number(T_base_sensor.x)
        .Key("y").Number(T_base_sensor.y)
        .Key("yaw").Number(T_base_sensor.yaw)
        .EndObject();
    w.Key("you").BeginObject();
    w.Key("client").Uint(client.id());
    w.Key("queued").Uint(client.queued());
    w.Key("sent").Uint(client.sent());
    w.Key("dropped").Uint(client.dropped());
    w.EndObject();
    w.Key("per_client");
    hub_.WritePerClient(w);
    if (pipeline_.tracking()) {
      w.Key("tracking");
      pipeline_.WriteTracking(w);
    }
  });
}

std::string RequestHandler::Odometry(const Request& r) {
  if (!pipeline_.tracking()) {
    ++stats_.request_errors;
    return EncodeErrorReply(
        r.name, r.id, "tracking is disabled ([tracking] enabled = false): no odometry is used");
  }
  const std::string why = pipeline_.AddOdometry(r.odometry);
  return EncodeReply(r.name, r.id, [&](JsonWriter& w) {
    w.Key("accepted").Bool(why.empty());
    if (!why.empty()) w.Key("reason").String(why);
  });
}

}  // namespace rackdet::daemon
