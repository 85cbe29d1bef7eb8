// The socket protocol's hot path: the detection message rackdetd writes for every scan
// (EncodeDetection), and the request lines it reads from clients (ParseRequest). Fields are
// realistic (doubles of full precision, as the detector produces them), so the number
// formatting is measured, not shortcuts for round values. The same message built as an
// nlohmann::ordered_json and dumped is measured beside ours (README, "Socket JSON": why the
// writer is still ours).
#include <benchmark/benchmark.h>

#include <cstddef>
#include <cstdint>
#include <nlohmann/json.hpp>
#include <random>
#include <string>

#include "rackdet/protocol/json.h"
#include "rackdet/protocol/protocol.h"

namespace protocol_bench {

namespace proto = rackdet::daemon;

/// A scan with `n` detections, every field set, as the daemon reports a rack scene.
rackdet::DetectionResult MakeResult(int n) {
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  rackdet::DetectionResult result;
  for (int i = 0; i < n; ++i) {
    rackdet::Detection d;
    d.rack = i % 2 == 0 ? "rack-a" : "rack-b";
    d.T_sensor_rack = rackdet::Pose2(1.5 + u(rng), 0.8 * u(rng), 3.0 * u(rng));
    d.score = 4.0 + u(rng);
    d.match_score = 0.7 + 0.2 * u(rng);
    d.fit_error = 0.01 + 0.005 * u(rng);
    d.reference = 3 + i;
    d.reference_name = "view-" + std::to_string(d.reference);
    d.icp_iterations = 7 + i;
    d.inliers = 180 + 13 * i;
    d.converged = true;
    d.leg_fit = i != 1;
    result.detections.push_back(d);
  }
  result.rois.resize(static_cast<std::size_t>(n + 4));
  result.candidates = 40 + n;
  result.accepted = n;
  return result;
}

proto::DetectionMessage MakeMessage(const rackdet::DetectionResult& result) {
  proto::DetectionMessage m;
  m.seq = 123456;
  m.stamp = 1700000123.456789;
  m.latency_ms = 4.318276;
  m.processing_ms = 3.902117;
  m.T_base_sensor = rackdet::Pose2(0.312, -0.0475, 0.0123);
  m.result = &result;
  return m;
}

/// arg: detections in the scan (0: an empty scan, the common case away from the racks).
void BM_EncodeDetection(benchmark::State& state) {
  const rackdet::DetectionResult result = MakeResult(static_cast<int>(state.range(0)));
  const proto::DetectionMessage m = MakeMessage(result);
  std::size_t bytes = 0;
  for (auto _ : state) {
    const std::string s = proto::EncodeDetection(m);
    bytes += s.size();
    benchmark::DoNotOptimize(s.data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(bytes));
  state.SetLabel(std::to_string(proto::EncodeDetection(m).size()) + " bytes");
}
BENCHMARK(BM_EncodeDetection)->Arg(0)->Arg(2)->Arg(3);

nlohmann::ordered_json PoseJson(const rackdet::Pose2& p) {
  return {{"x", p.x}, {"y", p.y}, {"yaw", p.yaw}};
}

/// EncodeDetection's message through nlohmann-json: the same keys in the same order.
std::string EncodeDetectionNlohmann(const proto::DetectionMessage& m) {
  using Json = nlohmann::ordered_json;
  Json j;
  j["type"] = "detection";
  j["seq"] = m.seq;
  j["stamp"] = m.stamp;
  j["latency_ms"] = m.latency_ms;
  j["processing_ms"] = m.processing_ms;
  Json& detections = j["detections"] = Json::array();
  if (m.result) {
    for (const rackdet::Detection& d : m.result->detections) {
      Json e;
      e["rack"] = d.rack;
      e["x"] = d.T_sensor_rack.x;
      e["y"] = d.T_sensor_rack.y;
      e["yaw"] = d.T_sensor_rack.yaw;
      e["score"] = d.score;
      e["match_score"] = d.match_score;
      e["fit_error"] = d.fit_error;
      e["converged"] = d.converged;
      e["reference"] = d.reference_name;
      e["icp_iterations"] = d.icp_iterations;
      e["inliers"] = d.inliers;
      e["leg_fit"] = d.leg_fit;
      const rackdet::Pose2 T_base_rack = m.T_base_sensor * d.T_sensor_rack;
      e["base"] = PoseJson(T_base_rack);
      e["robot_in_rack"] = PoseJson(T_base_rack.Inverse());
      detections.push_back(std::move(e));
    }
    j["pipeline"] = {{"candidates", m.result->candidates},
                     {"rois", m.result->rois.size()},
                     {"accepted", m.result->accepted}};
  }
  // replace: as our writer, U+FFFD for ill-formed UTF-8 (the default throws).
  std::string s = j.dump(-1, ' ', false, Json::error_handler_t::replace);
  s += '\n';
  return s;
}

/// arg: detections in the scan. The label says whether the bytes equal EncodeDetection's.
void BM_EncodeDetectionNlohmann(benchmark::State& state) {
  const rackdet::DetectionResult result = MakeResult(static_cast<int>(state.range(0)));
  const proto::DetectionMessage m = MakeMessage(result);
  std::size_t bytes = 0;
  for (auto _ : state) {
    const std::string s = EncodeDetectionNlohmann(m);
    bytes += s.size();
    benchmark::DoNotOptimize(s.data());
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(bytes));
  const std::string ours = proto::EncodeDetection(m);
  const std::string theirs = EncodeDetectionNlohmann(m);
  state.SetLabel(std::to_string(theirs.size()) + " bytes, " +
                 (theirs == ours ? "identical" : "differs from EncodeDetection"));
}
BENCHMARK(BM_EncodeDetectionNlohmann)->Arg(0)->Arg(2)->Arg(3);

/// Number formatting alone: the pose doubles a detection message carries most of.
void BM_AppendJsonNumber(benchmark::State& state) {
  std::mt19937_64 rng(22);
  std::uniform_real_distribution<double> u(-3.0, 3.0);
  double values[64];
  for (double& v : values) v = u(rng);
  std::string out;
  for (auto _ : state) {
    out.clear();
    for (const double v : values) proto::AppendJsonNumber(out, v);
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(static_cast<std::int64_t>(state.iterations()) * 64);
}
BENCHMARK(BM_AppendJsonNumber);

const char* const kSetTarget =
    R"({"request":"set_target","id":17,"rack":"rack-b","prior":{"x":1.482,"y":-0.215,"yaw":0.0731},)"
    R"("frame":"base","radius":0.3,"yaw_window":0.25})";
const char* const kSubscribe =
    R"({"request":"subscribe","id":"client-7","types":["detection","status"]})";

/// arg 0: set_target, 1: subscribe.
void BM_ParseRequest(benchmark::State& state) {
  const std::string line = state.range(0) == 0 ? kSetTarget : kSubscribe;
  for (auto _ : state) {
    proto::RequestParse p = proto::ParseRequest(line);
    if (!p.request) {
      state.SkipWithError(p.error.c_str());
      return;
    }
    benchmark::DoNotOptimize(p);
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * line.size()));
  state.SetLabel(state.range(0) == 0 ? "set_target" : "subscribe");
}
BENCHMARK(BM_ParseRequest)->Arg(0)->Arg(1);

/// The reader alone, on the detection message a client (`rackdet listen`) reads.
void BM_ParseDetectionMessage(benchmark::State& state) {
  const rackdet::DetectionResult result = MakeResult(3);
  const std::string text = proto::EncodeDetection(MakeMessage(result));
  for (auto _ : state) {
    proto::JsonParseResult r = proto::ParseJson(text);
    benchmark::DoNotOptimize(r);
  }
  state.SetBytesProcessed(static_cast<std::int64_t>(state.iterations() * text.size()));
}
BENCHMARK(BM_ParseDetectionMessage);

}  // namespace protocol_bench

BENCHMARK_MAIN();
