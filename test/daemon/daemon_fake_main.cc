// rackdetd_fake: the real daemon (loop, protocol, config, inputs) with the fake detector of
// daemon_fake.h, for the integration tests. Input `fake:RATE[:COUNT]` is the fake timed
// input; every other URI goes to MakeSensorInput (replay:, scip2://, cola-a://).
// RACKDET_FAKE_DELAY_MS makes each detection take that long; RACKDET_FAKE_COPIES repeats
// each detection (bigger messages); RACKDET_FAKE_MALFORMED_EVERY=N makes every Nth fake scan
// malformed.
#include <cstdlib>
#include <string>

#include "daemon/daemon.h"
#include "daemon/daemon_fake.h"

namespace {

int EnvInt(const char* name, int fallback) {
  const char* v = std::getenv(name);
  return v ? std::atoi(v) : fallback;
}

}  // namespace

int main(int argc, char** argv) {
  const auto make_processor = [](const rackdet::DaemonConfig& config) -> std::unique_ptr<rackdet::daemon::ScanProcessor> {
    return std::make_unique<rackdet::testing::FakeProcessor>(rackdet::testing::FakeRacks(config.detector.racks),
                                                             EnvInt("RACKDET_FAKE_DELAY_MS", 0),
                                                             EnvInt("RACKDET_FAKE_COPIES", 1));
  };
  const auto make_input = [](const std::string& uri, const rackdet::SensorInputOptions& options,
                             rackdet::SensorEvents events) -> std::unique_ptr<rackdet::SensorInput> {
    if (uri.rfind("fake:", 0) == 0) {
      const std::string spec = uri.substr(5);
      const auto colon = spec.find(':');
      const double rate = std::stod(spec.substr(0, colon));
      const unsigned long long count = colon == std::string::npos ? 0 : std::stoull(spec.substr(colon + 1));
      if (!(rate > 0.0)) throw std::invalid_argument("fake: needs a positive rate");
      const int malformed_every = EnvInt("RACKDET_FAKE_MALFORMED_EVERY", 0);
      return std::make_unique<rackdet::testing::FakeTimedInput>(
          rate, count, std::move(events), static_cast<std::uint64_t>(malformed_every < 0 ? 0 : malformed_every));
    }
    return rackdet::MakeSensorInput(uri, options, std::move(events));
  };
  return rackdet::daemon::DaemonMain(argc, argv, make_processor, make_input, "test");
}
