// The socket protocol's hot path: the detection message rackdetd writes for every scan
// (EncodeDetection), and the request lines it reads from clients (ParseRequest). Fields are
// realistic (doubles of full precision, as the detector produces them), so the number
// formatting is measured, not shortcuts for round values.
#include <benchmark/benchmark.h>

#include <cstddef>
#include <cstdint>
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
const char* const kSubscribe = R"({"request":"subscribe","id":"client-7","types":["detection","status"]})";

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
