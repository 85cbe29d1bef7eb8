#include "rackdet/protocol/protocol.h"

#include <cmath>
#include <set>

namespace rackdet::daemon {

namespace {

void WritePose(JsonWriter& w, const Pose2& p) {
  w.BeginObject().Key("x").Number(p.x).Key("y").Number(p.y).Key("yaw").Number(p.yaw).EndObject();
}

std::string Finish(JsonWriter& w) {
  std::string s = w.Take();
  s += '\n';
  return s;
}

// A pose covariance as [xx, xy, xyaw, yy, yyaw, yawyaw] (its upper triangle, row by row).
void WriteCovariance(JsonWriter& w, const Eigen::Matrix3d& c) {
  w.BeginArray();
  for (const double v : {c(0, 0), c(0, 1), c(0, 2), c(1, 1), c(1, 2), c(2, 2)}) w.Number(v);
  w.EndArray();
}

}  // namespace

std::string EncodeHello(const HelloInfo& hello) {
  JsonWriter w;
  w.BeginObject();
  w.Key("type").String("hello");
  w.Key("protocol").Int(kProtocolVersion);
  w.Key("daemon").String("rackdetd");
  w.Key("version").String(hello.version);
  w.Key("client").Uint(hello.client_id);
  w.Key("racks").BeginArray();
  for (const auto& r : hello.racks) w.String(r);
  w.EndArray();
  w.Key("detection").Bool(hello.detection_enabled);
  w.Key("sensor").BeginObject().Key("connected").Bool(hello.sensor_connected).Key("input").String(hello.input).EndObject();
  w.Key("T_base_sensor");
  WritePose(w, hello.T_base_sensor);
  w.EndObject();
  return Finish(w);
}

void WriteSensorFrameFields(JsonWriter& w, const Detection& d) {
  w.Key("rack").String(d.rack);
  w.Key("x").Number(d.T_sensor_rack.x);
  w.Key("y").Number(d.T_sensor_rack.y);
  w.Key("yaw").Number(d.T_sensor_rack.yaw);
  w.Key("score").Number(d.score);
  w.Key("match_score").Number(d.match_score);
  w.Key("fit_error").Number(d.fit_error);
  w.Key("converged").Bool(d.converged);
  w.Key("reference").String(d.reference_name);
  w.Key("icp_iterations").Int(d.icp_iterations);
  w.Key("inliers").Int(d.inliers);
  w.Key("leg_fit").Bool(d.leg_fit);
  w.Key("range_fit").Bool(d.range_fit);
  w.Key("beam_llr").Number(d.beam_llr);
  // The per-scan covariance (range_fit.h); null when the range model had too few beams.
  w.Key("cov");
  if (d.covariance.isZero(0.0)) {
    w.Null();
  } else {
    WriteCovariance(w, d.covariance);
  }
}

void WriteDetectionEntry(JsonWriter& w, const Detection& d, const Pose2& T_base_sensor) {
  w.BeginObject();
  WriteSensorFrameFields(w, d);
  // Composed left to right (the paper's eq. (9) convention): T_base_rack = T_base_sensor *
  // T_sensor_rack; the robot in the rack's frame (the paper's T_TR) is its inverse.
  const Pose2 T_base_rack = T_base_sensor * d.T_sensor_rack;
  w.Key("base");
  WritePose(w, T_base_rack);
  w.Key("robot_in_rack");
  WritePose(w, T_base_rack.Inverse());
  w.EndObject();
}

void WriteTrackEntry(JsonWriter& w, const Track& t, const Pose2* T_base_sensor) {
  w.BeginObject();
  w.Key("id").Int(t.id);
  w.Key("rack").String(t.rack);
  w.Key("x").Number(t.T_sensor_rack.x);
  w.Key("y").Number(t.T_sensor_rack.y);
  w.Key("yaw").Number(t.T_sensor_rack.yaw);
  w.Key("state").String(TrackStateName(t.state));
  w.Key("legs").Int(t.legs);
  w.Key("cov");
  WriteCovariance(w, t.covariance);
  w.Key("age_s").Number(t.age_s);
  if (T_base_sensor) {
    const Pose2 T_base_rack = *T_base_sensor * t.T_sensor_rack;
    w.Key("base");
    WritePose(w, T_base_rack);
    w.Key("robot_in_rack");
    WritePose(w, T_base_rack.Inverse());
  }
  w.EndObject();
}

std::string EncodeDetection(const DetectionMessage& m) {
  JsonWriter w;
  // Room for the fields of each detection and track (under 1 KB each): one buffer.
  const std::size_t detections = m.result ? m.result->detections.size() : 0;
  const std::size_t tracks = m.tracks ? m.tracks->size() : 0;
  w.Reserve(512 + 1024 * detections + 1024 * tracks);
  w.BeginObject();
  w.Key("type").String("detection");
  w.Key("seq").Uint(m.seq);
  w.Key("stamp").Number(m.stamp);
  w.Key("latency_ms").Number(m.latency_ms);
  w.Key("processing_ms").Number(m.processing_ms);
  w.Key("detections").BeginArray();
  if (m.result) {
    for (const Detection& d : m.result->detections) WriteDetectionEntry(w, d, m.T_base_sensor);
  }
  w.EndArray();
  if (m.tracks) {
    w.Key("tracks").BeginArray();
    for (const Track& t : *m.tracks) WriteTrackEntry(w, t, &m.T_base_sensor);
    w.EndArray();
  }
  if (m.result) {
    w.Key("pipeline").BeginObject();
    w.Key("candidates").Int(m.result->candidates);
    w.Key("rois").Uint(m.result->rois.size());
    w.Key("accepted").Int(m.result->accepted);
    w.EndObject();
  }
  w.EndObject();
  return Finish(w);
}

std::string EncodeStatus(std::string_view event, const std::function<void(JsonWriter&)>& fields) {
  JsonWriter w;
  w.BeginObject();
  w.Key("type").String("status");
  w.Key("event").String(event);
  if (fields) fields(w);
  w.EndObject();
  return Finish(w);
}

std::string EncodeReply(std::string_view request, const std::optional<JsonValue>& id,
                        const std::function<void(JsonWriter&)>& fields) {
  JsonWriter w;
  w.BeginObject();
  w.Key("type").String("reply");
  w.Key("request").String(request);
  if (id) w.Key("id").Value(*id);
  w.Key("ok").Bool(true);
  if (fields) fields(w);
  w.EndObject();
  return Finish(w);
}

std::string EncodeErrorReply(std::string_view request, const std::optional<JsonValue>& id, std::string_view error) {
  JsonWriter w;
  w.BeginObject();
  w.Key("type").String("reply");
  w.Key("request");
  if (request.empty()) w.Null();
  else w.String(request);
  if (id) w.Key("id").Value(*id);
  w.Key("ok").Bool(false);
  w.Key("error").String(error);
  w.EndObject();
  return Finish(w);
}

namespace {

bool CheckFields(const JsonValue& obj, const std::set<std::string>& allowed, std::string* error) {
  for (const auto& [k, v] : obj.as_object()) {
    if (!allowed.count(k)) {
      *error = "unknown field \"" + k + "\"";
      return false;
    }
  }
  return true;
}

bool ReadPose(const JsonValue& v, Pose2* out, std::string* error) {
  if (!v.is_object()) {
    *error = "\"prior\" must be an object {\"x\":..,\"y\":..,\"yaw\":..}";
    return false;
  }
  if (!CheckFields(v, {"x", "y", "yaw"}, error)) return false;
  const JsonValue* x = v.Find("x");
  const JsonValue* y = v.Find("y");
  const JsonValue* yaw = v.Find("yaw");
  if (!x || !y || !yaw || !x->is_number() || !y->is_number() || !yaw->is_number()) {
    *error = "\"prior\" needs numbers x, y [m] and yaw [rad]";
    return false;
  }
  *out = Pose2(x->as_number(), y->as_number(), WrapAngle(yaw->as_number()));
  return true;
}

bool ReadPositive(const JsonValue& obj, const char* key, double* out, std::string* error) {
  const JsonValue* v = obj.Find(key);
  if (!v) return true;
  if (!v->is_number() || !(v->as_number() > 0.0)) {
    *error = std::string("\"") + key + "\" must be a number > 0";
    return false;
  }
  *out = v->as_number();
  return true;
}

}  // namespace

RequestParse ParseRequest(std::string_view line) {
  RequestParse out;
  const JsonParseResult parsed = ParseJson(line);
  if (!parsed.value) {
    out.error = "malformed JSON at byte " + std::to_string(parsed.offset) + ": " + parsed.error;
    return out;
  }
  const JsonValue& v = *parsed.value;
  if (!v.is_object()) {
    out.error = "a request must be a JSON object";
    return out;
  }
  if (const JsonValue* id = v.Find("id")) {
    if (id->is_string() || id->is_number() || id->is_null()) {
      out.id = *id;
    } else {
      out.error = "\"id\" must be a string, a number or null";
      return out;
    }
  }
  const JsonValue* name = v.Find("request");
  if (!name || !name->is_string()) {
    out.error = "missing \"request\" string field";
    return out;
  }
  out.name = name->as_string();
  Request r;
  r.name = out.name;
  r.id = out.id;
  std::string& error = out.error;
  if (out.name == "subscribe") {
    r.type = RequestType::kSubscribe;
    if (!CheckFields(v, {"request", "id", "types"}, &error)) return out;
    const JsonValue* types = v.Find("types");
    if (!types || !types->is_array()) {
      error = "subscribe needs \"types\": an array of \"detection\" and/or \"status\"";
      return out;
    }
    r.subscribe = 0;
    for (const JsonValue& t : types->as_array()) {
      if (t.is_string() && t.as_string() == "detection") r.subscribe |= kMessageDetection;
      else if (t.is_string() && t.as_string() == "status") r.subscribe |= kMessageStatus;
      else {
        error = "unknown message type in \"types\" (known: \"detection\", \"status\")";
        return out;
      }
    }
  } else if (out.name == "set_target") {
    r.type = RequestType::kSetTarget;
    if (!CheckFields(v, {"request", "id", "rack", "prior", "frame", "radius", "yaw_window"}, &error)) return out;
    if (const JsonValue* rack = v.Find("rack")) {
      if (rack->is_string()) r.target.rack = rack->as_string();
      else if (!rack->is_null()) {
        error = "\"rack\" must be a rack type name or null (any)";
        return out;
      }
    }
    if (const JsonValue* prior = v.Find("prior"); prior && !prior->is_null()) {
      Pose2 p;
      if (!ReadPose(*prior, &p, &error)) return out;
      r.target.prior = p;
    }
    if (const JsonValue* frame = v.Find("frame")) {
      if (frame->is_string() && frame->as_string() == "base") r.target.prior_in_base = true;
      else if (!(frame->is_string() && frame->as_string() == "sensor")) {
        error = "\"frame\" must be \"sensor\" or \"base\"";
        return out;
      }
    }
    if (!ReadPositive(v, "radius", &r.target.radius, &error)) return out;
    if (!ReadPositive(v, "yaw_window", &r.target.yaw_window, &error)) return out;
  } else if (out.name == "odometry") {
    r.type = RequestType::kOdometry;
    if (!CheckFields(v, {"request", "id", "stamp", "x", "y", "yaw"}, &error)) return out;
    double values[4] = {};
    const char* keys[4] = {"stamp", "x", "y", "yaw"};
    for (int i = 0; i < 4; ++i) {
      const JsonValue* n = v.Find(keys[i]);
      if (!n || !n->is_number()) {
        error = std::string("odometry needs numbers stamp [s], x, y [m] and yaw [rad]: \"") +
                keys[i] + (n ? "\" is not a number" : "\" is missing");
        return out;
      }
      values[i] = n->as_number();
    }
    r.odometry.stamp = values[0];
    r.odometry.T_odom_base = Pose2(values[1], values[2], values[3]);
  } else if (out.name == "enable" || out.name == "disable" || out.name == "stats") {
    r.type = out.name == "enable" ? RequestType::kEnable
             : out.name == "disable" ? RequestType::kDisable : RequestType::kStats;
    if (!CheckFields(v, {"request", "id"}, &error)) return out;
  } else {
    error = "unknown request \"" + out.name +
            "\" (known: subscribe, set_target, enable, disable, stats, odometry)";
    return out;
  }
  out.request = std::move(r);
  return out;
}

}  // namespace rackdet::daemon
