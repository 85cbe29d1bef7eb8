// The socket protocol (docs/protocol.md): newline-delimited JSON, one message per line.
// Encoders build the daemon's messages; ParseRequest reads a client's request line.
//
// Contract: pure functions, no I/O; every encoded message ends with '\n'.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "rackdet/core/types.h"
#include "rackdet/detect/detector.h"
#include "rackdet/protocol/json.h"
#include "rackdet/track/tracker.h"

namespace rackdet::daemon {

inline constexpr int kProtocolVersion = 1;

/// Message types a client can subscribe to; hello and replies are always sent.
enum MessageType : unsigned {
  kMessageDetection = 1u << 0,
  kMessageStatus = 1u << 1,
  kMessageAll = kMessageDetection | kMessageStatus,
};

struct HelloInfo {
  std::string version;             ///< daemon version
  std::vector<std::string> racks;  ///< rack types the detector knows
  bool detection_enabled = true;
  bool sensor_connected = false;
  std::string input;               ///< the input's description
  Pose2 T_base_sensor;
  std::uint64_t client_id = 0;
};
std::string EncodeHello(const HelloInfo& hello);

/// One processed scan.
struct DetectionMessage {
  std::uint64_t seq = 0;       ///< scan sequence number (1-based, as received; gaps = dropped)
  double stamp = 0.0;          ///< [s] the scan's stamp
  double latency_ms = 0.0;     ///< [ms] scan received -> message written
  double processing_ms = 0.0;  ///< [ms] wall time of detection alone
  Pose2 T_base_sensor;
  const DetectionResult* result = nullptr;
  /// The tracker's tracks at this scan; null: tracking is off and no "tracks" field is sent.
  const std::vector<Track>* tracks = nullptr;
};
std::string EncodeDetection(const DetectionMessage& message);

/// Writes the fields of a detection in the sensor frame (rack, x, y, yaw, score and the
/// stages' diagnostics) into an open object: the fields `rackdet replay` prints too.
void WriteSensorFrameFields(JsonWriter& w, const Detection& d);

/// Writes a detection entry's pose fields: sensor frame, base frame, robot in rack frame.
void WriteDetectionEntry(JsonWriter& w, const Detection& d, const Pose2& T_base_sensor);

/// A track entry: {"id","rack","x","y","yaw","state","legs","cov":[xx,xy,xyaw,yy,yyaw,yawyaw],
/// "age_s"} in the sensor frame (what `rackdet replay --track` prints), and with a mounting
/// "base" and "robot_in_rack" as a detection entry has.
void WriteTrackEntry(JsonWriter& w, const Track& t, const Pose2* T_base_sensor = nullptr);

/// {"type":"status","event":EVENT, ...fields}
std::string EncodeStatus(std::string_view event, const std::function<void(JsonWriter&)>& fields = {});

/// {"type":"reply","request":NAME,"id":ID,"ok":true, ...fields}
std::string EncodeReply(std::string_view request, const std::optional<JsonValue>& id,
                        const std::function<void(JsonWriter&)>& fields = {});
/// {"type":"reply","request":NAME,"id":ID,"ok":false,"error":REASON}; NAME null if unknown.
std::string EncodeErrorReply(std::string_view request, const std::optional<JsonValue>& id, std::string_view error);

enum class RequestType { kSubscribe, kSetTarget, kEnable, kDisable, kStats, kOdometry };

struct TargetRequest {
  std::string rack;            ///< empty: every rack type
  std::optional<Pose2> prior;  ///< prior pose of the rack, in `frame`
  bool prior_in_base = false;  ///< "frame": "base" (T_base_rack) rather than "sensor"
  double radius = SearchHint{}.radius;          ///< [m]
  double yaw_window = SearchHint{}.yaw_window;  ///< [rad]
};

struct Request {
  RequestType type = RequestType::kStats;
  std::string name;             ///< the "request" string
  std::optional<JsonValue> id;  ///< echoed in the reply
  unsigned subscribe = kMessageAll;  ///< for kSubscribe
  TargetRequest target;              ///< for kSetTarget
  /// For kOdometry: T_odom_base at `stamp`, as received (not wrapped, not judged: the
  /// tracker counts and ignores non-finite values, stamps that go back and jumps).
  OdomSample odometry;
};

struct RequestParse {
  std::optional<Request> request;  ///< set when valid
  std::string name;                ///< the request's name when one could be read
  std::optional<JsonValue> id;     ///< the id when one could be read (for the error reply)
  std::string error;               ///< why it is invalid
};

/// Parses one request line (without its '\n'). Strict: unknown fields are errors.
RequestParse ParseRequest(std::string_view line);

}  // namespace rackdet::daemon
