#include "cli/replay_jsonl.h"

#include <cmath>
#include <filesystem>
#include <istream>
#include <ostream>

#include "rackdet/core/thread_pool.h"
#include "rackdet/formats/scan_log.h"
#include "rackdet/protocol/json.h"
#include "rackdet/protocol/protocol.h"

namespace rackdet::cli {

namespace {

using daemon::JsonValue;

void WriteScanJson(daemon::JsonWriter& w, const std::string& source, std::size_t index,
                   const LogRecord& rec, const DetectionResult& result,
                   const std::vector<Track>* tracks = nullptr) {
  w.BeginObject();
  w.Key("stamp").Number(rec.scan.stamp);
  w.Key("source").String(source);
  w.Key("scan").Uint(index);
  w.Key("detections").BeginArray();
  for (const Detection& d : result.detections) {
    w.BeginObject();
    daemon::WriteSensorFrameFields(w, d);
    w.EndObject();
  }
  w.EndArray();
  if (tracks) {
    w.Key("tracks").BeginArray();
    for (const Track& t : *tracks) daemon::WriteTrackEntry(w, t);
    w.EndArray();
  }
  w.EndObject();
}

/// The member `key` of `object` if it has the type; else throws the reason.
const JsonValue& Member(const JsonValue& object, const std::string& key, JsonValue::Type type,
                        const char* what) {
  const JsonValue* v = object.Find(key);
  if (v == nullptr) throw std::invalid_argument("no \"" + key + "\" (" + what + ")");
  if (v->type() != type) throw std::invalid_argument("\"" + key + "\" is not " + what);
  return *v;
}

ReplayDetection ParseDetection(const JsonValue& d) {
  if (!d.is_object()) throw std::invalid_argument("a detection is not an object");
  ReplayDetection r;
  r.rack = Member(d, "rack", JsonValue::Type::kString, "a string").as_string();
  r.x = Member(d, "x", JsonValue::Type::kNumber, "a number [m]").as_number();
  r.y = Member(d, "y", JsonValue::Type::kNumber, "a number [m]").as_number();
  r.yaw = Member(d, "yaw", JsonValue::Type::kNumber, "a number [rad]").as_number();
  return r;
}

/// One line's scan; throws std::invalid_argument with the reason.
ReplayScan ParseScan(const std::string& line) {
  const daemon::JsonParseResult parsed = daemon::ParseJson(line);
  if (!parsed.value) {
    throw std::invalid_argument("not JSON (" + parsed.error + " at byte " +
                                std::to_string(parsed.offset + 1) + ")");
  }
  const JsonValue& v = *parsed.value;
  if (!v.is_object()) throw std::invalid_argument("not a JSON object");
  ReplayScan s;
  s.stamp = Member(v, "stamp", JsonValue::Type::kNumber, "a number [s]").as_number();
  s.source = Member(v, "source", JsonValue::Type::kString, "a string").as_string();
  s.log = std::filesystem::path(s.source).filename().string();
  const double index = Member(v, "scan", JsonValue::Type::kNumber, "a number").as_number();
  // Exact up to 2^53, far beyond any log.
  if (index < 0 || index != std::floor(index) || index > 9007199254740992.0) {
    throw std::invalid_argument("\"scan\" is not an integer >= 0");
  }
  s.index = static_cast<std::uint64_t>(index);
  const JsonValue& detections = Member(v, "detections", JsonValue::Type::kArray, "an array");
  for (const JsonValue& d : detections.as_array()) s.detections.push_back(ParseDetection(d));
  return s;
}

}  // namespace

std::uint64_t WriteReplay(const std::vector<std::string>& logs, const std::string& topic,
                          const std::string& odom_topic, const DetectorFlags& flags,
                          std::ostream& out) {
  return WriteReplay(logs, topic, odom_topic, flags, ReplayTracking{}, out);
}

std::uint64_t WriteReplay(const std::vector<std::string>& logs, const std::string& topic,
                          const std::string& odom_topic, const DetectorFlags& flags,
                          const ReplayTracking& tracking,
                          std::ostream& out) {
  const DetectorSetup setup = MakeDetectorSetup(flags);
  const auto detector = MakeDetector(setup);
  ThreadPool pool(setup.threads);
  std::uint64_t skipped = 0;
  DetectionResult result;  // reused: Detect allocates nothing once it has grown
  for (const std::string& path : logs) {
    const auto source = OpenAnyScanSource(path, topic, odom_topic);
    std::optional<Tracker> tracker;
    if (tracking.enabled) {
      tracker.emplace(*detector, tracking.config,
                      tracking.mounting.value_or(source->mounting().value_or(Pose2())));
      if (!tracking.target.empty()) {
        SearchHint target;
        target.rack = tracking.target;
        target.T_sensor_rack = tracking.prior;  // SearchHint's radius and yaw window
        tracker->SetTarget(target);
      }
    }
    std::size_t index = 0;
    while (auto rec = source->Next()) {
      if (tracker) {
        for (const OdomSample& o : rec->odom) tracker->AddOdometry(o);
        tracker->Process(rec->scan, pool, &result);
      } else {
        detector->Detect(rec->scan, pool, {}, &result);
      }
      daemon::JsonWriter w;
      WriteScanJson(w, path, index++, *rec, result, tracker ? &tracker->tracks() : nullptr);
      out << w.str() << '\n';
    }
    skipped += source->skipped();
  }
  out.flush();
  return skipped;
}

std::vector<ReplayScan> ReadReplay(std::istream& in, const std::string& name) {
  std::vector<ReplayScan> scans;
  std::size_t number = 0;
  for (std::string line; std::getline(in, line);) {
    ++number;
    if (line.find_first_not_of(" \t\r") == std::string::npos) continue;
    try {
      scans.push_back(ParseScan(line));
    } catch (const std::invalid_argument& e) {
      throw ReplayFormatError(name + ":" + std::to_string(number) + ": " + e.what() +
                              "; expected a line of rackdet replay's output");
    }
    scans.back().line = number;
  }
  if (in.bad()) throw ReplayFormatError(name + ": read error");
  return scans;
}

}  // namespace rackdet::cli
